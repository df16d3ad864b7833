"""``unav sim``: generate the synthetic building, or benchmark its renderer."""

import argparse
import logging
from pathlib import Path
from typing import Tuple

from unav_ros.progress import StageProgress
from unav_ros.sim.generate import generate_site, PLANS
from unav_ros.sim.options import CONFIGS, make_options, PLAN_STYLES, SimOptions

LOG = logging.getLogger(__name__)

# One flag per SimOptions field: (field, metavar, help with unit and default).
OPTION_FLAGS = (
    ('plain_wall_share', 'FRAC', 'share 0-1 (by length) of wall sides painted plain, no posters '
     'or signs (default 0; hard 0.6)'),
    ('furniture_per_room', 'MIN,MAX', 'furniture boxes per room, 0.75-2.0 m high, clear of '
     'paths (count; default 0,0; hard 1,3)'),
    ('query_gain_range', 'MIN,MAX', 'exposure gain of the query photos relative to the '
     'panoramas (factor; default 0.75,1.25; hard 0.55,1.45)'),
    ('query_noise_range', 'MIN,MAX', 'sensor noise sigma of the query photos (grey levels; '
     'default 1,4; hard 2,6)'),
    ('white_balance', 'FRAC', 'blue and red gains of query (and walk) photos drawn from '
     '1 +- FRAC (factor; default 0 = none; hard 0.2)'),
    ('walk_lighting', 'BOOL', 'degrade the walk frames too: one gain, white balance and noise '
     'level per walk (true/false; default false; hard true)'),
    ('pano_spacing_m', 'M', 'corridor panorama spacing (m; default none = 3.5 small, 1.5 '
     'medium; hard 7)'),
    ('room_panoramas', 'MIN,MAX', 'panoramas per room, 1-3 (count; default none = 2; '
     'hard 1,3)'),
    ('query_min_pano_m', 'M', 'least distance from a test point to every panorama (m; '
     'default 0.5; hard 1)'),
    ('query_max_pano_m', 'M', 'greatest distance from a test point to its nearest panorama '
     '(m; default none; hard 3)'),
    ('lookalike_pairs', 'N', 'room pairs painted alike (pairs; default 0; hard 2)'),
    ('plan_style', 'STYLE', f'floor-plan style, one of {", ".join(PLAN_STYLES)} '
     '(default clean; hard architect)'),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``unav sim``."""
    parser.add_argument('--seed', type=int, default=0, help='random seed (default 0)')
    parser.add_argument('--out', type=Path, help='output directory (created; a previous site '
                        'there is replaced)')
    parser.add_argument('--size', choices=sorted(PLANS), default='small',
                        help='building size (default small)')
    parser.add_argument('--image-format', choices=('jpg', 'png'), default='jpg',
                        help='format of the rendered frames (default jpg, quality 95)')
    parser.add_argument('--mp4', action='store_true', help='also write mapping/mapping.mp4')
    parser.add_argument('--query-tilt', type=float, default=0.0, metavar='DEG',
                        help='tilt queries up/down by up to DEG and roll them by up to DEG/2 '
                        '(hand-held photos; default 0 = level)')
    parser.add_argument('--config', choices=sorted(CONFIGS), default='default',
                        help='named set of building options (default: the original building; '
                        'hard: plain walls, furniture, lighting changes, sparse panoramas, '
                        'far photos, look-alike rooms, architect plan); the flags below '
                        'override single options')
    group = parser.add_argument_group('building options (override --config)')
    for name, metavar, text in OPTION_FLAGS:
        group.add_argument('--' + name.replace('_', '-'), dest='opt_' + name, metavar=metavar,
                           default=None, help=text)
    parser.add_argument('--workers', type=int, default=None,
                        help='render threads (default: up to 2)')
    parser.add_argument('--bench', action='store_true',
                        help='print renderer timings (median, p90) instead of generating')
    parser.add_argument('--repeats', type=int, default=10, help='repetitions for --bench')


def options_from_args(args: argparse.Namespace) -> Tuple[SimOptions, str]:
    """
    Return the options of ``--config`` and the option flags, and the config name to record.

    The name is the ``--config`` one unless a flag changed an option ('custom');
    raises ``ValueError`` for a bad value.
    """
    overrides = {name: getattr(args, 'opt_' + name, None) for name, _, _ in OPTION_FLAGS}
    config = getattr(args, 'config', 'default')
    options = make_options(config, overrides)
    return options, (config if options == CONFIGS[config] else 'custom')


def run(args: argparse.Namespace) -> int:
    """Run ``unav sim``."""
    if args.bench:
        from unav_ros.sim.bench import run_bench
        for line in run_bench(args.seed, args.size, args.repeats):
            print(line)
        return 0
    if args.out is None:
        print('unav sim: --out DIR is required (or --bench)')
        return 2

    progress = StageProgress(unit='image')
    try:
        options, config = options_from_args(args)
        out = generate_site(args.out, seed=args.seed, size=args.size,
                            image_format=args.image_format, mp4=args.mp4, workers=args.workers,
                            progress=progress, query_tilt_deg=args.query_tilt, options=options,
                            config=config)
    except (ValueError, OSError) as exc:
        print(f'unav sim: {exc}')
        return 1
    print(f'site written to {out} (site.json, floorplan.png, overview.png, mapping/, '
          'queries/, walk/)')
    return 0
