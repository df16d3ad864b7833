"""
``unav map``: build a map directory and re-run its stages.

Subcommands: ``build`` (the whole pipeline), ``graph`` (boundaries, destinations and
the navigable graph again, e.g. after editing), ``align`` (a new floor-plan
transform, then the graph), ``info`` (validate a map and print its manifest
summary), ``bench`` (time and peak memory per stage over repeated builds).
"""

import argparse
import json
import sys
from typing import Dict

from unav_ros.cli import json_object_arg
from unav_ros.mapfile import load_map, MapError, read_manifest
from unav_ros.mapping.boundaries import BoundaryError
from unav_ros.mapping.config import MapConfig, PAIR_MATCHINGS, PAIRINGS
from unav_ros.mapping.destinations import DestinationError
from unav_ros.mapping.frames import FrameError
from unav_ros.mapping.pipeline import build_map, MappingError, realign, rebuild_navigation
from unav_ros.mapping.poses import PoseFileError
from unav_ros.mapping.presets import PRESET_HELP, preset_options
from unav_ros.mapping.registration import RegistrationError
from unav_ros.models import ModelError
from unav_ros.progress import StageProgress

INPUT_ERRORS = (MapError, MappingError, BoundaryError, DestinationError, FrameError,
                PoseFileError, RegistrationError, ModelError)


def _size(text: str):
    try:
        w, h = (int(v) for v in text.lower().split('x'))
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected WxH such as 640x360, got {text!r}') from None
    return w, h


def add_build_arguments(p: argparse.ArgumentParser) -> None:
    """Add the options of ``unav map build`` (also used by ``unav map bench``)."""
    p.add_argument('--frames', required=True, help='folder of equirectangular frames or a video')
    p.add_argument('--photos', help='CSV of perspective photos in --frames with poses and '
                   'intrinsics (no slicing): name,fx,fy,cx,cy,r00..r22,cx_w,cy_w,cz_w')
    p.add_argument('--floorplan', help='floor-plan PNG')
    p.add_argument('--meters-per-pixel', type=float, help='floor-plan scale')
    p.add_argument('--poses', help='TUM trajectory (SLAM frame, y vertical) or floor-plan CSV '
                   'name,x_px,y_px,yaw_deg[,height_m]')
    p.add_argument('--correspondences', help='CSV of 3D point or frame <-> floor-plan pixel pairs')
    p.add_argument('--transform', help='JSON {"T": 2x3} floor-plan transform')
    p.add_argument('--boundary-edits', help='JSON boundary edits {"add": [...], "remove": [...]}')
    p.add_argument('--destinations', help='JSON destinations [{name, x_px, y_px[, view]}]')
    p.add_argument('--site', default='', help='site name stored in the map')
    p.add_argument('--floor', default='', help='floor name stored in the map')
    p.add_argument('--preset', default='default', choices=list(PRESET_HELP),
                   help='named build configuration; options below override it. '
                   + '; '.join(f'{k}: {v}' for k, v in PRESET_HELP.items())
                   + ' (default: %(default)s)')
    p.add_argument('--frame-step', type=int, help='read every N-th input frame (1)')
    p.add_argument('--alpha', type=int, help='keep every alpha-th frame (1)')
    p.add_argument('--beta', type=int, help='keep every beta-th view of a frame (1)')
    p.add_argument('--theta', type=float, help='degrees between views (preset; default 30)')
    p.add_argument('--fov', type=float, help='horizontal FOV of a view (deg; 75)')
    p.add_argument('--size', type=_size, help='view size WxH (640x360)')
    p.add_argument('--min-orb-keypoints', type=int,
                   help='drop views with fewer ORB keypoints (100)')
    p.add_argument('--extractor', help='local feature extractor (preset; default xfeat)')
    p.add_argument('--extractor-conf', type=json_object_arg, help='JSON options')
    p.add_argument('--matcher', help="learned matcher stored in the map for the localizer's "
                   'cascade, and the pair matcher with --pair-matching matcher (preset; '
                   'default lighterglue)')
    p.add_argument('--matcher-conf', type=json_object_arg, help='JSON options')
    p.add_argument('--global-model', help='global descriptor (vlad)')
    p.add_argument('--global-conf', type=json_object_arg, help='JSON options')
    p.add_argument('--pairing', choices=PAIRINGS,
                   help='covisible: partners that see the same floor-plan walls; parallel: '
                   'the most parallel view of the nearest frames (preset; default covisible)')
    p.add_argument('--pair-neighbours', type=int,
                   help='partners per view (covisible) or nearest frames (parallel) (6)')
    p.add_argument('--pair-matching', choices=PAIR_MATCHINGS,
                   help='guided: mutual nearest descriptors along the epipolar lines of the '
                   'known poses; matcher: --matcher, then the epipolar check (preset; '
                   'default guided)')
    p.add_argument('--drop-occluded', action=argparse.BooleanOptionalAction,
                   help='drop the triangulated landmarks that one of their views would see '
                   'through a floor-plan wall (wrong matches; default: on)')
    p.add_argument('--plan-landmarks', action=argparse.BooleanOptionalAction,
                   help='give keypoints without a triangulated landmark the point where their '
                   "ray meets a floor-plan wall or the floor, where the view's landmarks "
                   'agree (default: on)')
    p.add_argument('--camera-height-m', type=float,
                   help="the mapping camera's height over the floor, for floor landmarks "
                   '(default 0: fitted from the triangulated landmarks)')
    p.add_argument('--ceiling-height-m', type=float,
                   help='the ceiling height over the floor, for ceiling landmarks (default 0: '
                   'none; a fitted ceiling is fooled by signs over doors)')
    p.add_argument('--cache-dir', help='work cache of features, global descriptors, '
                   'matches and landmarks, so that a re-run redoes only what changed '
                   '(default: OUT.cache)')
    p.add_argument('--no-cache', action='store_true', help='keep no work cache')
    p.add_argument('--device', default='',
                   help="the models' device for the build, e.g. cuda (for the models that "
                   'take one, unless their --*-conf sets it)')
    p.add_argument('--runtime', default='', choices=('', 'torch', 'onnxruntime'),
                   help="the extractor's runtime (if it has a choice, unless "
                   '--extractor-conf sets it)')
    p.add_argument('--workers', type=int, default=0,
                   help='processes for guided matching (default 0: one per CPU)')
    p.add_argument('--clearance-m', type=float, default=0.25, help='graph edge clearance (m)')
    p.add_argument('--max-edge-m', type=float, default=12.0, help='longest graph edge (m)')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``unav map`` subcommands."""
    sub = parser.add_subparsers(dest='map_command', metavar='STAGE', required=True)
    build = sub.add_parser('build', help='build a map directory from frames and a floor plan')
    add_build_arguments(build)
    build.add_argument('--out', required=True, help='map directory to write')
    build.add_argument('--json', action='store_true', help='print the summary as JSON')

    graph = sub.add_parser('graph', help='re-run boundaries, destinations and the graph')
    graph.add_argument('--map', required=True, help='map directory')
    graph.add_argument('--boundary-edits', help='JSON boundary edits')
    graph.add_argument('--destinations', help="JSON destinations (default: keep the map's)")
    graph.add_argument('--keep-boundaries', action='store_true',
                       help='keep the stored boundaries instead of extracting them again')
    graph.add_argument('--clearance-m', type=float, default=0.25)
    graph.add_argument('--max-edge-m', type=float, default=12.0)
    graph.add_argument('--json', action='store_true', help='print the summary as JSON')

    align = sub.add_parser('align', help='new floor-plan transform, then the graph')
    align.add_argument('--map', required=True, help='map directory')
    group = align.add_mutually_exclusive_group(required=True)
    group.add_argument('--correspondences', help='CSV of point pairs')
    group.add_argument('--transform', help='JSON {"T": 2x3}')
    align.add_argument('--json', action='store_true', help='print the summary as JSON')

    info = sub.add_parser('info', help='validate a map and print its summary')
    info.add_argument('--map', required=True, help='map directory')

    bench = sub.add_parser('bench', help='time and peak memory per stage over repeated builds')
    add_build_arguments(bench)
    bench.add_argument('--out', required=True, help='scratch map directory')
    bench.add_argument('--repeat', type=int, default=3, help='builds to time')

    bench_load = sub.add_parser('bench-load', help='time load_map on a synthetic map of a size')
    bench_load.add_argument('--out', required=True, help='scratch map directory')
    bench_load.add_argument('--views', type=int, default=5000)
    bench_load.add_argument('--keypoints', type=int, default=1024, help='per view')
    bench_load.add_argument('--dim', type=int, default=64, help='local descriptor size')
    bench_load.add_argument('--global-dim', type=int, default=4096)
    bench_load.add_argument('--repeat', type=int, default=5)


# option name on the command line -> MapConfig field, for those a preset may set
_TUNABLE = {'frame_step': 'frame_step', 'alpha': 'alpha', 'beta': 'beta', 'theta': 'theta_deg',
            'fov': 'fov_deg', 'size': 'size', 'min_orb_keypoints': 'min_orb_keypoints',
            'extractor': 'extractor', 'extractor_conf': 'extractor_conf', 'matcher': 'matcher',
            'matcher_conf': 'matcher_conf', 'global_model': 'global_model',
            'global_conf': 'global_conf', 'pairing': 'pairing',
            'pair_neighbours': 'pair_neighbours', 'pair_matching': 'pair_matching',
            'drop_occluded': 'drop_occluded', 'plan_landmarks': 'plan_landmarks',
            'camera_height_m': 'camera_height_m',
            'ceiling_height_m': 'ceiling_height_m'}


def config_from_args(args: argparse.Namespace) -> MapConfig:
    """Build a :class:`MapConfig` from parsed ``build`` options: the preset, then overrides."""
    options = preset_options(args.preset)
    options.update({field: getattr(args, name) for name, field in _TUNABLE.items()
                    if getattr(args, name) is not None})
    return MapConfig(
        out=args.out, frames=args.frames, photos=args.photos, floorplan=args.floorplan,
        meters_per_pixel=args.meters_per_pixel, poses=args.poses,
        correspondences=args.correspondences, transform=args.transform,
        boundary_edits=args.boundary_edits, destinations=args.destinations, site=args.site,
        floor=args.floor, clearance_m=args.clearance_m, max_edge_m=args.max_edge_m,
        cache=not args.no_cache, cache_dir=args.cache_dir, workers=args.workers,
        device=args.device, runtime=args.runtime, **options)


def format_summary(summary: Dict) -> str:
    """Return a human-readable build summary."""
    lines = [f'map: {summary["map_dir"]}']
    if 'frames' in summary:
        lines.append(f'frames: {summary["frames"]["used"]} used of {summary["frames"]["input"]}')
    if 'views' in summary:
        v = summary['views']
        lines.append(f'views: {v["kept"]} kept, {v["dropped_orb"]} dropped (ORB), '
                     f'{v["keypoints"]} keypoints')
    if 'landmarks' in summary:
        lm = summary['landmarks']
        rep = lm['reprojection_px'] or {}
        lines.append(f'landmarks: {lm["count"]} from {lm["tracks"]} tracks, '
                     f'{lm["verified_matches"]} verified matches over {lm["pairs"]} pairs; '
                     f'reprojection median {rep.get("median")} px, p90 {rep.get("p90")} px')
    reg = summary.get('registration')
    if reg:
        pairs = ', '.join(f'{label}: {px:.2f} px' + (f' ({m:.3f} m)' if m is not None else '')
                          for label, px, m in zip(reg['pairs'], reg['residuals_px'],
                                                  reg['residuals_m'] or [None] * len(
                                                      reg['pairs'])))
        lines.append(f'registration residuals: {pairs}')
    if 'boundaries' in summary:
        lines.append(f'boundaries: {summary["boundaries"]} segments')
    if 'destinations' in summary:
        lines.append(f'destinations: {", ".join(summary["destinations"]) or "none"}')
    if 'graph' in summary:
        g = summary['graph']
        lines.append(f'graph: {g["nodes"]} nodes, {g["edges"]} edges, '
                     f'{g["components"]} component(s)')
    for s in summary.get('stages', []):
        lines.append(f'  {s["stage"]:<12} {s["seconds"]:8.2f} s  peak {s["peak_rss_mb"]:8.1f} MB')
    return '\n'.join(lines)


def run(args: argparse.Namespace) -> int:
    """Run a ``unav map`` subcommand; input errors print one line and return 2."""
    try:
        return _run(args)
    except INPUT_ERRORS as exc:
        print(f'unav map {args.map_command}: error: {exc}', file=sys.stderr)
        return 2


def _run(args: argparse.Namespace) -> int:
    if args.map_command == 'build':
        summary = build_map(config_from_args(args), progress=StageProgress(unit='step'))
    elif args.map_command == 'graph':
        summary = rebuild_navigation(args.map, args.boundary_edits, args.destinations,
                                     extract_boundaries=not args.keep_boundaries,
                                     clearance_m=args.clearance_m, max_edge_m=args.max_edge_m)
        summary['map_dir'] = args.map
    elif args.map_command == 'align':
        summary = realign(args.map, args.correspondences, args.transform)
        summary['map_dir'] = args.map
    elif args.map_command == 'info':
        data = load_map(args.map, with_features=True)
        manifest = read_manifest(args.map)
        print(json.dumps({'map_dir': args.map, 'site': data.site, 'floor': data.floor,
                          'generation': manifest['generation'], 'counts': manifest['counts'],
                          'models': manifest.get('models', {})}, indent=1))
        return 0
    elif args.map_command == 'bench-load':
        from unav_ros.mapping.bench import run_load_bench
        print(run_load_bench(args.out, args.views, args.keypoints, args.dim, args.global_dim,
                             args.repeat))
        return 0
    else:
        from unav_ros.mapping.bench import run_bench
        print(run_bench(config_from_args(args), args.repeat))
        return 0
    print(json.dumps(summary, indent=1) if args.json else format_summary(summary))
    return 0
