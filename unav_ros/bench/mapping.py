"""
``unav bench mapping``: build time, memory, landmarks per view and accuracy of each preset.

For each site size (``--sizes``), seed (``--seeds``) and variant (``--presets``:
preset names of :mod:`unav_ros.mapping.presets`, each optionally followed by
overrides in brackets, e.g. ``default[pairing=parallel,pair_matching=matcher]``
for the pipeline before co-visible pairs), the site's map is built from scratch
``--repeat`` times into a temporary folder (no work cache, so every stage does
its work), then the site's query photos are localized on it with the default
localizer. One table, all variants in the same run: seconds per stage (median of
the repeats), peak resident memory, the triangulated landmarks dropped as seen
through a wall, landmarks per view (triangulated and kept, and with the floor
plan's; min / p10 / median), and the localization figures of
``unav bench synthetic`` (success, median, p90, within 1 m, the shares within
(0.25 m, 2 deg), (0.5 m, 5 deg), (1 m, 10 deg)).
"""

import argparse
import json
from pathlib import Path
import shutil
import tempfile
import time
from typing import Any, Dict, List, Tuple

import numpy as np

from unav_ros.bench.common import parse_seeds

STAGES = ('views', 'global', 'pairs', 'matches', 'landmarks', 'plan_landmarks')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``unav bench mapping``."""
    parser.add_argument('--sizes', default='small', help='site sizes, comma-separated (small; '
                        'small,medium for both)')
    parser.add_argument('--seeds', default='0', help='generator seeds, comma-separated (0)')
    parser.add_argument('--presets', default='quick;default;accurate',
                        help='variants separated by ";": a preset name, optionally with '
                        'overrides, e.g. "default[pairing=parallel,pair_matching=matcher]" '
                        '(values JSON or text; default %(default)s)')
    parser.add_argument('--repeat', type=int, default=1, help='builds per variant (1)')
    parser.add_argument('--cache', default=str(Path.home() / '.cache' / 'unav_ros' / 'bench'),
                        help='where the sites are generated once (default %(default)s)')
    parser.add_argument('--limit', type=int, default=0, help='localize the first N queries')
    parser.add_argument('--json', help='write the rows as JSON here')


def parse_variant(text: str) -> Tuple[str, Dict[str, Any]]:
    """Return (preset, overrides) of ``name[key=value,...]``; a ValueError says what is wrong."""
    from unav_ros.cli import key_value_arg
    from unav_ros.mapping.presets import preset_options
    text = text.strip()
    name, _, rest = text.partition('[')
    preset_options(name)          # raises for an unknown preset
    overrides: Dict[str, Any] = {}
    if rest:
        if not rest.endswith(']'):
            raise ValueError(f'{text!r}: overrides go in brackets, name[key=value,...]')
        for item in filter(None, (s.strip() for s in rest[:-1].split(','))):
            key, value = key_value_arg(item)
            overrides[key] = value
    return name, overrides


def bench_variant(site: Path, preset: str, overrides: Dict[str, Any], repeat: int,
                  limit: int) -> Dict[str, Any]:
    """Build one variant ``repeat`` times from scratch; localize the queries on the last."""
    from unav_ros.bench.synthetic import localize_queries, read_queries, row_figures
    from unav_ros.localization.localizer import Localizer
    from unav_ros.mapping.pipeline import build_map
    from unav_ros.mapping.presets import preset_options
    from unav_ros.mapping.sim_maps import site_map_config
    from unav_ros.progress import StageProgress
    options = {**preset_options(preset), **overrides, 'cache': False}
    runs: List[Dict[str, Any]] = []
    tmp = Path(tempfile.mkdtemp(prefix='unav-bench-mapping-'))
    try:
        for _ in range(max(1, repeat)):
            shutil.rmtree(tmp / 'map', ignore_errors=True)
            start = time.perf_counter()
            # every stage's progress on stderr (a bar on a terminal, a line every 5 s
            # elsewhere): a medium build runs for half an hour
            summary = build_map(site_map_config(site, tmp / 'map', **options),
                                StageProgress(unit='step'))
            summary['total_s'] = time.perf_counter() - start
            runs.append(summary)
        queries = read_queries(site)[:limit or None]
        samples, _ = localize_queries(Localizer.from_map_dir(tmp / 'map'), site, queries)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    # landmarks per view as the build counted them: triangulated, then with the plan's
    triangulated = summary['landmarks']['per_view']
    plan = summary.get('plan_landmarks') or {}
    seconds = {r['stage']: [] for r in runs[0]['stages']}
    for run_ in runs:
        for r in run_['stages']:
            seconds.setdefault(r['stage'], []).append(r['seconds'])
    return {'views': summary['views']['kept'], 'pairs': summary['landmarks']['pairs'],
            'total_s': float(np.median([r['total_s'] for r in runs])),
            'stage_s': {k: float(np.median(v)) for k, v in seconds.items()},
            'peak_mb': max(r['peak_rss_mb'] for run_ in runs for r in run_['stages']),
            'landmarks': summary['landmarks']['count'],
            'triangulated': summary['landmarks']['count'] - plan.get('added', 0),
            'occluded': (summary.get('occluded') or {}).get('dropped', 0),
            'per_view_triangulated': triangulated,
            'per_view_all': plan.get('per_view', triangulated),
            **row_figures(samples)}


def _pv(d: Dict[str, float]) -> str:
    return f'{d["min"]}/{d["p10"]:.0f}/{d["median"]:.0f}'


def format_table(rows: List[Dict[str, Any]]) -> str:
    """Return the benchmark's one table."""
    head = (['site', 'variant', 'views', 'pairs', 'total s'] + [f'{s} s' for s in STAGES]
            + ['peak MB', 'through walls', 'tri/view', 'all/view', 'ok', 'median m', 'p90 m',
               '<1 m', '.25m2d', '.5m5d', '1m10d'])
    cells = [head]
    for r in rows:
        cells.append([r['site'], r['variant'], str(r['views']), str(r['pairs']),
                      f'{r["total_s"]:.0f}']
                     + [f'{r["stage_s"].get(s, 0.0):.1f}' for s in STAGES]
                     + [f'{r["peak_mb"]:.0f}', str(r['occluded']),
                        _pv(r['per_view_triangulated']),
                        _pv(r['per_view_all']), r['success'],
                        f'{r["median_m"]:.3f}' if r['median_m'] is not None else '-',
                        f'{r["p90_m"]:.3f}' if r['p90_m'] is not None else '-',
                        r['within_1m'], f'{r["share_0.25m_2deg"]:.2f}',
                        f'{r["share_0.5m_5deg"]:.2f}', f'{r["share_1m_10deg"]:.2f}'])
    widths = [max(len(c[i]) for c in cells) for i in range(len(head))]
    return '\n'.join('  '.join(v.ljust(w) for v, w in zip(c, widths)) for c in cells)


def run(args: argparse.Namespace) -> int:
    """Print the table; 2 on a bad option."""
    from unav_ros.sim import cached_site
    try:
        seeds = parse_seeds(args.seeds)
        sizes = [s.strip() for s in args.sizes.split(',') if s.strip()]
        variants = [(text.strip(), *parse_variant(text))
                    for text in args.presets.split(';') if text.strip()]
    except ValueError as exc:
        print(f'unav bench mapping: {exc}')
        return 2
    rows = []
    for size in sizes:
        for seed in seeds:
            site = cached_site(Path(args.cache).expanduser() / 'sim', seed=seed, size=size)
            for text, preset, overrides in variants:
                print(f'{size} seed {seed}: building {text} ...', flush=True)
                row = {'site': f'{size}-s{seed}', 'variant': text,
                       **bench_variant(site, preset, overrides, args.repeat, args.limit)}
                rows.append(row)
                print(format_table([row]).splitlines()[1], flush=True)
    print(format_table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=str))
    return 0
