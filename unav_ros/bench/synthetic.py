"""
``unav bench synthetic``: accuracy on synthetic buildings, and its spread under perturbations.

For each seed of the generator (``--seeds``), the site and its map are built once
into ``--cache`` (preset ``accurate`` by default, the pipeline before co-visible pairs;
``--preset`` names another, ``--quick`` is the ORB test map), then the site's
query photos are localized under each perturbation a different machine or run could
bring (``--perturbations``):

* ``base``: the options as given (``--set``);
* ``threadsN``: the extractor on N torch threads;
* ``ransacN``: RANSAC seed N (pycolmap LO-RANSAC, OpenCV verification order);
* ``jitterC``: every landmark moved by Gaussian noise of C cm per axis (seed 1);
* ``rebuilt`` (with ``--rebuild``): the same map built again from scratch into a
  temporary folder; its landmarks and per-query results are compared with the cached
  build's and the command fails (exit 1) when they differ.

One row per (seed, perturbation): success, position median / p90 / max, the count
within 1 m (failures count as misses), the shares within (0.25 m, 2 deg),
(0.5 m, 5 deg) and (1 m, 10 deg) of all queries, heading median, and whether the
row meets the synthetic targets (success >= 95 %, median <= 0.3 m, >= 90 % within
1 m, heading median <= 2 deg). Exit 1 when a row misses them (``--no-check`` to
only print).
"""

import argparse
import csv
import json
import logging
import math
from pathlib import Path
import shutil
import tempfile
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from unav_ros.bench.common import add_site_arguments, parse_seeds
from unav_ros.evaluation.metrics import pose_shares, Sample, summarize
from unav_ros.geometry import transform_scale

LOG = logging.getLogger(__name__)

DEFAULT_PERTURBATIONS = 'base,threads2,ransac1,ransac2,ransac3,jitter1'
TARGETS = {'success': 0.95, 'median_m': 0.3, 'within_1m': 0.9, 'heading_deg': 2.0}
COLUMNS = ['seed', 'case', 'success', 'median_m', 'p90_m', 'max_m', 'within_1m',
           'share_0.25m_2deg', 'share_0.5m_5deg', 'share_1m_10deg', 'heading_median_deg',
           'targets']


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``unav bench synthetic``."""
    add_site_arguments(parser)
    parser.add_argument('--perturbations', default=DEFAULT_PERTURBATIONS,
                        help='comma-separated cases (default %(default)s)')
    parser.add_argument('--rebuild', action='store_true',
                        help='also build each map again and compare it with the cached one')
    parser.add_argument('--limit', type=int, default=0, help='use at most this many queries')
    parser.add_argument('--set', action='append', default=[], metavar='OPTION=VALUE',
                        help='localizer option (see unav localize --help)')
    parser.add_argument('--per-query', action='store_true',
                        help='also print each query error of each case')
    parser.add_argument('--no-check', action='store_true',
                        help='exit 0 even when a row misses the targets')
    parser.add_argument('--json', help='also write the rows (and per-query results) here')


def parse_case(name: str) -> Tuple[str, float]:
    """Split a perturbation name into its kind and number: 'ransac2' -> ('ransac', 2.0)."""
    for kind in ('threads', 'ransac', 'jitter'):
        if name.startswith(kind):
            try:
                return kind, float(name[len(kind):] or 1)
            except ValueError:
                break
    if name in ('base', 'rebuilt'):
        return name, 0.0
    raise ValueError(f'unknown perturbation {name!r} (base, threadsN, ransacN, jitterC, '
                     f'rebuilt)')


def read_queries(site: Path) -> List[Dict[str, str]]:
    """Rows of a site's ``queries/queries.csv``."""
    with (Path(site) / 'queries' / 'queries.csv').open(encoding='utf-8') as f:
        return list(csv.DictReader(f))


def jitter_landmarks(localizer, sigma_m: float, seed: int = 1) -> None:
    """Move every landmark of a localizer's map by N(0, sigma_m) per axis (in memory)."""
    data = localizer.map
    metres_per_unit = float(data.meters_per_pixel) * transform_scale(data.T)
    rng = np.random.default_rng(seed)
    xyz = np.asarray(data.landmarks_xyz, np.float64)
    data.landmarks_xyz = xyz + rng.normal(0.0, sigma_m / metres_per_unit, xyz.shape)


def localize_queries(localizer, site: Path, rows: Sequence[Dict[str, str]]
                     ) -> Tuple[List[Sample], List[Dict[str, Any]]]:
    """Localize each query photo; return evaluation samples and per-query records."""
    samples, records = [], []
    for row in rows:
        res = localizer.localize(Path(site) / 'queries' / row['image'])
        sample = Sample(row['image'], row['point'], float(row['x_m']), float(row['y_m']),
                        float(row['heading_deg']), res.ok, res.reason, res.x_m, res.y_m,
                        res.heading_deg, timings_ms=res.timings_ms)
        samples.append(sample)
        records.append({'image': row['image'], 'ok': res.ok, 'reason': res.reason,
                        'x_m': res.x_m, 'y_m': res.y_m, 'heading_deg': res.heading_deg,
                        'source': res.position_source, 'inliers': res.num_inliers,
                        'error_m': sample.location_error_m,
                        'heading_error_deg': sample.direction_error_deg})
    return samples, records


def row_figures(samples: Sequence[Sample]) -> Dict[str, Any]:
    """One table row's figures (see the module docstring) and whether it meets the targets."""
    s = summarize(samples)
    n = s['count']
    loc, ang = s['location_error_m'], s['direction_error_deg']
    within = round(s['within_m'] * n) if n else 0  # summarize's share within 1 m, as a count
    shares = pose_shares(samples)
    fig = {'success': f'{s["localized"]}/{n}', 'median_m': loc['median'], 'p90_m': loc['p90'],
           'max_m': loc['max'], 'within_1m': f'{within}/{n}',
           'heading_median_deg': ang['median'],
           **{f'share_{k}': v for k, v in shares.items()}}
    ok = (n and s['localized'] >= TARGETS['success'] * n and within >= TARGETS['within_1m'] * n
          and loc['median'] is not None and loc['median'] <= TARGETS['median_m']
          and ang['median'] <= TARGETS['heading_deg'])
    fig['targets'] = 'met' if ok else 'MISSED'
    return fig


def build_site_and_map(cache: Path, seed: int, size: str, preset: str,
                       fresh: Optional[Path] = None) -> Tuple[Path, Path, float]:
    """Return (site, map, build seconds): cached, or built anew into ``fresh``."""
    from unav_ros.mapping.sim_maps import cached_map
    from unav_ros.sim import cached_site
    site = cached_site(cache / 'sim', seed=seed, size=size)
    start = time.perf_counter()
    map_dir = cached_map(site, fresh if fresh is not None else cache / 'maps', preset)
    return site, map_dir, time.perf_counter() - start


def compare_maps(a: Path, b: Path) -> List[str]:
    """Return the differences between two builds' landmarks and views (empty: identical)."""
    from unav_ros.mapfile import load_map
    ma, mb = load_map(a, with_features=True), load_map(b, with_features=True)
    diffs = []
    if len(ma.landmarks_xyz) != len(mb.landmarks_xyz):
        diffs.append(f'landmarks {len(ma.landmarks_xyz)} vs {len(mb.landmarks_xyz)}')
    elif not np.array_equal(ma.landmarks_xyz, mb.landmarks_xyz):
        diffs.append('landmark positions differ (max '
                     f'{np.abs(ma.landmarks_xyz - mb.landmarks_xyz).max():.2e})')
    if ma.views.names != mb.views.names:
        diffs.append(f'views {len(ma.views)} vs {len(mb.views)}')
    elif not np.array_equal(ma.global_descriptors, mb.global_descriptors):
        diffs.append('global descriptors differ')
    return diffs


def compare_records(a: Sequence[Dict[str, Any]], b: Sequence[Dict[str, Any]]) -> List[str]:
    """Return the queries whose result differs between two runs (empty: identical)."""
    keys = ('ok', 'x_m', 'y_m', 'heading_deg', 'inliers')
    return [ra['image'] for ra, rb in zip(a, b) if any(ra[k] != rb[k] for k in keys)]


def _localizer(map_dir: Path, base: Dict[str, Any], kind: str, value: float):
    from unav_ros.localization.config import LocalizerConfig
    from unav_ros.localization.localizer import Localizer
    options = dict(base)
    if kind == 'threads':
        options['num_threads'] = int(value)
    elif kind == 'ransac':
        options['ransac_seed'] = int(value)
    localizer = Localizer.from_map_dir(map_dir, LocalizerConfig.from_dict(options))
    if kind == 'jitter':
        jitter_landmarks(localizer, value / 100.0)
    return localizer


def run(args: argparse.Namespace) -> int:
    """Print the perturbation table; 1 when a row misses the targets or a rebuild differs."""
    from unav_ros.localization.cli import config_from_args
    from unav_ros.localization.config import ConfigError
    try:
        seeds = parse_seeds(args.seeds)
        cases = [c.strip() for c in args.perturbations.split(',') if c.strip()]
        parsed = [(c, *parse_case(c)) for c in cases]
        base = config_from_args(args).to_dict()
    except (ValueError, ConfigError) as exc:
        print(f'unav bench synthetic: {exc}')
        return 2
    cache = Path(args.cache).expanduser()
    rows, failed = [], False
    for seed in seeds:
        site, map_dir, seconds = build_site_and_map(cache, seed, args.size, args.preset)
        queries = read_queries(site)[:args.limit or None]
        print(f'seed {seed}: map {map_dir} ({seconds:.0f} s), {len(queries)} queries',
              flush=True)
        jobs = list(parsed)
        if args.rebuild:
            jobs.append(('rebuilt', 'rebuilt', 0.0))
        records_by_case: Dict[str, List[Dict[str, Any]]] = {}
        for name, kind, value in jobs:
            tmp = None
            target = map_dir
            if kind == 'rebuilt':
                tmp = Path(tempfile.mkdtemp(prefix='unav-rebuild-'))
                _, target, build_s = build_site_and_map(cache, seed, args.size, args.preset, tmp)
                diffs = compare_maps(map_dir, target)
                print(f'  rebuilt in {build_s:.0f} s: '
                      f'{"identical map" if not diffs else "; ".join(diffs)}', flush=True)
                failed |= bool(diffs)
            try:
                start = time.perf_counter()
                samples, records = localize_queries(
                    _localizer(target, base, kind, value), site, queries)
            finally:
                if tmp is not None:
                    shutil.rmtree(tmp, ignore_errors=True)
            records_by_case[name] = records
            row = {'seed': seed, 'case': name, **row_figures(samples)}
            rows.append({**row, 'seconds': time.perf_counter() - start, 'queries': records})
            failed |= row['targets'] != 'met' and not args.no_check
            print(_format_row(row), flush=True)
            if args.per_query:
                for r in records:
                    print(f'    {r["image"]}: {_fmt(r["error_m"])} m, '
                          f'{_fmt(r["heading_error_deg"])} deg, {r["source"]}, '
                          f'{r["inliers"]} inliers {r["reason"]}')
        if 'base' in records_by_case and 'rebuilt' in records_by_case:
            differ = compare_records(records_by_case['base'], records_by_case['rebuilt'])
            print(f'  rebuilt vs base: {len(differ)} queries differ {differ}', flush=True)
            failed |= bool(differ)
    print(_format_table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps({'rows': rows, 'targets': TARGETS}, indent=1))
    return 1 if failed else 0


def _fmt(v: Optional[float]) -> str:
    return 'nan' if v is None or not math.isfinite(v) else f'{v:.3f}'


def _format_row(row: Dict[str, Any]) -> str:
    return '  ' + ', '.join(f'{c} {_fmt(row[c]) if isinstance(row[c], float) else row[c]}'
                            for c in COLUMNS[1:] if c in row)


def _format_table(rows: List[Dict[str, Any]]) -> str:
    cells = [COLUMNS] + [[_fmt(r[c]) if isinstance(r[c], float) else str(r[c])
                          for c in COLUMNS] for r in rows]
    widths = [max(len(line[i]) for line in cells) for i in range(len(COLUMNS))]
    return '\n'.join('  '.join(v.ljust(w) for v, w in zip(line, widths)) for line in cells)
