"""
``unav eval``: localization accuracy against ground truth, and the map-density experiments.

::

    unav eval --map MAPDIR --bag BAG --out DIR [--through-nodes [--rate R]]
    unav eval --map MAPDIR --queries queries.csv --out DIR
    unav eval density --map-inputs SITE|MAPDIR|OPTIONS.json --alpha 1,5,10 --beta 1,2,3
        [--queries CSV] --out DIR
"""

import argparse
import json
import sys
from typing import List

from unav_ros.cli import json_object_arg
from unav_ros.evaluation.errors import EvalError
from unav_ros.evaluation.tables import DEFAULT_TOLERANCE_DEG, DEFAULT_TOLERANCE_M
from unav_ros.localization.cli import config_from_args
from unav_ros.localization.config import ConfigError
from unav_ros.progress import StageProgress


def _rates(text: str) -> List[int]:
    try:
        rates = [int(v) for v in text.split(',') if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected comma-separated integers, got {text!r}'
                                         ) from None
    if not rates or min(rates) < 1:
        raise argparse.ArgumentTypeError(f'rates must be integers >= 1, got {text!r}')
    return rates


def _localizer_options(p: argparse.ArgumentParser) -> None:
    p.add_argument('--set', action='append', default=[], metavar='OPTION=VALUE',
                   help='localizer option (LocalizerConfig field), e.g. --set top_k=5')
    for flag, help_text in (('--top-k', 'reference views matched first'),
                            ('--k-max', 'largest K of the escalation')):
        p.add_argument(flag, type=int, help=help_text)
    p.add_argument('--position-rule', choices=('auto', 'pnp', 'weighted'),
                   help='published position')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``unav eval`` and ``unav eval density``."""
    parser.add_argument('--map', help='map directory')
    source = parser.add_mutually_exclusive_group()
    source.add_argument('--bag', help='bag with image_raw and unav/ground_truth')
    source.add_argument('--queries', help='query CSV image,x_px,y_px,heading_deg[,point]')
    parser.add_argument('--out', help='folder for samples.csv, points.csv, report.json, '
                        'heatmap.png')
    parser.add_argument('--through-nodes', action='store_true',
                        help='play the bag into a localizer_node process (the runtime path)')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='playback speed with --through-nodes (lower: fewer dropped frames)')
    parser.add_argument('--domain-id', type=int, help='ROS domain for --through-nodes')
    parser.add_argument('--json', action='store_true', help='print the report as JSON')
    _localizer_options(parser)
    sub = parser.add_subparsers(dest='eval_command', metavar='density')
    d = sub.add_parser('density', help='map-density experiments (paper Tables 2-4)',
                       description='Rebuild maps with frame downsampling alpha and view '
                       'downsampling beta, localize the same queries on each, print Tables '
                       '2-4 and their p statistic.')
    d.add_argument('--map-inputs', required=True,
                   help='synthetic site dir, map dir (its recorded build options) or JSON '
                   'of MapConfig fields')
    d.add_argument('--alpha', type=_rates, default=[1, 5, 10, 15, 20, 25, 30, 40, 50],
                   help='frame downsampling rates, comma-separated')
    d.add_argument('--beta', type=_rates, default=[1, 2, 3, 4, 5, 6],
                   help='view downsampling rates, comma-separated')
    d.add_argument('--queries', dest='density_queries',
                   help="query CSV (default: the site's queries/queries.csv)")
    d.add_argument('--out', dest='density_out', required=True,
                   help='folder for tables.txt, density.json, per-map results and maps/')
    d.add_argument('--maps', help='folder where maps are built and reused (default OUT/maps)')
    d.add_argument('--map-options', type=json_object_arg, default={},
                   help='JSON build options over the recorded ones, e.g. {"extractor": "orb"}')
    d.add_argument('--quick', action='store_true',
                   help='small, fast maps (the test options: ORB, 6 views per frame)')
    d.add_argument('--points', type=int, default=0, help='use the first N test points')
    d.add_argument('--per-point', type=int, default=0, help='use N images per test point')
    d.add_argument('--no-grid', action='store_true',
                   help='skip the (alpha, beta) grid of Table 4')
    d.add_argument('--tolerance-m', type=float, default=DEFAULT_TOLERANCE_M,
                   help='location error counted as success in p (Tables 2, 3)')
    d.add_argument('--tolerance-deg', type=float, default=DEFAULT_TOLERANCE_DEG,
                   help='direction error counted as success in p (Table 4)')
    _localizer_options(d)


def _progress(done: int, total) -> None:
    _PROGRESS('localized', done, total or 0)


_PROGRESS = StageProgress(unit='photo')


def run(args: argparse.Namespace) -> int:
    """Run the evaluation; bad input prints one line and returns 2."""
    try:
        if args.eval_command == 'density':
            return _run_density(args)
        return _run_eval(args)
    except (EvalError, ConfigError) as exc:
        print(f'unav eval: error: {exc}', file=sys.stderr)
        return 2


def _run_eval(args: argparse.Namespace) -> int:
    from unav_ros.evaluation.evaluate import evaluate_bag, evaluate_queries
    missing = [flag for flag, value in (('--map', args.map), ('--out', args.out)) if not value]
    if not (args.bag or args.queries):
        missing.append('--bag or --queries')
    if missing:
        raise EvalError(f'missing {", ".join(missing)} (see unav eval --help)')
    if args.through_nodes and not args.bag:
        raise EvalError('--through-nodes plays a bag: give --bag')
    config = config_from_args(args)
    if args.bag:
        report = evaluate_bag(args.map, args.bag, args.out, args.through_nodes, config,
                              rate=args.rate, domain_id=args.domain_id, progress=_progress)
    else:
        report = evaluate_queries(args.map, args.queries, args.out, config, progress=_progress)
    if args.json:
        print(json.dumps(report.to_json()))
    else:
        print('\n'.join(report.summary_lines()))
        print('wrote ' + ', '.join(report.files.values()))
    return 0


def _run_density(args: argparse.Namespace) -> int:
    from unav_ros.evaluation.density import run_density
    options = {}
    if args.quick:
        from unav_ros.mapping.presets import preset_options
        options.update(preset_options('quick'))
    options.update(args.map_options)
    result = run_density(args.map_inputs, args.alpha, args.beta, args.density_queries,
                         args.density_out, map_root=args.maps, map_options=options,
                         config=config_from_args(args), max_points=args.points,
                         per_point=args.per_point, grid=not args.no_grid,
                         tolerance_m=args.tolerance_m, tolerance_deg=args.tolerance_deg,
                         progress=lambda text: print(text, file=sys.stderr, flush=True))
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        print(result.to_text())
    return 0
