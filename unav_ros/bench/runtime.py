"""
``unav bench runtime``: the four-node runtime on the synthetic walk, measured.

``camera_node`` plays the traveller's walk at 10 Hz with wall-clock stamps into
``localizer_node``, ``planner_node`` and ``speech_node`` (separate processes, the
shipped ``config/backpack.yaml``). Printed, over ``--runs`` passes of the walk:

* pose latency: receipt of ``unav/pose`` minus its image stamp (capture time);
* instruction latency: receipt of an ``unav/instruction`` minus the image stamp of the
  newest pose received before it;
* localization time per stage (from ``unav/status``), frames dropped;
* CPU load (% of one core) and peak resident memory of each node, sampled from /proc.
"""

import argparse
import json
import os
from pathlib import Path
import random
import threading
import time
from typing import Dict, List

import numpy as np

from unav_ros.bench.common import format_table

NODES = ('camera_node', 'localizer_node', 'planner_node', 'speech_node')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``unav bench runtime``."""
    from unav_ros.demo import DEFAULT_CACHE
    parser.add_argument('--cache', type=Path, default=DEFAULT_CACHE,
                        help='cache of the synthetic building, map and bag (as unav demo)')
    parser.add_argument('--quick-map', action='store_true',
                        help='the ORB test map instead of the XFeat map (as unav demo)')
    parser.add_argument('--runs', type=int, default=1, help='passes over the walk')
    parser.add_argument('--out', type=Path, default=None, help='logs folder')
    parser.add_argument('--domain-id', type=int, default=random.randint(1, 100))


class ProcSampler:
    """Samples CPU time and resident memory of processes from /proc, in a thread."""

    def __init__(self, pids: Dict[str, int], period: float = 0.5) -> None:
        self.pids = pids
        self.period = period
        self.tick = os.sysconf('SC_CLK_TCK')
        self.rss_mb = dict.fromkeys(pids, 0.0)
        self.cpu_s: Dict[str, float] = {}
        self._start_cpu = {name: self._cpu(pid) for name, pid in pids.items()}
        self._t0 = time.monotonic()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _cpu(self, pid: int) -> float:
        try:
            fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / self.tick
        except (OSError, IndexError, ValueError):
            return 0.0

    def _loop(self) -> None:
        while not self._stop.wait(self.period):
            for name, pid in self.pids.items():
                try:
                    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
                        if line.startswith('VmRSS:'):
                            self.rss_mb[name] = max(self.rss_mb[name],
                                                    int(line.split()[1]) / 1024.0)
                except OSError:
                    pass
                self.cpu_s[name] = self._cpu(pid) - self._start_cpu[name]

    def stop(self) -> Dict[str, Dict[str, float]]:
        """Stop sampling; return CPU % of one core and peak RSS (MiB) per process."""
        self._stop.set()
        self._thread.join()
        wall = time.monotonic() - self._t0
        return {name: {'cpu_pct': 100.0 * self.cpu_s.get(name, 0.0) / wall,
                       'peak_rss_mb': self.rss_mb[name]} for name in self.pids}


def _stats(values: List[float]) -> Dict[str, float]:
    if not values:
        return {'n': 0, 'median': float('nan'), 'p90': float('nan')}
    return {'n': len(values), 'median': float(np.median(values)),
            'p90': float(np.percentile(values, 90))}


def run(args: argparse.Namespace) -> int:
    """Run the walk through the four nodes and print the figures."""
    from ament_index_python.packages import get_package_share_directory
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from std_msgs.msg import String

    from unav_ros.demo import prepare
    from unav_ros.node_runner import ros_env, start_node
    from unav_ros.ros.client import RosClient

    site, map_dir, _ = prepare(args.cache.expanduser(), args.quick_map)
    goal = json.loads((site / 'site.json').read_text())['walk']['goal']
    out = args.out or Path(args.cache).expanduser() / 'bench_runtime'
    params = Path(get_package_share_directory('unav_ros')) / 'config' / 'backpack.yaml'
    os.environ.update(ros_env(args.domain_id))
    client = RosClient(args.domain_id, 'unav_bench_runtime')
    pose_latency: List[float] = []
    instruction_latency: List[float] = []
    last_pose_stamp = [None]

    def on_pose(msg):
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        pose_latency.append(time.time() - stamp)
        last_pose_stamp[0] = stamp

    def on_instruction(msg):
        if last_pose_stamp[0] is not None:
            instruction_latency.append(time.time() - last_pose_stamp[0])

    client.node.create_subscription(PoseWithCovarianceStamped, 'unav/pose', on_pose, 10)
    client.node.create_subscription(String, 'unav/instruction', on_instruction, 10)
    statuses = client.collect(String, 'unav/status')
    destination = client.node.create_publisher(String, 'unav/destination', 10)
    common = {'params_file': str(params)}
    node_params = {
        'speech_node': {'audio_device': f'file:{out / "wav"}'},
        'planner_node': {'map_dir': str(map_dir)},
        'localizer_node': {'map_dir': str(map_dir)},
    }
    try:
        procs = {name: start_node(name, args.domain_id, out / 'logs', **common,
                                  params=node_params[name])
                 for name in ('speech_node', 'planner_node', 'localizer_node')}
        try:
            client.wait_for(lambda: destination.get_subscription_count() > 0, 90)
            procs['localizer_node'].wait_for_output('loaded in', 180)
            for run_index in range(max(1, args.runs)):
                destination.publish(String(data=goal))
                camera = start_node('camera_node', args.domain_id, out / f'logs/run{run_index}',
                                    **common, params={'device': str(site / 'walk'),
                                                      'fps': 10.0, 'publish_rate': 0.0})
                pids = {name: p.pid for name, p in procs.items()}
                pids['camera_node'] = camera.pid
                sampler = ProcSampler(pids)
                camera.wait_for_output('camera source ended', 120)
                client.wait_for(lambda: False, 3.0)
                usage = sampler.stop()
                camera.stop()
        finally:
            for p in procs.values():
                p.stop()
    finally:
        client.close()
    attempts = [json.loads(m.data) for m in statuses]
    attempts = [a for a in attempts if 'stamp' in a and a.get('timing_ms')]
    rows = [dict(stage='pose latency (image stamp -> unav/pose)', **_ms(pose_latency)),
            dict(stage='instruction latency (image stamp -> unav/instruction)',
                 **_ms(instruction_latency))]
    stages = sorted({k for a in attempts for k in a['timing_ms']})
    for k in stages:
        values = [a['timing_ms'][k] for a in attempts if k in a['timing_ms']]
        rows.append(dict(stage=f'localizer {k}', **_stats(values)))
    print(f'unav bench runtime: {len(pose_latency)} poses, {len(attempts)} localizations, '
          f'map {map_dir.name}, {os.cpu_count()} CPUs')
    print(format_table(rows, ['stage', 'n', 'median', 'p90']) + '   (ms)')
    dropped = max((a.get('frames_dropped', 0) for a in attempts), default=0)
    received = max((a.get('frames_received', 0) for a in attempts), default=0)
    print(f'frames received by the localizer: {received}, dropped while busy: {dropped}')
    print(format_table([dict(node=name, **usage[name]) for name in NODES],
                       ['node', 'cpu_pct', 'peak_rss_mb']) + '   (last run; % of one core)')
    return 0 if pose_latency else 1


def _ms(seconds: List[float]) -> Dict[str, float]:
    return _stats([1000.0 * s for s in seconds])
