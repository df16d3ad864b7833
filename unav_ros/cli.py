"""
The ``unav`` command: offline tools as subcommands.

Each subcommand lives in its own module, which provides
``add_arguments(parser: argparse.ArgumentParser) -> None`` and
``run(args: argparse.Namespace) -> int``. Modules are imported only when
their subcommand runs, so ``unav --help`` stays fast and a broken optional
dependency of one tool never breaks another.
"""

import argparse
import importlib
import json
import logging
import sys
from typing import Any, Dict, List, Optional, Tuple

# name -> (module, one-line help). Add a line here when a tool lands.
COMMANDS = {
    'demo': ('unav_ros.demo', 'run the runtime graph end to end and show what is spoken'),
    'trial': ('unav_ros.trials.cli', 'closed-loop trials: a simulated traveller follows the '
              'spoken prompts'),
    'bag': ('unav_ros.bag.cli', 'record, play and make rosbag2 bags (Jazzy format)'),
    'say': ('unav_ros.speech.cli', 'speak a sentence with the configured TTS engine'),
    'sim': ('unav_ros.sim.cli', 'generate the synthetic building with exact ground truth'),
    'map': ('unav_ros.mapping.cli', 'build a map directory from 360 frames and a floor plan'),
    'editor': ('unav_ros.editor.cli', 'serve the floor-plan aligner and boundary editor'),
    'route': ('unav_ros.navigation.cli', 'plan a route on a map, with its spoken instructions'),
    'bench': ('unav_ros.bench.cli', 'benchmarks: model latency and memory, matcher accuracy'),
    'eval': ('unav_ros.evaluation.cli', 'accuracy against ground truth; map-density tables'),
    'localize': ('unav_ros.localization.cli', 'localize photos against a map (position, heading)'),
}


def json_object_arg(text: str) -> Dict[str, Any]:
    """Parse an argparse value that must be a JSON object (model options and the like)."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f'not JSON: {exc}') from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError('expected a JSON object')
    return value


def key_value_arg(item: str) -> Tuple[str, Any]:
    """Parse ``KEY=VALUE`` (the value as JSON where it parses, else the text); ValueError."""
    key, sep, raw = item.partition('=')
    if not sep or not key.strip():
        raise ValueError(f'{item!r}: expected OPTION=VALUE')
    try:
        return key.strip(), json.loads(raw)
    except json.JSONDecodeError:
        return key.strip(), raw.strip()


def build_parser(load: Optional[str] = None) -> argparse.ArgumentParser:
    """Build the argument parser; fully populate only the subcommand ``load``."""
    parser = argparse.ArgumentParser(prog='unav', description=__doc__.splitlines()[0])
    parser.add_argument('-v', '--verbose', action='store_true', help='debug logging')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == load:
            importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of the ``unav`` console script."""
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if a in COMMANDS), None)
    args = build_parser(load=command).parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format='%(levelname)s %(name)s: %(message)s')
    if args.command is None:
        build_parser().print_help()
        return 2
    module = importlib.import_module(COMMANDS[args.command][0])
    try:
        return int(module.run(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
