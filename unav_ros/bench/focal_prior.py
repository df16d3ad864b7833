"""
``unav bench focal-prior``: the learned focal length and prior-guided localization.

Per seed, on the synthetic site's walk (``walk/``: one camera, frames at 10 Hz; every
``--every``-th frame is used, 5: 2 Hz) and its map (the accuracy map; ``--quick``:
the ORB test map), both cached like ``unav bench synthetic``:

* Prior: every frame is localized unguided and guided in the same run (alternating
  which goes first); the guided prior is the guided run's previous fix (``--sigma``,
  ``--sigma-yaw-deg``; None for the first frame and after a failure), as a tracker
  would give it. One row each: localization time per frame (total median / p90, and
  the median of each stage), candidates matched, accuracy (position median / p90 /
  max, queries over 1 m, heading median) and, for guided, how often the guided
  candidates answered.
* Focal: the walk localized with the free focal length (the unguided run above,
  'free'), with the focal learned online after ``--focal-fixes`` confident fixes
  ('learning'), with the learned focal known from the start as a restarted node
  would load it from its store ('learned'), and with the true focal length of the
  walk's camera ('true', the reference); then unguided and guided again, both with
  the learned focal length (as the node runs with both on).
* Queries (``--no-queries`` to skip): the site's query photos come from cameras of
  different fields of view, so one learned focal length does not apply to them;
  they are localized with the free focal length and calibrated with each photo's own
  true focal length ('calibrated'), which shows what calibrated P3P changes in the
  query benchmark's tail (p90, queries over 1 m).

Failures count as errors over 1 m (and are left out of the medians).
"""

import argparse
import csv
import json
import logging
import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from unav_ros.bench.common import add_site_arguments, parse_seeds
from unav_ros.fileio import atomic_write_text

LOG = logging.getLogger(__name__)

STAGES = ('retrieval', 'match', 'verify', 'pnp', 'total')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``unav bench focal-prior``."""
    add_site_arguments(parser)
    parser.add_argument('--every', type=int, default=5,
                        help='use every N-th walk frame (5: 2 Hz of the 10 Hz walk)')
    parser.add_argument('--limit', type=int, default=0, help='use at most this many frames')
    parser.add_argument('--sigma', type=float, default=0.5, help='prior sigma_m (0.5 m)')
    parser.add_argument('--sigma-yaw-deg', type=float, default=15.0,
                        help='prior heading sigma (15 deg)')
    parser.add_argument('--focal-fixes', type=int, default=10,
                        help='confident fixes before the focal length is fixed (10)')
    parser.add_argument('--no-queries', action='store_true',
                        help='skip the query-photo run (free vs calibrated focal)')
    parser.add_argument('--set', action='append', default=[], metavar='OPTION=VALUE',
                        help='localizer option (see unav localize --help)')
    parser.add_argument('--json', help='also write the rows here')


def read_walk(site: Path) -> List[Dict[str, str]]:
    """Rows of a site's ``walk/walk.csv``."""
    with (Path(site) / 'walk' / 'walk.csv').open(encoding='utf-8') as f:
        return list(csv.DictReader(f))


def errors(result, truth: Dict[str, str]) -> Dict[str, Any]:
    """Return position (m) and heading (deg) errors of one result against its truth row."""
    from unav_ros.geometry import heading_difference_deg
    if not result.ok or result.x_m is None:
        return {'ok': False, 'error_m': None, 'heading_error_deg': None}
    err = math.hypot(result.x_m - float(truth['x_m']), result.y_m - float(truth['y_m']))
    head = (abs(heading_difference_deg(result.heading_deg, float(truth['heading_deg'])))
            if result.heading_deg is not None else None)
    return {'ok': True, 'error_m': err, 'heading_error_deg': head}


def record(name: str, result, truth: Dict[str, str]) -> Dict[str, Any]:
    """One frame's figures: errors, timings, candidates, focal, guidance."""
    return {'image': name, **errors(result, truth), 'timings_ms': dict(result.timings_ms),
            'candidates': len(result.candidates), 'guided': result.guided,
            'focal_px': result.focal_px, 'focal_source': result.focal_source,
            'focal_event': result.focal_event, 'inliers': int(result.num_inliers)}


def summary(records: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """Accuracy, time and candidate figures of one run."""
    errs = [r['error_m'] for r in records if r['ok']]
    heads = [r['heading_error_deg'] for r in records if r['heading_error_deg'] is not None]
    out: Dict[str, Any] = {
        'frames': len(records), 'ok': sum(r['ok'] for r in records),
        'median_m': _pct(errs, 50), 'p90_m': _pct(errs, 90),
        'max_m': max(errs) if errs else None,
        'over_1m': sum(1 for r in records if not r['ok'] or r['error_m'] > 1.0),
        'heading_median_deg': _pct(heads, 50),
        'candidates_median': _pct([r['candidates'] for r in records], 50),
        'guided': sum(r['guided'] == 'guided' for r in records),
        'focal_median_px': _pct([r['focal_px'] for r in records if r['focal_px']], 50)}
    for stage in STAGES:
        times = [r['timings_ms'].get(stage, 0.0) for r in records]
        out[f'{stage}_median_ms'] = _pct(times, 50)
        out[f'{stage}_p90_ms'] = _pct(times, 90)
    return out


def _pct(values: Sequence[float], q: float) -> Optional[float]:
    return float(np.percentile(np.asarray(values, np.float64), q)) if len(values) else None


def run_walk(localizer_factory, site: Path, frames: Sequence[Dict[str, str]], sigma_m: float,
             sigma_yaw: float, fixes: int, true_ratio: float) -> Dict[str, List[Dict]]:
    """Localize the walk frames in each case; return the per-frame records per case."""
    out: Dict[str, List[Dict]] = {}
    localizer = localizer_factory({})
    localizer.localize(site / 'walk' / frames[0]['image'])  # warm-up
    out.update(run_pair(localizer, site, frames, sigma_m, sigma_yaw, ''))
    localizer = localizer_factory({'focal_learn_fixes': fixes})
    out['learning'] = [record(r['image'], localizer.localize(site / 'walk' / r['image']), r)
                       for r in frames]
    learned = localizer.known_focal
    for case, ratio in (('learned', learned), ('true', true_ratio)):
        if ratio is None:
            out[case] = []
            continue
        localizer = localizer_factory({'known_focal': ratio})
        out[case] = [record(r['image'], localizer.localize(site / 'walk' / r['image']), r)
                     for r in frames]
    if learned is not None:
        localizer = localizer_factory({'known_focal': learned})
        out.update(run_pair(localizer, site, frames, sigma_m, sigma_yaw, '+learned focal'))
    out['_learned_ratio'] = learned  # type: ignore[assignment]
    return out


def run_pair(localizer, site: Path, frames: Sequence[Dict[str, str]], sigma_m: float,
             sigma_yaw: float, suffix: str) -> Dict[str, List[Dict]]:
    """Localize each frame unguided and guided (alternating which first); the records."""
    from unav_ros.localization.prior import Prior
    names = (f'unguided{suffix}', f'guided{suffix}')
    out: Dict[str, List[Dict]] = {name: [] for name in names}
    previous = None
    for i, row in enumerate(frames):
        path = site / 'walk' / row['image']
        prior = Prior.from_result(previous, sigma_m, sigma_yaw)
        for name in (names if i % 2 == 0 else names[::-1]):
            res = localizer.localize(path, prior if name.startswith('guided') else None)
            out[name].append(record(row['image'], res, row))
            if name.startswith('guided'):
                previous = res
    return out


def run_queries(localizer_factory, site: Path) -> Dict[str, List[Dict]]:
    """Localize the query photos free and calibrated with each photo's true focal length."""
    from unav_ros.bench.synthetic import read_queries
    rows = read_queries(site)
    free = localizer_factory({})
    out: Dict[str, List[Dict]] = {'free': [], 'calibrated': []}
    for row in rows:
        path = site / 'queries' / row['image']
        out['free'].append(record(row['image'], free.localize(path), row))
        free.known_focal = float(row['focal_px']) / float(row['width'])
        out['calibrated'].append(record(row['image'], free.localize(path), row))
        free.known_focal = None
    return out


def run(args: argparse.Namespace) -> int:
    """Print the prior and focal tables for each seed."""
    from unav_ros.bench.synthetic import build_site_and_map
    from unav_ros.localization.cli import config_from_args
    from unav_ros.localization.config import ConfigError, LocalizerConfig
    from unav_ros.localization.localizer import Localizer
    from unav_ros.mapfile import load_map
    try:
        seeds = parse_seeds(args.seeds)
        base = config_from_args(args).to_dict()
    except (ValueError, ConfigError) as exc:
        print(f'unav bench focal-prior: {exc}')
        return 2
    cache = Path(args.cache).expanduser()
    report = []
    for seed in seeds:
        site, map_dir, _ = build_site_and_map(cache, seed, args.size, args.preset)
        data = load_map(map_dir, with_features=True)

        def factory(options: Dict[str, Any]) -> Localizer:
            return Localizer(data, LocalizerConfig.from_dict({**base, **options}))

        frames = read_walk(site)[::max(1, args.every)][:args.limit or None]
        fovs = {float(r['fov_deg']) for r in frames}
        true_ratio = 0.5 / math.tan(math.radians(fovs.pop()) / 2.0) if len(fovs) == 1 else None
        fov_text = '/'.join(str(f) for f in sorted({float(r['fov_deg']) for r in frames}))
        print(f'seed {seed}: map {map_dir}, {len(frames)} walk frames (every {args.every}), '
              f'camera FOV {fov_text} deg', flush=True)
        walk = run_walk(factory, site, frames, args.sigma, math.radians(args.sigma_yaw_deg),
                        args.focal_fixes, true_ratio)
        learned = walk.pop('_learned_ratio')
        entry: Dict[str, Any] = {'seed': seed, 'map': str(map_dir), 'learned_ratio': learned,
                                 'true_ratio': true_ratio, 'walk': {}, 'queries': {}}
        for case, records in walk.items():
            entry['walk'][case] = {'summary': summary(records), 'frames': records}
        width = int(frames[0]['width'])
        print(f'  learned focal: {_fmt(learned and learned * width, 1)} px at {width} px '
              f'(true {_fmt(true_ratio and true_ratio * width, 1)} px); learned after frame '
              f'{_learned_at(walk["learning"])}')
        print(_prior_table({c: entry['walk'][c]['summary'] for c in
                            ('unguided', 'guided', 'unguided+learned focal',
                             'guided+learned focal') if c in entry['walk']}))
        s_u, s_g = entry['walk']['unguided']['summary'], entry['walk']['guided']['summary']
        if s_u['total_median_ms'] and s_g['total_median_ms'] is not None:
            gain = 1.0 - s_g['total_median_ms'] / s_u['total_median_ms']
            print(f'  guided median time per frame: {100 * gain:.0f} % lower than unguided')
        free = dict(entry['walk'])
        free['free'] = free.pop('unguided')
        print(_focal_table({c: free[c]['summary'] for c in ('free', 'learning', 'learned', 'true')
                            if c in free and free[c]['frames']}, 'walk'))
        if not args.no_queries:
            queries = run_queries(factory, site)
            for case, records in queries.items():
                entry['queries'][case] = {'summary': summary(records), 'frames': records}
            print(_focal_table({c: entry['queries'][c]['summary'] for c in queries},
                               'query photos'))
        report.append(entry)
    if args.json:
        atomic_write_text(Path(args.json), json.dumps(report, indent=1, default=str))
    return 0


def _learned_at(records: Sequence[Dict[str, Any]]) -> str:
    for i, r in enumerate(records):
        if r['focal_event'] == 'learned':
            return f'{i + 1} ({r["image"]})'
    return 'never'


def _fmt(v: Optional[float], digits: int = 3) -> str:
    return 'n/a' if v is None or not math.isfinite(float(v)) else f'{float(v):.{digits}f}'


def _grid(head: List[str], rows: List[List[str]]) -> str:
    cells = [head] + rows
    widths = [max(len(line[i]) for line in cells) for i in range(len(head))]
    return '\n'.join('  ' + '  '.join(v.ljust(w) for v, w in zip(line, widths))
                     for line in cells)


def _prior_table(summaries: Dict[str, Dict[str, Any]]) -> str:
    head = ['case', 'total med ms', 'total p90 ms', 'retrieval', 'match', 'verify', 'pnp',
            'cands', 'guided', 'ok', 'med m', 'p90 m', 'max m', '>1 m', 'head med deg']
    rows = [[case, _fmt(s['total_median_ms'], 0), _fmt(s['total_p90_ms'], 0),
             _fmt(s['retrieval_median_ms'], 1), _fmt(s['match_median_ms'], 0),
             _fmt(s['verify_median_ms'], 0), _fmt(s['pnp_median_ms'], 0),
             _fmt(s['candidates_median'], 0), f'{s["guided"]}/{s["frames"]}',
             f'{s["ok"]}/{s["frames"]}', _fmt(s['median_m']), _fmt(s['p90_m']),
             _fmt(s['max_m']), f'{s["over_1m"]}/{s["frames"]}', _fmt(s['heading_median_deg'], 2)]
            for case, s in summaries.items()]
    return '  prior (walk, same run):\n' + _grid(head, rows)


def _focal_table(summaries: Dict[str, Dict[str, Any]], what: str) -> str:
    head = ['focal', 'ok', 'med m', 'p90 m', 'max m', '>1 m', 'head med deg', 'focal med px',
            'total med ms']
    rows = [[case, f'{s["ok"]}/{s["frames"]}', _fmt(s['median_m']), _fmt(s['p90_m']),
             _fmt(s['max_m']), f'{s["over_1m"]}/{s["frames"]}', _fmt(s['heading_median_deg'], 2),
             _fmt(s['focal_median_px'], 1), _fmt(s['total_median_ms'], 0)]
            for case, s in summaries.items()]
    return f'  focal ({what}):\n' + _grid(head, rows)
