"""
``unav bench tracking``: raw fixes against tracked poses on seeded synthetic walks.

For each building seed the benchmark draws walks between destinations (seeded),
renders the traveller's camera along each at ``--rate`` frames per second
(:func:`unav_ros.sim.trajectories.walk_poses`, the walk camera of the generated
site: 70 deg, 640x360, 1.45 m), localizes every frame against the building's
default map, and runs :class:`unav_ros.tracking.Tracker` over the fixes with the
map's walls. Fixes are cached per walk under ``--cache``/tracking (the
localization is the slow part; the tracker replays in milliseconds), so tracker
variants compare on exactly the same fixes.

Reported per walk and over all: position error median, p90 and max, heading error
median, the shares within (0.25 m, 2 deg), (0.5 m, 5 deg) and (1 m, 10 deg), the
share of frames with a pose, and jumps (consecutive poses more than 1.5 m apart
when the truth moved less than that) for the raw fixes and the tracked poses. The
kidnapping test splices the first half of one walk onto the second half of a walk
at least 15 m away (same building) and reports how long the track takes to be
within 1 m of the truth again.

Localizer variants (``--variants``), each on the same walks: ``free`` (the focal
length estimated per frame), ``focal`` (learned once, ``focal_learn_fixes`` 10,
kept across the walks of a building as the node keeps it for its camera) and
``focal+prior`` (as ``focal``, and each frame localized with the live tracker's
prediction as prior, as ``localizer_node`` does). The localization time per frame
(median, p90) is printed per variant: guided against unguided on the same frames.

``--sim-config hard`` runs the same on the hard building (plain walls, sparse
panoramas, look-alike rooms; :mod:`unav_ros.sim.options`) with its own default map;
the walk camera renders without the query photos' lighting changes.
"""

import argparse
import json
import math
import os
from pathlib import Path
import time
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from unav_ros.fileio import atomic_write_bytes

DEFAULT_CACHE = Path(os.environ.get('XDG_CACHE_HOME', Path.home() / '.cache')) / 'unav_ros'
MIN_WALK_M = 10.0
KIDNAP_M = 15.0
JUMP_M = 1.5
SHARES = ((0.25, 2.0), (0.5, 5.0), (1.0, 10.0))
VARIANTS = ('free', 'focal', 'focal+prior')
FOCAL_LEARN_FIXES = 10
RECORDS_VERSION = 'v2'   # v2: records carry the PnP inliers


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``unav bench tracking``."""
    parser.add_argument('--seeds', type=int, nargs='+', default=[0, 1, 2],
                        help='building seeds')
    parser.add_argument('--size', choices=('small', 'medium'), default='small')
    parser.add_argument('--sim-config', default='default',
                        help="synthetic building configuration (default; 'hard': plain walls, "
                        'sparse panoramas, look-alike rooms, see unav sim --help)')
    parser.add_argument('--walks', type=int, default=10, help='walks in all, spread over '
                        'the seeds')
    parser.add_argument('--rate', type=float, default=2.0, help='frames localized per second '
                        '(the localizer_node max_rate)')
    parser.add_argument('--cache', type=Path, default=DEFAULT_CACHE,
                        help=f'buildings, maps and fixes (default {DEFAULT_CACHE})')
    parser.add_argument('--json', type=Path, default=None, help='write the figures here')
    parser.add_argument('--variants', nargs='+', default=list(VARIANTS), choices=VARIANTS,
                        help='localizer variants to compare (default: all)')
    parser.add_argument('--preset', choices=('quick', 'default', 'accurate'), default='accurate',
                        help='map build preset (unav map build --preset; default %(default)s, '
                        "the accuracy tests' map)")


# --- walks and fixes ---------------------------------------------------------------------

def draw_walks(layout, seed: int, n: int) -> List[List[str]]:
    """Return ``n`` seeded node paths between distinct destinations, each >= 10 m."""
    import networkx as nx
    from unav_ros.sim.trajectories import walking_graph
    graph = walking_graph(layout)
    rng = np.random.default_rng(seed)
    names = [d.node for d in layout.destinations]
    walks: List[List[str]] = []
    for _ in range(200):
        if len(walks) >= n:
            break
        a, b = rng.choice(len(names), 2, replace=False)
        path = nx.shortest_path(graph, names[a], names[b], weight='weight')
        length = nx.path_weight(graph, path, 'weight')
        if length >= MIN_WALK_M and path not in walks:
            walks.append(path)
    return walks


def localize_walk(site, localizer, node_path: List[str], seed: int, rate: float,
                  tracker=None) -> List[Dict[str, Any]]:
    """
    Render the walk at ``rate`` Hz and localize every frame; one record per frame.

    With a ``tracker`` each frame is localized with its prediction as prior and the
    fix is fed back, as in ``localizer_node``.
    """
    from unav_ros.tracking import fix_from_result, prior_of
    from unav_ros.geometry import heading_to_yaw
    from unav_ros.sim import render
    from unav_ros.sim.generate import WALK_FOV_DEG, WALK_HEIGHT_M, WALK_SIZE, WALK_SPEED_M_S
    from unav_ros.sim.trajectories import walk_poses
    rng = np.random.default_rng(seed)
    poses = walk_poses(site.layout, rng, node_path, rate, WALK_SPEED_M_S, WALK_HEIGHT_M)
    records = []
    for p in poses:
        image = render.render_perspective_m(site.world, (p.x_m, p.y_m), p.height_m,
                                            p.heading_deg, WALK_FOV_DEG, *WALK_SIZE)
        prior = prior_of(tracker.predict(p.stamp_s)) if tracker is not None else None
        result = localizer.localize(image, prior=prior)
        rec = {'t': p.stamp_s, 'gt': [p.x_m, p.y_m, heading_to_yaw(p.heading_deg)],
               'ok': bool(result.ok and result.x_m is not None),
               'ms': round(result.timings_ms.get('total', 0.0), 1),
               'guided': result.guided, 'focal_source': result.focal_source}
        if rec['ok']:
            rec.update(fix=[result.x_m, result.y_m, result.yaw],
                       cov=np.asarray(result.covariance_xy).tolist(),
                       source=result.position_source, inliers=int(result.num_inliers))
        if tracker is not None:
            fix = fix_from_result(result, p.stamp_s)
            if fix is not None:
                tracker.update(fix)
        records.append(rec)
    return records


def cached_walks(args, seed: int, count: int,
                 variant: str = 'free') -> List[List[Dict[str, Any]]]:
    """Return the fix records of ``count`` walks of building ``seed`` (cached)."""
    from unav_ros.localization import LocalizerConfig
    from unav_ros.sim import load_site
    site_dir, map_dir = site_and_map(args, seed)
    site = load_site(site_dir)
    paths = draw_walks(site.layout, seed, count)
    tag = '' if variant == 'free' else '-' + variant.replace('+', '_')
    out, localizer = [], None
    for k, path in enumerate(paths):
        key = (f'{Path(map_dir).name}-walk{k}-r{args.rate:g}{tag}-{RECORDS_VERSION}-'
               f'{"_".join(path)}')
        file = args.cache / 'tracking' / (key[:60] + f'-{_digest(key)}.json')
        if file.exists():
            out.append(json.loads(file.read_text())['records'])
            continue
        if localizer is None:
            from unav_ros.localization import Localizer
            learn = FOCAL_LEARN_FIXES if 'focal' in variant else 0
            localizer = Localizer.from_map_dir(map_dir,
                                               LocalizerConfig(focal_learn_fixes=learn))
            for earlier in out:   # the walks cached before: the focal they learned
                for rec in earlier:
                    if rec.get('focal_ratio'):
                        localizer.known_focal = rec['focal_ratio']
        tracker = None
        if 'prior' in variant:
            from unav_ros.tracking import Tracker
            tracker = Tracker(None, map_walls(args, seed))
        started = time.monotonic()
        records = localize_walk(site, localizer, path, seed * 100 + k, args.rate, tracker)
        if localizer.known_focal:
            records[-1]['focal_ratio'] = localizer.known_focal
        print(f'[tracking] {variant}: seed {seed} walk {k}: {len(records)} frames localized '
              f'in {time.monotonic() - started:.0f} s', flush=True)
        file.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(file, json.dumps({'key': key, 'records': records}).encode())
        out.append(records)
    return out


def _digest(text: str) -> str:
    import hashlib
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def site_and_map(args, seed: int) -> Tuple[Path, Path]:
    """Return building ``seed``'s site (of ``--sim-config``) and its map (``--preset``, cached)."""
    from unav_ros.mapping.sim_maps import cached_map
    from unav_ros.sim import cached_site
    site_dir = cached_site(args.cache / 'sim', seed=seed, size=args.size,
                           config=getattr(args, 'sim_config', 'default'))
    return site_dir, cached_map(site_dir, args.cache / 'maps',
                                getattr(args, 'preset', 'accurate'))


def map_walls(args, seed: int):
    """Return the walls of building ``seed``'s default map."""
    from unav_ros.mapfile import load_map
    from unav_ros.tracking import walls_of_map
    return walls_of_map(load_map(site_and_map(args, seed)[1], with_features=False))


# --- tracking and scoring ----------------------------------------------------------------

def track_records(records: List[Dict[str, Any]], walls, config=None) -> List[Optional[list]]:
    """Run the tracker over one walk's records; per record the believed [x, y, yaw] or None."""
    from unav_ros.tracking import make_fix, Tracker
    tracker = Tracker(config, walls)
    out: List[Optional[list]] = []
    for rec in records:
        if not rec['ok']:
            tracker.predict(rec['t'])
            out.append(None)
            continue
        pose = tracker.update(make_fix(rec['t'], *rec['fix'], rec['cov'], rec.get('source'),
                                       rec.get('inliers')))
        out.append([pose.x_m, pose.y_m, pose.yaw] if pose.believed else None)
    return out


def score(records: List[Dict[str, Any]], estimates: List[Optional[list]]) -> Dict[str, Any]:
    """Error figures of one estimate series against the records' ground truth."""
    pos, head, jumps, last = [], [], 0, None
    for rec, est in zip(records, estimates):
        if est is None:
            continue
        gx, gy, gyaw = rec['gt']
        pos.append(math.hypot(est[0] - gx, est[1] - gy))
        head.append(abs(math.degrees((est[2] - gyaw + math.pi) % (2 * math.pi) - math.pi)))
        if last is not None:
            moved = math.hypot(est[0] - last[1][0], est[1] - last[1][1])
            truth = math.hypot(gx - last[0][0], gy - last[0][1])
            jumps += int(moved > JUMP_M and truth < JUMP_M)
        last = (rec['gt'], est)
    return {'pos': pos, 'head': head, 'jumps': jumps, 'frames': len(records)}


def summarize(parts: List[Dict[str, Any]]) -> Dict[str, Any]:
    """Pool per-walk scores into one row of figures."""
    pos = np.array([e for p in parts for e in p['pos']])
    head = np.array([e for p in parts for e in p['head']])
    frames = sum(p['frames'] for p in parts)
    if not len(pos):
        return {'poses': 0, 'frames': frames}
    row = {'poses': int(len(pos)), 'frames': int(frames),
           'coverage': round(len(pos) / max(frames, 1), 3),
           'median_m': round(float(np.median(pos)), 3),
           'p90_m': round(float(np.percentile(pos, 90)), 3),
           'max_m': round(float(pos.max()), 2),
           'heading_median_deg': round(float(np.median(head)), 2),
           'over_1m': int((pos > 1.0).sum()),
           'jumps': int(sum(p['jumps'] for p in parts))}
    for m, d in SHARES:
        row[f'within_{m:g}m_{d:g}deg'] = round(float(np.mean((pos <= m) & (head <= d))), 3)
    return row


def kidnap(walks: List[List[Dict[str, Any]]], walls, config=None) -> List[Dict[str, Any]]:
    """Splice walk halves >= 15 m apart; return the time to re-localize for each splice."""
    out = []
    for i, a in enumerate(walks):
        for j, b in enumerate(walks):
            if i == j or len(a) < 8 or len(b) < 8:
                continue
            head, tail = a[:len(a) // 2], b[len(b) // 2:]
            jump = math.dist(head[-1]['gt'][:2], tail[0]['gt'][:2])
            if jump < KIDNAP_M:
                continue
            dt = head[1]['t'] - head[0]['t']
            t0 = head[-1]['t'] + dt
            spliced = head + [dict(r, t=t0 + (r['t'] - tail[0]['t'])) for r in tail]
            est = track_records(spliced, walls, config)
            back = None
            for rec, e in zip(spliced[len(head):], est[len(head):]):
                if e is not None and math.hypot(e[0] - rec['gt'][0], e[1] - rec['gt'][1]) < 1.0:
                    back = rec['t'] - t0
                    break
            out.append({'walks': [i, j], 'jump_m': round(jump, 1),
                        'relocalized_s': None if back is None else round(back, 2)})
            break   # one splice per first walk
    return out


def run(args: argparse.Namespace) -> int:
    """Localize (or reuse) the walks, track them, print the figures per variant."""
    seeds = list(args.seeds)
    per_seed = [args.walks // len(seeds) + (1 if k < args.walks % len(seeds) else 0)
                for k in range(len(seeds))]
    figures = {}
    for variant in args.variants:
        figures[variant] = run_variant(args, variant, seeds, per_seed)
        print(f'\n=== {variant} ===')
        _print(figures[variant])
    if args.json:
        atomic_write_bytes(args.json, json.dumps(figures, indent=1).encode())
    return 0


def run_variant(args, variant: str, seeds: List[int], per_seed: List[int]) -> Dict[str, Any]:
    """Return the figures of one localizer variant."""
    raw_parts, track_parts, kidnaps, times, per_walk, ms = [], [], [], [], [], []
    guided = 0
    for seed, count in zip(seeds, per_seed):
        if count <= 0:
            continue
        walks = cached_walks(args, seed, count, variant)
        walls = map_walls(args, seed)
        for k, records in enumerate(walks):
            started = time.perf_counter()
            est = track_records(records, walls)
            times.append((time.perf_counter() - started) * 1000.0 / max(len(records), 1))
            raw = [r['fix'] if r['ok'] else None for r in records]
            raw_parts.append(score(records, raw))
            track_parts.append(score(records, est))
            per_walk.append({'seed': seed, 'walk': k, 'raw': summarize([raw_parts[-1]]),
                             'tracked': summarize([track_parts[-1]])})
            ms.extend(r['ms'] for r in records)
            guided += sum(r.get('guided') == 'guided' for r in records)
        kidnaps.extend(dict(k, seed=seed) for k in kidnap(walks, walls))
    return {'raw': summarize(raw_parts), 'tracked': summarize(track_parts),
            'per_walk': per_walk, 'kidnap': kidnaps,
            'localize_ms': {'median': round(float(np.median(ms)), 1),
                            'p90': round(float(np.percentile(ms, 90)), 1)} if ms else None,
            'guided_frames': guided,
            'tracker_ms_per_frame': round(float(np.median(times)), 2) if times else None}


def _print(figures: Dict[str, Any]) -> None:
    cols = ['poses', 'coverage', 'median_m', 'p90_m', 'max_m', 'heading_median_deg',
            'over_1m', 'jumps'] + [f'within_{m:g}m_{d:g}deg' for m, d in SHARES]
    print('\nper walk (seed/walk: raw -> tracked median / p90 / max m)')
    for w in figures['per_walk']:
        r, t = w['raw'], w['tracked']
        print(f"  {w['seed']}/{w['walk']}: {r.get('median_m')} / {r.get('p90_m')} / "
              f"{r.get('max_m')}  ->  {t.get('median_m')} / {t.get('p90_m')} / {t.get('max_m')}"
              f"  (poses {r.get('poses')} -> {t.get('poses')} of {r.get('frames')})")
    print('\n| series | ' + ' | '.join(cols) + ' |')
    print('|' + '---|' * (len(cols) + 1))
    for name in ('raw', 'tracked'):
        row = figures[name]
        print(f'| {name} | ' + ' | '.join(str(row.get(c, '')) for c in cols) + ' |')
    times = [k['relocalized_s'] for k in figures['kidnap']]
    print(f'\nkidnapping ({len(times)} splices): re-localized after (s) {times}')
    print(f"tracker: {figures['tracker_ms_per_frame']} ms per frame (median); localization "
          f"{figures['localize_ms']} ms per frame; {figures['guided_frames']} frames "
          f"answered by the prior's candidates")
