"""
``unav bench hard``: the matcher cascade on the hard synthetic building (issue 22).

For each seed (``--seeds``, default 0) the site of ``--sim-config`` (default 'hard':
plain walls, furniture, lighting changes, sparse panoramas, look-alike rooms; see
:mod:`unav_ros.sim.options`) and its default-models map (XFeat, LighterGlue landmarks,
a view every 30 degrees; preset ``accurate`` of ``unav_ros.mapping.presets``) are built
once under ``--cache`` (``--map`` names ready maps instead, one per seed), and the
site's query photos are localized on that one map with each matching case
(``--cases``):

* ``cheap``: the mutual-NN matcher alone (``cascade_k`` 0, the default before issue 22);
* ``cascade``: mutual NN, then the map's learned matcher on at most ``--cascade-k``
  top candidates of a photo whose best verified count stays below
  ``--cascade-min-matches`` (:mod:`unav_ros.localization.cascade`);
* ``learned``: the map's learned matcher on every candidate.

One row per (seed, case): success, position median / p90, heading median, the
shares within (0.25 m, 2 deg), (0.5 m, 5 deg) and (1 m, 10 deg) of all photos, time
per photo median / p90 (ms, after one warm-up photo), learned-matcher calls per
photo (mean), photos placed in the look-alike twin of their room (a perceptual
alias no single photo can tell apart: the tracker's prior is the answer at run
time), and the most frequent failure reasons. ``--set`` options apply to every
case before the case's own.
"""

import argparse
from collections import Counter
import json
import logging
from pathlib import Path
import re
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from unav_ros.bench.common import parse_seeds

LOG = logging.getLogger(__name__)

CASES = ('cheap', 'cascade', 'learned')
COLUMNS = ['seed', 'case', 'success', 'median_m', 'p90_m', 'heading_median_deg',
           'share_0.25m_2deg', 'share_0.5m_5deg', 'share_1m_10deg', 'ms_median', 'ms_p90',
           'learned_calls', 'lookalike']


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``unav bench hard``."""
    parser.add_argument('--seeds', default='0', help='generator seeds, comma-separated (0)')
    parser.add_argument('--size', default='small', help='site size (small)')
    parser.add_argument('--cache', default=str(Path.home() / '.cache' / 'unav_ros' / 'bench'),
                        help='where sites (sim/) and maps (maps/) are built once (default '
                             '%(default)s)')
    parser.add_argument('--sim-config', default='hard',
                        help="synthetic building configuration (hard; 'default' for the "
                             'original building)')
    parser.add_argument('--map', action='append', default=[],
                        help='use this map directory instead of the cached build (one per '
                             'seed, in order)')
    parser.add_argument('--site', action='append', default=[],
                        help='use this site directory instead of the cached one (one per '
                             'seed, in order)')
    parser.add_argument('--cases', default=','.join(CASES),
                        help='comma-separated cases (default %(default)s)')
    parser.add_argument('--cascade-k', type=int, default=0,
                        help='learned-matcher calls per photo in the cascade case (0: the '
                             'LocalizerConfig default)')
    parser.add_argument('--cascade-min-matches', type=int, default=None,
                        help='verified count below which the cascade calls the learned '
                             'matcher (default: LocalizerConfig)')
    parser.add_argument('--limit', type=int, default=0, help='use at most this many queries')
    parser.add_argument('--set', action='append', default=[], metavar='OPTION=VALUE',
                        help='localizer option for every case (see unav localize --help)')
    parser.add_argument('--per-query', action='store_true',
                        help='also print each query of each case')
    parser.add_argument('--json', help='also write the rows (and per-query results) here')


def case_options(case: str, base: Dict[str, Any], cascade_k: int,
                 cascade_min_matches: Optional[int]) -> Dict[str, Any]:
    """Return the localizer options of one case over the ``--set`` ones."""
    from unav_ros.localization.config import LocalizerConfig
    options = dict(base)
    if case == 'cheap':
        options['cascade_k'] = 0
    elif case == 'cascade':
        options['cascade_k'] = (cascade_k or base.get('cascade_k')
                                or LocalizerConfig().cascade_k or 3)
        if cascade_min_matches is not None:
            options['cascade_min_matches'] = cascade_min_matches
    elif case == 'learned':
        options.update(matcher='', cascade_k=0)  # '': the matcher that built the landmarks
    else:
        raise ValueError(f'unknown case {case!r} (one of {", ".join(CASES)})')
    return options


def space_at(site_meta: Dict[str, Any], x_m: float, y_m: float) -> int:
    """Return the id of the site's space (room or corridor) holding a floor point, -1: none."""
    for space in site_meta.get('spaces', []):
        for x0, y0, x1, y1 in space['rects_m']:
            if x0 <= x_m <= x1 and y0 <= y_m <= y1:
                return int(space['id'])
    return -1


def lookalike_of(site_meta: Dict[str, Any], space: int) -> int:
    """Return the space painted like ``space`` (a look-alike room pair), -1 for none."""
    for a, b in site_meta.get('lookalike_rooms', []):
        if space in (a, b):
            return int(b if space == a else a)
    return -1


def failure_kind(reason: str) -> str:
    """Return a failure reason without its numbers: 'not enough matches (best 12, ...)'."""
    return re.sub(r'\s*\(.*\)$', '', reason or '').strip() or 'unknown'


def percentile(values: Sequence[float], q: float) -> Optional[float]:
    """Return the q-th percentile of values, None when there are none."""
    return float(np.percentile(values, q)) if len(values) else None


def case_row(samples, records: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """One table row's figures from the evaluation samples and per-query records."""
    from unav_ros.evaluation.metrics import pose_shares, summarize
    s = summarize(samples)
    shares = pose_shares(samples)
    ms = [r['ms'] for r in records]
    reasons = Counter(failure_kind(r['reason']) for r in records if not r['ok'])
    return {'success': f'{s["localized"]}/{s["count"]}',
            'success_rate': s['success_rate'],
            'median_m': s['location_error_m']['median'], 'p90_m': s['location_error_m']['p90'],
            'heading_median_deg': s['direction_error_deg']['median'],
            **{f'share_{k}': v for k, v in shares.items()},
            'ms_median': percentile(ms, 50), 'ms_p90': percentile(ms, 90),
            'learned_calls': float(np.mean([r['learned_calls'] for r in records]))
            if records else 0.0,
            'lookalike': sum(bool(r.get('lookalike')) for r in records),
            'failures': dict(reasons.most_common())}


def localize_case(map_data, options: Dict[str, Any], site: Path,
                  queries: Sequence[Dict[str, str]],
                  site_data=None) -> Tuple[List, List[Dict[str, Any]]]:
    """
    Localize every query with one case's options (one warm-up photo first).

    With ``site_data`` (:class:`unav_ros.sim.site_dir.Site`) each record says whether
    the photo was placed in the look-alike twin of its room (``lookalike``,
    :func:`space_at`, :func:`lookalike_of`).
    """
    from unav_ros.evaluation.metrics import Sample
    from unav_ros.localization.config import LocalizerConfig
    from unav_ros.localization.localizer import Localizer
    localizer = Localizer(map_data, LocalizerConfig.from_dict(options))
    if queries:
        localizer.localize(site / 'queries' / queries[0]['image'])  # lazy set-up, caches
    samples, records = [], []
    for row in queries:
        res = localizer.localize(site / 'queries' / row['image'])
        sample = Sample(row['image'], row['point'], float(row['x_m']), float(row['y_m']),
                        float(row['heading_deg']), res.ok, res.reason, res.x_m, res.y_m,
                        res.heading_deg, timings_ms=res.timings_ms)
        samples.append(sample)
        lookalike = bool(sample.localized and site_data is not None and lookalike_of(
            site_data.meta, space_at(site_data.meta, sample.gt_x_m, sample.gt_y_m))
            == space_at(site_data.meta, sample.x_m, sample.y_m) != -1)
        records.append({'image': row['image'], 'ok': res.ok, 'reason': res.reason,
                        'lookalike': lookalike,
                        'error_m': sample.location_error_m,
                        'heading_error_deg': sample.direction_error_deg,
                        'source': res.position_source, 'inliers': res.num_inliers,
                        'best_matches': max((m for _, m in res.candidates), default=0),
                        'matchers': dict(Counter(res.matchers)),
                        'learned_calls': res.learned_calls, 'ms': res.timings_ms['total'],
                        'timings_ms': res.timings_ms})
    return samples, records


def site_and_map(cache: Path, seed: int, size: str, sim_config: str,
                 site_dir: Optional[str], map_dir: Optional[str]) -> Tuple[Path, Path]:
    """Return the site and its default-models map (cached, or the given ones)."""
    from unav_ros.mapping.sim_maps import cached_map
    from unav_ros.sim import cached_site
    site = (Path(site_dir) if site_dir else
            cached_site(cache / 'sim', seed=seed, size=size, config=sim_config))
    if map_dir:
        return site, Path(map_dir)
    return site, cached_map(site, cache / 'maps', 'accurate')


def run(args: argparse.Namespace) -> int:
    """Print the cheap / cascade / learned table; 2 on bad arguments."""
    from unav_ros.bench.landmark_truth import landmark_truth
    from unav_ros.bench.synthetic import read_queries
    from unav_ros.sim import load_site
    from unav_ros.localization.cli import config_from_args
    from unav_ros.localization.config import ConfigError
    from unav_ros.mapfile import load_map, MapError
    from unav_ros.models import ModelError
    try:
        seeds = parse_seeds(args.seeds)
        cases = [c.strip() for c in args.cases.split(',') if c.strip()]
        base = {k: v for k, v in config_from_args(args).to_dict().items()
                if k in _given(args)}
        per_case = {c: case_options(c, base, args.cascade_k, args.cascade_min_matches)
                    for c in cases}
        for name in ('map', 'site'):
            given = getattr(args, name)
            if given and len(given) != len(seeds):
                raise ValueError(f'--{name} given {len(given)} times for {len(seeds)} seed(s)')
    except (ValueError, ConfigError) as exc:
        print(f'unav bench hard: {exc}')
        return 2
    cache = Path(args.cache).expanduser()
    rows = []
    for i, seed in enumerate(seeds):
        start = time.perf_counter()
        site, map_dir = site_and_map(cache, seed, args.size, args.sim_config,
                                     args.site[i] if args.site else None,
                                     args.map[i] if args.map else None)
        queries = read_queries(site)[:args.limit or None]
        try:
            data = load_map(map_dir, with_features=True)
        except MapError as exc:
            print(f'unav bench hard: {exc}')
            return 1
        print(f'seed {seed} ({args.sim_config}): map {map_dir} ({time.perf_counter() - start:.0f}'
              f' s), {len(data.views)} views, {len(queries)} queries', flush=True)
        site_data = load_site(site)
        truth = landmark_truth(data, site_data)
        print(f"  landmarks: keypoints with 3D {truth['with_3d']:.1%} (floor plan "
              f"{truth['plan_share']:.1%}); within 0.1 m of the true surface: triangulated "
              f"{truth['triangulated_within_0.1m']:.1%}, floor plan "
              f"{truth['plan_within_0.1m']:.1%}", flush=True)
        for case in cases:
            try:
                samples, records = localize_case(data, per_case[case], site, queries,
                                                 site_data)
            except (ConfigError, ModelError) as exc:
                print(f'  {case}: {exc}')
                return 1
            row = {'seed': seed, 'case': case, **case_row(samples, records)}
            rows.append({**row, 'options': per_case[case], 'queries': records})
            print(_format_row(row), flush=True)
            if args.per_query:
                for r in records:
                    print(f'    {r["image"]}: {_fmt(r["error_m"])} m, '
                          f'{_fmt(r["heading_error_deg"])} deg, best {r["best_matches"]}, '
                          f'{r["matchers"]}, {r["ms"]:.0f} ms {r["reason"]}')
    print(_format_table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps({'rows': rows}, indent=1, default=str))
    return 0


def _given(args: argparse.Namespace) -> set:
    """Option names the user set (``--set`` and shortcuts), so the cases' own apply over."""
    names = {item.partition('=')[0].strip() for item in args.set}
    names |= {k for k in ('top_k', 'k_max', 'position_rule') if getattr(args, k, None)}
    return names


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f'{v:.3f}' if np.isfinite(v) else 'nan'
    return 'n/a' if v is None else str(v)


def _format_row(row: Dict[str, Any]) -> str:
    text = '  ' + ', '.join(f'{c} {_fmt(row[c])}' for c in COLUMNS[1:])
    if row['failures']:
        text += '; failures: ' + ', '.join(f'{k} x{n}' for k, n in row['failures'].items())
    return text


def _format_table(rows: List[Dict[str, Any]]) -> str:
    cells = [COLUMNS] + [[_fmt(r[c]) for c in COLUMNS] for r in rows]
    widths = [max(len(line[i]) for line in cells) for i in range(len(COLUMNS))]
    return '\n'.join('  '.join(v.ljust(w) for v, w in zip(line, widths)) for line in cells)
