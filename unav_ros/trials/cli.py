"""
``unav trial``: closed-loop trials in the synthetic building, and their table.

Builds (or reuses from ``--cache``) the building and its map, draws ``--n`` seeded
trials (:mod:`unav_ros.trials.scenario`), runs each through the real nodes
(:mod:`unav_ros.trials.runner`) and writes, under ``--out``: one folder per trial
(``trial.json``, ``trial.png``, the WAVs and their text, the node logs),
``trials.csv``, ``summary.json`` and ``index.html`` (every picture); the table is
printed as trials finish.
"""

import argparse
import contextlib
import csv
import html
import io
import json
import os
from pathlib import Path
import queue
import random
import sys
import threading
import time
from typing import Any, Dict, List

from unav_ros.fileio import atomic_write_bytes

DEFAULT_CACHE = Path(os.environ.get('XDG_CACHE_HOME', Path.home() / '.cache')) / 'unav_ros'
MAP_PRESETS = {'full': 'accurate', 'default': 'default', 'quick': 'quick'}  # --map: preset
MAPS = tuple(MAP_PRESETS)
LOCALIZERS = ('nodes', 'model', 'perfect')
MAX_DOMAIN_ID = 232   # the largest ROS_DOMAIN_ID with Fast DDS's default ports on Linux


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``unav trial``."""
    parser.add_argument('--seed', type=int, default=0, help='building and trial seed')
    parser.add_argument('--n', type=int, default=10, help='number of trials')
    parser.add_argument('--size', choices=('small', 'medium'), default='small')
    parser.add_argument('--out', type=Path, default=None,
                        help='output folder (default: a new one under the cache)')
    parser.add_argument('--cache', type=Path, default=DEFAULT_CACHE,
                        help=f'where buildings and maps are kept (default {DEFAULT_CACHE})')
    parser.add_argument('--map', choices=MAPS, default='default',
                        help="'full': preset accurate (XFeat + LighterGlue over parallel "
                             'pairs; 17-25 min to build on two cores); '
                             "'default' (the default): preset default (XFeat, co-visible "
                             "pairs, what unav map build makes and the tests' accuracy map; "
                             "2-3 min); 'quick': preset quick, the ORB test map (seconds, "
                             'much noisier fixes)')
    parser.add_argument('--localizer', choices=LOCALIZERS, default='nodes',
                        help="'nodes': the real speech, planner and localizer nodes, each "
                             "frame rendered and localized (minutes per trial); 'model': "
                             'guidance, tracker and speech queue in one process with a '
                             'model of the localizer (trials/localizer_model.py; seconds '
                             "per trial, for developing guidance); 'perfect': the same with "
                             'every frame localized at the true pose (guidance alone)')
    parser.add_argument('--only', type=int, nargs='*', default=None,
                        help='run only these trial indices (of the --n drawn)')
    parser.add_argument('--deviations', type=float, default=0.25,
                        help='share of trials with a scripted wrong turn or walk-past')
    parser.add_argument('--jobs', type=int, default=1,
                        help='trials run at once (each with its own nodes and ROS domain)')
    parser.add_argument('--speed', type=float, default=4.0,
                        help='simulated seconds per real second at most (localization '
                             'stops the clock anyway)')
    parser.add_argument('--latency', type=float, default=0.5,
                        help='seconds from a frame to its pose reaching the planner '
                             '(the Jetson localization time)')
    parser.add_argument('--pace', type=float, default=1.0, help='walking pace, m/s')
    parser.add_argument('--over-rotation', type=float, default=17.0,
                        help='mean over-rotation of a turn, deg (slight turns: +8 more)')
    parser.add_argument('--turn-spread', type=float, default=10.0,
                        help='standard deviation of a turn, deg')
    parser.add_argument('--domain-id', type=int, default=random.randint(101, MAX_DOMAIN_ID),
                        help='ROS_DOMAIN_ID of the first trial graph (1-232; discovery stays '
                             "on localhost; the default avoids the test suite's 1-100)")


def prepare(cache: Path, seed: int, size: str, which: str):
    """Return ``(site, map_dir)``, building what the cache lacks."""
    from unav_ros.mapping.sim_maps import cached_map
    from unav_ros.sim import cached_site, load_site
    site_dir = cached_site(cache / 'sim', seed=seed, size=size)
    preset = MAP_PRESETS[which]
    print(f'[trial] map of {site_dir.name} ({which}: preset {preset}); built once, then cached',
          flush=True)
    map_dir = cached_map(site_dir, cache / 'maps', preset)
    return load_site(site_dir), map_dir


class DomainPool:
    """
    ROS domain ids for trials run at once: one per running trial, never shared.

    Trials of different lengths finish out of order, so a domain cannot follow the
    trial's index (with two jobs, trials 2 and 4 ran at once in one domain and each
    heard the other's prompts).
    """

    def __init__(self, first: int, jobs: int) -> None:
        """Hold ``jobs`` ids from ``first`` on (wrapping within 1..MAX_DOMAIN_ID)."""
        self._free = queue.Queue()
        for j in range(max(1, jobs)):
            self._free.put(1 + (first - 1 + j) % MAX_DOMAIN_ID)

    @contextlib.contextmanager
    def domain(self):
        """Lend a free domain id while the block runs (waits for one)."""
        d = self._free.get()
        try:
            yield d
        finally:
            self._free.put(d)


def run_batch(site, map_dir: Path, specs, out: Path, domain_id: int, settings,
              echo=print, jobs: int = 1, localizer: str = 'nodes') -> Dict[str, Any]:
    """
    Run the trials, drawing each and writing the batch files; return the summary.

    ``jobs`` trials run at once, each in its own ROS domain (``domain_id + k``) with its
    own three nodes; simulated time keeps their figures independent of the load.
    ``localizer='model'``: in process, with the localizer model
    (:mod:`unav_ros.trials.model_run`).
    """
    from concurrent.futures import ThreadPoolExecutor

    from unav_ros.trials.metrics import COLUMNS, format_table, summarize
    from unav_ros.trials.picture import draw_trial
    from unav_ros.trials.runner import run_trial

    out.mkdir(parents=True, exist_ok=True)
    draw_lock, echo_lock = threading.Lock(), threading.Lock()
    domains = DomainPool(domain_id, jobs)

    def one(spec):
        started = time.monotonic()
        with echo_lock:
            echo(f'[trial] {spec.name}: to {spec.destination} ({spec.route_m} m)'
                 + (f', deviation {spec.deviation}' if spec.deviation else ''))
        if localizer in ('model', 'perfect'):
            from unav_ros.trials.model_run import run_model_trial
            result = run_model_trial(site, map_dir, spec, out / spec.name, settings,
                                     perfect=localizer == 'perfect')
        else:
            with domains.domain() as domain:
                result = run_trial(site, map_dir, spec, out / spec.name, domain, settings)
        dest = site.destination(spec.destination)
        with draw_lock:   # matplotlib's pyplot is not thread-safe
            png = draw_trial(result.to_dict(), site.floorplan_path, site.frame,
                             out / spec.name / 'trial.png', [dest['x_px'], dest['y_px']])
        with echo_lock:
            echo(f'[trial] {spec.name}: {result.end}, success {result.metrics["success"]}, '
                 f'{time.monotonic() - started:.0f} s')
            for u in result.utterances:
                echo(f'[trial]   {u.start_s:6.1f} s {"WRONG " if u.wrong else ""}"{u.text}"'
                     + (f'  ({u.reason})' if u.wrong else ''))
        return spec.name, png, result.metrics

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        done = list(pool.map(one, specs))
    pictures = done
    rows: List[Dict[str, Any]] = [m for _, _, m in done]
    summary = summarize(rows)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(COLUMNS), extrasaction='ignore')
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_bytes(out / 'trials.csv', buf.getvalue().encode())
    atomic_write_bytes(out / 'summary.json', json.dumps(
        {'summary': summary, 'trials': rows, 'map': str(map_dir)}, indent=1).encode())
    atomic_write_bytes(out / 'index.html', _index(pictures, summary).encode())
    for line in format_table(rows, summary):
        echo(line)
    return summary


def _index(pictures, summary) -> str:
    items = ''.join(
        f'<h3>{html.escape(name)}: {html.escape(m["end"])}, '
        f'{"success" if m["success"] else "failure"}</h3>'
        f'<img src="{html.escape(str(png.parent.name))}/{html.escape(png.name)}" width="800">'
        for name, png, m in pictures)
    return (f'<!doctype html><meta charset="utf-8"><title>unav trials</title>'
            f'<h1>Closed-loop trials</h1><pre>{html.escape(json.dumps(summary, indent=1))}'
            f'</pre>{items}')


def run(args: argparse.Namespace) -> int:
    """Run ``unav trial``."""
    from unav_ros.navigation.map_planner import load_map_planner
    from unav_ros.node_runner import ros_env
    from unav_ros.trials.runner import TrialSettings
    from unav_ros.trials.scenario import make_trials
    from unav_ros.trials.traveller import TravellerConfig

    if not 1 <= args.domain_id <= MAX_DOMAIN_ID:
        print(f'unav trial: --domain-id must be 1-{MAX_DOMAIN_ID}, got {args.domain_id}',
              file=sys.stderr)
        return 2
    cache = args.cache.expanduser()
    site, map_dir = prepare(cache, args.seed, args.size, args.map)
    planner = load_map_planner(map_dir).planner
    specs = make_trials(site, planner, args.seed, args.n, args.deviations)
    if args.only is not None:
        specs = [s for s in specs if s.index in set(args.only)]
    out = args.out or cache / 'trials' / time.strftime('%Y%m%d-%H%M%S')
    os.environ.update(ros_env(args.domain_id))
    traveller = TravellerConfig(pace_mps=args.pace, over_rotation_deg=args.over_rotation,
                                slight_over_rotation_deg=args.over_rotation + 8.0,
                                turn_spread_deg=args.turn_spread)
    settings = TrialSettings(speed=args.speed, latency_s=args.latency, traveller=traveller)
    summary = run_batch(site, Path(map_dir), specs, out, args.domain_id, settings,
                        echo=lambda text: print(text, flush=True), jobs=args.jobs,
                        localizer=args.localizer)
    print(f'[trial] results: {out} (trials.csv, summary.json, index.html)')
    return 0 if summary.get('unknown_sentences', 0) == 0 else 1
