"""
``unav bench accuracy``: relative-pose accuracy of each extractor + matcher pair.

ScanNet: rotation error (deg) of the essential-matrix pose of each of the 15
pairs (images resized to ``--width``). Fox: Sampson epipolar error (px at
``--fox-width``) of matches between neighbouring frames under the given poses.
"""

import argparse
import json
import math
import os
from pathlib import Path
import sys
import tempfile
from typing import Any, Dict, List, Tuple

from unav_ros.bench.common import DEV_DATA, format_table

# label -> (extractor, extractor conf, matcher, matcher conf)
COMBOS: Dict[str, Tuple[str, Dict[str, Any], str, Dict[str, Any]]] = {
    'xfeat+mnn': ('xfeat', {}, 'mnn', {}),
    'xfeat+lighterglue': ('xfeat', {}, 'lighterglue', {}),
    'xfeat-scm+mnn': ('xfeat', {'implementation': 'scm'}, 'mnn', {}),
    'orb+mnn': ('orb', {}, 'mnn', {}),
    'sift+mnn': ('sift', {}, 'mnn', {'ratio_threshold': 0.9}),
    'aliked+lightglue': ('aliked', {}, 'lightglue', {'features': 'aliked'}),
    'disk+lightglue': ('disk', {}, 'lightglue', {'features': 'disk'}),
    'aliked+mnn': ('aliked', {}, 'mnn', {}),
}


def write_json(path: Path, data: Any) -> None:
    """Write JSON atomically (temp file in the same folder, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix='.json', dir=path.parent)
    try:
        with os.fdopen(fd, 'w') as f:
            json.dump(data, f, indent=1, default=lambda v: None if v != v else str(v))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def combos_from_args(args: argparse.Namespace) -> Dict[str, Tuple]:
    """Return the chosen combos, adding SuperPoint ones when their weights are given."""
    combos = dict(COMBOS)
    if args.superpoint_weights:
        sp = {'weights': args.superpoint_weights}
        combos['superpoint+mnn'] = ('superpoint', sp, 'mnn', {})
        if args.superglue_weights:
            combos['superpoint+superglue'] = ('superpoint', sp, 'superglue',
                                              {'weights': args.superglue_weights})
    if args.combos:
        wanted = args.combos.split(',')
        unknown = [c for c in wanted if c not in combos]
        if unknown:
            raise ValueError(f'unknown combo(s) {", ".join(unknown)}; '
                             f'available: {", ".join(combos)}')
        combos = {c: combos[c] for c in wanted}
    return combos


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the benchmark's options."""
    parser.add_argument('--data', default=str(DEV_DATA),
                        help='folder with scannet_pairs/ and fox/ (default: %(default)s)')
    parser.add_argument('--combos', default='',
                        help=f'comma-separated extractor+matcher pairs (default: all of '
                             f'{", ".join(COMBOS)})')
    parser.add_argument('--width', type=int, default=640, help='ScanNet image width')
    parser.add_argument('--pose-method', default='pycolmap',
                        choices=('pycolmap', 'opencv', 'magsac'),
                        help='essential-matrix estimator: pycolmap LO-RANSAC (default), '
                             "OpenCV RANSAC (SuperGlue's protocol) or OpenCV MAGSAC++")
    parser.add_argument('--pose-threshold', type=float, default=2.0,
                        help='essential-matrix inlier threshold in pixels (default 2; '
                             "SuperGlue's protocol uses 1)")
    parser.add_argument('--rotations', default='0',
                        help='comma-separated in-plane rotations (deg) of the second ScanNet '
                             'image to try; the pose with the most inliers wins (default 0; '
                             'e.g. -90,-45,0,45,90,180)')
    parser.add_argument('--fox-width', type=int, default=360, help='fox image width')
    parser.add_argument('--fox-step', type=int, default=1, help='frame gap of fox pairs')
    parser.add_argument('--no-fox', action='store_true', help='skip the fox statistics')
    parser.add_argument('--superpoint-weights', help='superpoint_v1.pth')
    parser.add_argument('--superglue-weights', help='superglue_indoor.pth')
    parser.add_argument('--json', help='also write all results to this JSON file')


def run(args: argparse.Namespace) -> int:
    """Print the ScanNet rotation table and the fox epipolar summary per combo."""
    from unav_ros.bench.pose_accuracy import fox_epipolar_errors, scannet_rotation_errors
    from unav_ros.models import get_extractor, get_matcher, ModelError
    data = Path(args.data)
    for sub in ('scannet_pairs/pairs_with_gt.txt', 'fox/transforms.json'):
        if not (data / sub).is_file():
            print(f'missing {data / sub}: pass --data FOLDER', file=sys.stderr)
            return 2
    try:
        combos = combos_from_args(args)
        rotations = [float(a) for a in args.rotations.split(',')]
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    scannet: Dict[str, List[Dict[str, Any]]] = {}
    fox: List[Dict[str, Any]] = []
    for label, (ext, ext_conf, mat, mat_conf) in combos.items():
        try:
            extractor, matcher = get_extractor(ext, ext_conf), get_matcher(mat, mat_conf)
        except ModelError as exc:
            print(f'{label}: skipped: {exc}', file=sys.stderr)
            continue
        rows = scannet_rotation_errors(data / 'scannet_pairs', extractor, matcher, args.width,
                                       args.pose_method, args.pose_threshold, rotations)
        scannet[label] = rows
        errors = [r['rotation_error_deg'] for r in rows]
        print(f'{label}: {sum(e < 10 for e in errors)}/{len(errors)} pairs within 10 deg: '
              + ' '.join(f'{e:.1f}' for e in errors), flush=True)
        if not args.no_fox:
            stats = fox_epipolar_errors(data / 'fox', extractor, matcher, args.fox_width,
                                        args.fox_step)
            fox.append({'combo': label, **stats})
            print(f'{label} fox: ' + ', '.join(f'{k} {v:.3g}' for k, v in stats.items()),
                  flush=True)
    if not scannet:
        return 1
    labels = list(scannet)
    table = []
    for i, first in enumerate(next(iter(scannet.values()))):
        row: Dict[str, Any] = {'pair': first['pair']}
        for label in labels:
            row[label] = scannet[label][i]['rotation_error_deg']
        table.append(row)
    for name, test in (('within 10 deg', lambda e: e < 10), ('within 20 deg', lambda e: e < 20)):
        table.append({'pair': name, **{label: sum(test(r['rotation_error_deg'])
                                                  for r in scannet[label]) for label in labels}})
    print(f'\nScanNet relative rotation error (deg), images {args.width} px wide, '
          f'essential matrix ({args.pose_method}, {args.pose_threshold:g} px) with the given '
          f'intrinsics; second image rotated by {args.rotations} deg, most inliers kept')
    print(format_table(table, ['pair'] + labels))
    if fox:
        print(f'\nFox Sampson epipolar error of matches between frames {args.fox_step} apart, '
              f'px at {args.fox_width} px wide')
        print(format_table(fox, ['combo', 'pairs', 'matches_per_pair', 'median_px', 'p90_px',
                                 'within_1px', 'within_2px', 'within_5px']))
    if args.json:
        clean = {k: [{kk: (None if isinstance(vv, float) and math.isinf(vv) else vv)
                      for kk, vv in r.items()} for r in v] for k, v in scannet.items()}
        write_json(Path(args.json), {'scannet': clean, 'fox': fox})
    return 0
