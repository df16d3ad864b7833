"""``unav localize``: localize photos against a map; one line (or JSON line) per image."""

import argparse
import json
import logging
from pathlib import Path
from typing import Any, Dict, List

from unav_ros.cli import key_value_arg
from unav_ros.localization.config import ConfigError, LocalizerConfig
from unav_ros.localization.localizer import Localizer
from unav_ros.mapfile import MapError
from unav_ros.models import ModelError

IMAGE_SUFFIXES = ('.jpg', '.jpeg', '.png', '.bmp', '.tif', '.tiff', '.webp')
LOG = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``unav localize``."""
    parser.add_argument('images', nargs='+', metavar='IMAGE_OR_DIR',
                        help='query photos, or folders of them')
    parser.add_argument('--map', required=True, help='map directory (unav map build)')
    parser.add_argument('--json', action='store_true', help='one JSON object per line')
    parser.add_argument('--set', action='append', default=[], metavar='OPTION=VALUE',
                        help='localizer option (LocalizerConfig field), value as JSON or text; '
                        'repeatable, e.g. --set top_k=20 --set verification=none')
    add_config_arguments(parser)


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """Shortcuts for the most used options (shared with ``unav bench localize``)."""
    parser.add_argument('--top-k', type=int, help='reference views matched first (10)')
    parser.add_argument('--k-max', type=int, help='largest K of the escalation (30)')
    parser.add_argument('--position-rule', choices=('auto', 'pnp', 'weighted'),
                        help='published position (auto)')
    parser.add_argument('--evolution', action='store_true',
                        help='add confident queries to the map (changes MAPDIR)')


def config_from_args(args: argparse.Namespace) -> LocalizerConfig:
    """Build a LocalizerConfig from --set and the shortcut options."""
    values: Dict[str, Any] = {}
    for item in args.set:
        try:
            key, value = key_value_arg(item)
        except ValueError as exc:
            raise ConfigError(f'--set {exc}') from None
        values[key] = value
    for key in ('top_k', 'k_max', 'position_rule'):
        if getattr(args, key, None) is not None:
            values[key] = getattr(args, key)
    if getattr(args, 'evolution', False):
        values['evolution'] = True
    return LocalizerConfig.from_dict(values)


def list_images(paths: List[str]) -> List[Path]:
    """Expand folders into their image files (sorted); keep files as given."""
    out: List[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out.extend(sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES))
        else:
            out.append(p)
    return out


def run(args: argparse.Namespace) -> int:
    """Localize every image; 1 when the map, the models or an option is unusable."""
    try:
        localizer = Localizer.from_map_dir(args.map, config_from_args(args))
    except (MapError, ModelError, ConfigError) as exc:
        print(f'unav localize: {exc}')
        return 1
    images = list_images(args.images)
    if not images:
        print('unav localize: no images found')
        return 1
    for path in images:
        res = localizer.localize(path)
        line = {'image': str(path), **res.to_json()}
        if args.json:
            print(json.dumps(line), flush=True)
        elif res.ok:
            print(f'{path}: x={res.x_px:.1f} y={res.y_px:.1f} px, heading {res.heading_deg:.1f} '
                  f'deg, focal {res.focal_px or float("nan"):.0f} px, {res.num_inliers} inliers, '
                  f'{res.position_source}, {res.timings_ms["total"]:.0f} ms'
                  if res.x_px is not None else
                  f'{path}: camera centre {res.cam_to_world[:, 3].round(3).tolist()}, '
                  f'{res.num_inliers} inliers', flush=True)
        else:
            print(f'{path}: failed: {res.reason}', flush=True)
    return 0
