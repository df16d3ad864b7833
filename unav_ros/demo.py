"""
``unav demo``: a traveller's walk through the synthetic building, end to end.

By default a closed-loop trial (:mod:`unav_ros.trials`): a simulated traveller
starts in the Restroom of the synthetic building (seed 0), asks for Room 102, and
walks acting on what the speech node says, while the camera at their true pose
feeds ``localizer_node``. It prints what they heard, the judge's verdict on each
prompt, the trial's figures and the picture (``trial.png``).

``unav demo --replay``: the open-loop replay of the recorded walk:

1. Generate the synthetic building (cached after the first run).
2. Build its map (cached).
3. Turn the traveller's recorded walk into a rosbag2 bag (cached).
4. Start ``speech_node``, ``planner_node`` and ``localizer_node`` as processes,
   exactly as ``ros2 run`` would, with the shipped ``config/backpack.yaml``.
5. Ask for the walk's destination on ``unav/destination`` and play the bag into
   the graph at its recorded rate (the bag stands in for ``camera_node``).
6. Print what the traveller heard (the instructions and the WAV files written)
   and how well every frame was localized against the walk's ground truth.

Everything runs on this machine; ROS discovery stays on localhost in a private
domain.
"""

import argparse
import json
import math
import os
from pathlib import Path
import random
import statistics
import threading
import time
from typing import Dict, List

from unav_ros.geometry import (FloorPlanFrame, heading_difference_deg, quaternion_to_yaw,
                               yaw_to_heading)
from unav_ros.node_runner import ros_env, start_node

DEFAULT_CACHE = Path(os.environ.get('XDG_CACHE_HOME', Path.home() / '.cache')) / 'unav_ros'
# The demo's map is preset 'default' of unav_ros.mapping.presets, what `unav map build`
# makes (XFeat, a view every 30 degrees, co-visible pairs; about 2.5 minutes to build on
# two cores, once): it localizes the small building's queries as well as preset
# 'accurate' (LighterGlue, about 17 minutes) on seeds 0-2; --quick-map takes the ORB
# test map (preset 'quick', seconds to build, much noisier fixes).


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``unav demo``."""
    parser.add_argument('--out', type=Path, default=None,
                        help='output folder for WAVs and logs (default: a new one in the cache)')
    parser.add_argument('--cache', type=Path, default=DEFAULT_CACHE,
                        help=f'where the building, map and bag are kept (default {DEFAULT_CACHE})')
    parser.add_argument('--replay', action='store_true',
                        help='open loop: play the recorded walk into the nodes instead of '
                             'running a closed-loop trial')
    parser.add_argument('--quick-map', action='store_true',
                        help='use the ORB test map (preset quick: seconds to build, much '
                             'noisier fixes) instead of the XFeat map (preset default)')
    parser.add_argument('--domain-id', type=int, default=random.randint(1, 100),
                        help='ROS_DOMAIN_ID of the demo graph (discovery stays on localhost)')


def _step(text: str) -> float:
    print(f'[demo] {text}', flush=True)
    return time.monotonic()


def _done(started: float, what: str = 'done') -> None:
    print(f'[demo]   {what} in {time.monotonic() - started:.1f} s', flush=True)


def prepare(cache: Path, quick_map: bool = False):
    """Return ``(site_dir, map_dir, bag)``, building whatever the cache lacks."""
    from unav_ros.bag import images_to_bag
    from unav_ros.mapping.sim_maps import cached_map
    from unav_ros.sim import cached_site

    started = _step('1/3 synthetic building (seed 0, small)')
    site = cached_site(cache / 'sim', seed=0, size='small')
    _done(started, f'{site}')
    preset = 'quick' if quick_map else 'default'
    started = _step(f'2/3 map of the building (preset {preset})')
    map_dir = cached_map(site, cache / 'maps', preset)
    _done(started, f'{map_dir}')
    meta = json.loads((site / 'site.json').read_text())
    bag = cache / 'bags' / f'{site.name}-walk'
    started = _step("3/3 rosbag2 bag of the traveller's walk")
    if not bag.exists():
        bag.parent.mkdir(parents=True, exist_ok=True)
        plan = FloorPlanFrame(float(meta['meters_per_pixel']), int(meta['floorplan_height_px']))
        images_to_bag(site / 'walk', site / 'walk' / 'walk.csv', bag, plan)
    _done(started, f'{bag}')
    return site, map_dir, bag


def _accuracy(poses, statuses, truth) -> List[str]:
    from unav_ros.bag import ground_truth_at

    errors, heading_errors = [], []
    for pose in poses:
        stamp = pose.header.stamp.sec * 10**9 + pose.header.stamp.nanosec
        gt = ground_truth_at(truth, stamp, tolerance_ns=1_000_000)
        if gt is None:
            continue
        p, q = pose.pose.pose.position, pose.pose.pose.orientation
        errors.append(math.hypot(p.x - gt.x_m, p.y - gt.y_m))
        heading = yaw_to_heading(quaternion_to_yaw(q.x, q.y, q.z, q.w))
        heading_errors.append(heading_difference_deg(heading, gt.heading_deg))
    attempts = [s for s in statuses if 'stamp' in s]
    lines = [f'localization attempts: {len(attempts)}, poses published: {len(poses)} '
             f'({len(poses) / max(1, len(attempts)):.0%}), frames dropped while busy: '
             f'{max((s.get("frames_dropped", 0) for s in attempts), default=0)}']
    if errors:
        errors.sort()
        p90 = errors[min(len(errors) - 1, int(0.9 * len(errors)))]
        lines.append(f'position error: median {statistics.median(errors):.2f} m, p90 '
                     f'{p90:.2f} m, within 1 m: {sum(e <= 1 for e in errors) / len(errors):.0%}')
        lines.append(f'heading error: median {statistics.median(heading_errors):.1f} deg')
    latencies = [s['latency_ms'] for s in attempts if 'latency_ms' in s]
    if latencies:
        lines.append(f'localization time per frame: median {statistics.median(latencies):.0f} ms')
    return lines


def run(args: argparse.Namespace) -> int:
    """Run the demo: a closed-loop trial, or with ``--replay`` the recorded walk."""
    return run_replay(args) if args.replay else run_closed_loop(args)


def run_closed_loop(args: argparse.Namespace) -> int:
    """Walk a simulated traveller from the Restroom to Room 102 on what they hear."""
    from unav_ros.node_runner import ros_env
    from unav_ros.trials.cli import prepare as prepare_trial, run_batch
    from unav_ros.trials.runner import TrialSettings
    from unav_ros.trials.scenario import TrialSpec, walk_heading

    cache = args.cache.expanduser()
    started = _step('synthetic building (seed 0, small) and its map (built once, cached)')
    site, map_dir = prepare_trial(cache, 0, 'small', 'quick' if args.quick_map else 'default')
    _done(started)
    walk = site.meta['walk']
    a, b = (site.frame.px_to_m(p) for p in walk['route_px'][:2])
    spec = TrialSpec(index=0, seed=0, size='small', start_x_m=float(a[0]),
                     start_y_m=float(a[1]), start_heading_deg=walk_heading(a, b),
                     destination=walk['goal'], route_m=float(walk['route_length_m']),
                     fov_deg=70.0, camera_height_m=1.45)
    out = args.out or cache / 'demo_runs' / time.strftime('%Y%m%d-%H%M%S')
    os.environ.update(ros_env(args.domain_id))
    print(f'[demo] traveller in the {walk["start"]}: "Take me to {walk["goal"]}." '
          '(closed loop: they walk on what they hear; --replay plays the recorded walk)',
          flush=True)
    summary = run_batch(site, Path(map_dir), [spec], out, args.domain_id,
                        TrialSettings(speed=2.0), echo=lambda text: print(text, flush=True))
    print(f'[demo] picture: {out / spec.name / "trial.png"}; spoken WAVs and their text: '
          f'{out / spec.name / "wav"}; node logs: {out / spec.name / "logs"}')
    return 0 if summary.get('success_rate') == 1.0 else 1


def run_replay(args: argparse.Namespace) -> int:
    """Play the recorded walk into the nodes and print what the traveller hears."""
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from std_msgs.msg import String

    from unav_ros.bag import read_ground_truth
    from unav_ros.ros.bag_play import play_bag
    from unav_ros.ros.client import RosClient

    cache = args.cache.expanduser()
    site, map_dir, bag = prepare(cache, args.quick_map)
    goal = json.loads((site / 'site.json').read_text())['walk']['goal']
    out = args.out or cache / 'demo_runs' / time.strftime('%Y%m%d-%H%M%S')
    out.mkdir(parents=True, exist_ok=True)
    wav = out / 'wav'
    from ament_index_python.packages import get_package_share_directory
    params = Path(get_package_share_directory('unav_ros')) / 'config' / 'backpack.yaml'
    os.environ.update(ros_env(args.domain_id))

    started = _step('starting speech_node, planner_node and localizer_node')
    client = RosClient(args.domain_id, 'unav_demo')
    poses = client.collect(PoseWithCovarianceStamped, 'unav/pose')
    raw_status: List[String] = client.collect(String, 'unav/status')
    heard: List[String] = client.collect(String, 'unav/instruction')
    timed = _TimedListener(client.node)
    destination = client.node.create_publisher(String, 'unav/destination', 10)
    common: Dict = {'params_file': str(params)}
    try:
        with start_node('speech_node', args.domain_id, out / 'logs', **common,
                        params={'audio_device': f'file:{wav}'}) as speech, \
                start_node('planner_node', args.domain_id, out / 'logs', **common,
                           params={'map_dir': str(map_dir)}) as planner, \
                start_node('localizer_node', args.domain_id, out / 'logs', **common,
                           params={'map_dir': str(map_dir)}) as localizer:
            nodes = (speech, planner, localizer)
            ready = (client.wait_for(lambda: destination.get_subscription_count() > 0, 90)
                     and localizer.wait_for_output('loaded in', 180))
            if not ready or any(n.returncode is not None for n in nodes):
                print('[demo] a node failed to start; its log:')
                for n in nodes:
                    print(n.output()[-2000:])
                return 1
            _done(started)
            print(f'[demo] traveller: "Take me to {goal}."')
            destination.publish(String(data=goal))
            started = _step(f'playing {bag.name} into the graph (12 s of walking at 10 Hz)')
            printer = threading.Thread(target=_print_heard, args=(heard,), daemon=True)
            printer.start()
            stats = play_bag(bag, node=client.node, wait_for_subscribers_s=30.0,
                             wait_topics=['image_raw'])
            client.wait_for(lambda: any('arrived' in m.data.lower() for m in heard), 20)
            client.wait_for(lambda: False, 3.0)  # the last words are being written
            _done(started, f'played {stats}')
            crashed = [n.exe for n in nodes if n.returncode is not None]
    finally:
        client.close()
    statuses = [json.loads(m.data) for m in raw_status]
    print('[demo] the traveller heard:')
    for text in sorted(wav.glob('*.txt')):
        print(f'  {text.with_suffix(".wav").name}: "{text.read_text()}"')
    print(f'[demo] WAV files: {wav}')
    print("[demo] accuracy against the walk's ground truth:")
    for line in _accuracy(poses, statuses, read_ground_truth(bag)):
        print(f'  {line}')
    print(f'[demo] node logs: {out / "logs"}')
    _print_judged(site, map_dir, timed)
    if crashed:
        print(f'[demo] these nodes stopped unexpectedly: {", ".join(crashed)}')
    arrived = any('arrived' in t.read_text().lower() for t in wav.glob('*.txt'))
    return 0 if poses and arrived and not crashed else 1


class _TimedListener:
    """Records when frames, poses, routes and spoken sentences arrive (wall clock)."""

    def __init__(self, node) -> None:
        from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped
        from sensor_msgs.msg import Image
        from std_msgs.msg import String

        from unav_ros.ros import qos
        self.frames: List[float] = []
        self.poses: List[float] = []
        self.routes: List[tuple] = []
        self.spoken: List[dict] = []
        node.create_subscription(Image, 'image_raw', lambda m: self.frames.append(time.time()),
                                 qos.SENSOR)
        node.create_subscription(PoseWithCovarianceStamped, 'unav/pose',
                                 lambda m: self.poses.append(time.time()), 10)
        node.create_subscription(PoseArray, 'unav/route',
                                 lambda m: self.routes.append((time.time(), m)), qos.latched())
        node.create_subscription(String, 'unav/spoken',
                                 lambda m: self.spoken.append(json.loads(m.data)), 10)


def _print_judged(site_dir: Path, map_dir: Path, timed: _TimedListener) -> None:
    """Judge the replay's prompts against the recorded walk, as a closed-loop trial is."""
    from unav_ros.navigation.map_planner import load_map_planner
    from unav_ros.sim import load_site
    from unav_ros.trials.metrics import format_table, summarize
    from unav_ros.trials.replay import score_replay

    if not timed.frames:
        return
    site = load_site(site_dir)
    mp = load_map_planner(map_dir)
    t0 = timed.frames[0]   # the walk's first frame: its time 0
    spoken = [dict(s, stamp=float(s['stamp']) - t0) for s in timed.spoken]
    routes = [(t - t0, mp.frame.m_to_px([[p.position.x, p.position.y] for p in m.poses])
               if m.poses else None) for t, m in timed.routes]
    first_fix = round(timed.poses[0] - t0, 2) if timed.poses else None
    row, judged = score_replay(site, mp.planner, spoken, routes, first_fix)
    print('[demo] the prompts judged against where the recorded walk truly was:')
    for u in judged:
        print(f'  {u["start_s"]:6.1f} s {"WRONG " if u["wrong"] else ""}"{u["text"]}"'
              + (f'  ({u["reason"]})' if u['wrong'] else ''))
    for line in format_table([row], summarize([row])):
        print(f'  {line}')


def _print_heard(heard) -> None:
    shown = 0
    while True:
        while shown < len(heard):
            print(f'[demo]   planner says: "{heard[shown].data.lstrip("!").strip()}"',
                  flush=True)
            shown += 1
        time.sleep(0.2)
