"""
``unav bench``: benchmarks, one sub-benchmark per module of this folder.

Each module provides ``add_arguments(parser)`` and ``run(args) -> int``, like
the ``unav`` subcommands; add a line to BENCHMARKS when one lands.
"""

import argparse
import importlib
import sys

# name -> (module, one-line help)
BENCHMARKS = {
    'models': ('unav_ros.bench.models', 'latency (median, p90) and peak memory of each model'),
    'accuracy': ('unav_ros.bench.accuracy',
                 'ScanNet relative-rotation and fox epipolar accuracy of each matcher'),
    'localize': ('unav_ros.bench.localize',
                 'localization latency per stage (median, p90) and peak memory'),
    'runtime': ('unav_ros.bench.runtime',
                'four-node latency (image stamp -> pose, -> instruction), CPU and memory'),
    'synthetic': ('unav_ros.bench.synthetic',
                  'synthetic-building accuracy per seed under perturbations (threads, RANSAC '
                  'seed, landmark jitter, rebuild)'),
    'focal-prior': ('unav_ros.bench.focal_prior',
                    'learned focal length (free vs learned vs true) and prior-guided vs '
                    'unguided localization time and accuracy on a synthetic walk'),
    'tracking': ('unav_ros.bench.tracking',
                 'raw fixes vs tracked poses on seeded synthetic walks, and kidnapping'),
    'floorplan': ('unav_ros.bench.floorplan',
                  'boundary extraction (wall recall, precision) and navigation graph '
                  '(components, routes, bad edges) on clean and architect-style plans'),
    'hard': ('unav_ros.bench.hard',
             'cheap, cascade and learned matching on the hard synthetic building (issue 22): '
             'success, error, pose shares, time per photo'),
    'mapping': ('unav_ros.bench.mapping',
                'map build time per stage, peak memory, landmarks per view and localization '
                'accuracy of each preset on synthetic sites'),
    'voice': ('unav_ros.voice.bench', 'voice command accuracy and latency per utterance'),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """
    Add one sub-parser per benchmark (their modules import nothing heavy at import time).

    A benchmark whose module fails to import is still listed; running it
    reports the error, and the other benchmarks keep working.
    """
    sub = parser.add_subparsers(dest='benchmark', metavar='BENCHMARK')
    for name, (module, help_text) in BENCHMARKS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        try:
            importlib.import_module(module).add_arguments(p)
        except Exception as exc:  # noqa: BLE001 - any failure of an optional benchmark
            p.set_defaults(bench_import_error=f'{type(exc).__name__}: {exc}')


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmark."""
    if not getattr(args, 'benchmark', None):
        print('usage: unav bench BENCHMARK ...; benchmarks: ' + ', '.join(BENCHMARKS))
        return 2
    error = getattr(args, 'bench_import_error', None)
    if error:
        print(f'benchmark {args.benchmark!r} is unavailable: {error}', file=sys.stderr)
        return 1
    return int(importlib.import_module(BENCHMARKS[args.benchmark][0]).run(args) or 0)
