"""
Replay on the bag's time: ``unav bag play --clock`` into a ``localizer_node`` with use_sim_time.

A short walk of the synthetic building (4 frames, 4 s apart in bag time) is played
twice at rate 4 into a localizer_node process started with the small map, each
run in a ROS domain of its own: once with ``--clock`` into a node with
``use_sim_time:=true``, once without into a node on wall time. The same images
must give the same fixes and tracked poses; under use_sim_time the bag's /clock
must arrive, never go back and span the walk, and the node's timing must follow
it: its camera watchdog (``camera_timeout`` 1.5 s) reports the 4 s gaps of bag
time between frames, which take 1 s of wall time.
"""

import csv
import json
from pathlib import Path
import subprocess
import sys
import time

from geometry_msgs.msg import PoseWithCovarianceStamped
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import next_domain_id, RosClient, start_node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from unav_ros.bag import images_to_bag, read_bag
from unav_ros.bag.frames import stamp_to_ns
from unav_ros.bag.from_images import floorplan_frame_from_site
from unav_ros.geometry import quaternion_to_yaw
from unav_ros.node_runner import ros_env
from unav_ros.status import NO_CAMERA_IMAGES

pytestmark = pytest.mark.ros   # its nodes and ros2 bag play run in a domain of their own

REPO = Path(__file__).resolve().parents[1]
START_S = 1_734_220_800  # an epoch time: under use_sim_time, time 0 means "no clock yet"
GAP_S = 4.0  # bag seconds between frames
RATE = 4.0  # played at 4x: 1 s of wall time between frames
CAMERA_TIMEOUT_S = 1.5  # between the wall gap (1 s) and the bag gap (4 s)
NODE_PARAMS = {'top_k': 5, 'k_step': 5, 'k_max': 10, 'max_rate': 0.0,
               'camera_timeout': CAMERA_TIMEOUT_S}
STARTUP_S = 180.0  # the node loads the map on a loaded two-core machine
DRAIN_S = 60.0
STAMPS_NS = [round((START_S + k * GAP_S) * 1e9) for k in range(4)]


def _walk4_bag(site, folder):
    """Make a bag of 4 walk frames stamped START_S + k * GAP_S (MCAP, the default)."""
    rows = list(csv.DictReader((site / 'walk' / 'walk.csv').read_text().splitlines()))
    chosen = rows[5::30][:4]
    for k, row in enumerate(chosen):
        row['stamp_s'] = f'{START_S + k * GAP_S:.1f}'
    with open(folder / 'walk4.csv', 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(chosen)
    bag = folder / 'walk4_bag'
    images_to_bag(site / 'walk', folder / 'walk4.csv', bag,
                  floorplan_frame_from_site(site / 'site.json'))
    return bag


def _status(msg):
    return json.loads(msg.data)


def _replay(bag, map_dir, log_dir, sim_time):
    """Start localizer_node, play ``bag`` into it (with /clock under ``sim_time``); collect."""
    domain = next_domain_id()
    client = RosClient(domain, 'clock_replay_client')
    try:
        got = {'fix': client.collect(PoseWithCovarianceStamped, 'unav/fix', 50),
               'pose': client.collect(PoseWithCovarianceStamped, 'unav/pose', 50),
               'status': client.collect(String, 'unav/status', 100),
               'clock': client.collect(Clock, '/clock', QoSProfile(
                   depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))}
        params = {'map_dir': str(map_dir), 'use_sim_time': sim_time, **NODE_PARAMS}
        command = [sys.executable, '-m', 'unav_ros.cli', 'bag', 'play', str(bag), '--topics',
                   'image_raw', '--rate', str(RATE), '--wait-for-subscribers', str(STARTUP_S)]
        command += ['--clock'] if sim_time else []
        with start_node('localizer_node', domain, log_dir, params=params) as node:
            # hear the node from its first report on (the player waits for its subscription)
            assert client.wait_for(lambda: all(client.node.count_publishers(t) for t in (
                'unav/status', 'unav/fix', 'unav/pose')), STARTUP_S), node.output()[-3000:]
            time.sleep(0.5)
            with open(log_dir / 'play.log', 'wb') as log:
                player = subprocess.run(command, cwd=REPO, env=ros_env(domain), stdout=log,
                                        stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                        timeout=STARTUP_S + 60)
            got['log'] = (log_dir / 'play.log').read_text()
            assert player.returncode == 0, got['log']
            assert client.wait_for(lambda: any(
                abs(_status(m).get('stamp', 0) * 1e9 - STAMPS_NS[-1]) < 1e4
                for m in got['status']), DRAIN_S), node.output()[-3000:]
            time.sleep(0.3)  # the pose goes out just before its status
    finally:
        client.close()
    got['status'] = [_status(m) for m in got['status']]
    (log_dir / 'status.json').write_text(json.dumps(got['status'], indent=1))  # to look into
    return got


@pytest.fixture(scope='module')
def replays(small_site, small_map, tmp_path_factory):
    """Play the walk with /clock into a use_sim_time node, then without into a wall-time one."""
    folder = tmp_path_factory.mktemp('clock_replay')
    bag = _walk4_bag(small_site, folder)
    assert [stamp_to_ns(m.msg.header.stamp) for m in read_bag(bag, ['image_raw'])] == STAMPS_NS
    sim = _replay(bag, small_map, folder / 'sim', True)
    wall = _replay(bag, small_map, folder / 'wall', False)
    return sim, wall


def _poses(msgs):
    out = {}
    for m in msgs:
        p, q = m.pose.pose.position, m.pose.pose.orientation
        out[stamp_to_ns(m.header.stamp)] = (p.x, p.y, quaternion_to_yaw(q.x, q.y, q.z, q.w))
    return out


def test_clock_replay_gives_the_wall_clock_poses(replays):
    sim, wall = replays
    # the same images give the same fixes and tracked poses (x, y, yaw), frame by frame
    for topic in ('fix', 'pose'):
        got, expected = _poses(sim[topic]), _poses(wall[topic])
        assert sorted(got) == sorted(expected), topic
        for stamp in expected:
            assert got[stamp] == pytest.approx(expected[stamp], abs=1e-6), (topic, stamp)
    assert len(_poses(wall['fix'])) >= 3 and _poses(wall['pose']), wall['status']  # not vacuous
    # every frame was localized in both runs; its status carries its stamp (bag time)
    for run in (sim, wall):
        framed = [s for s in run['status'] if 'stamp' in s]
        assert [s['stamp'] for s in framed] == pytest.approx([t / 1e9 for t in STAMPS_NS],
                                                             abs=1e-6), run['status']


def test_clock_is_the_bag_time(replays):
    sim, wall = replays
    assert wall['clock'] == [] and 'on /clock' not in wall['log']
    clock = [stamp_to_ns(m.clock) for m in sim['clock']]
    assert 'on /clock' in sim['log']
    assert len(clock) > 20, len(clock)  # 40 Hz for about 3 s of wall time
    assert all(b >= a for a, b in zip(clock, clock[1:])), 'the /clock went back'
    # within the walk, up to (at most a tick of bag time before) the last frame's time;
    # the client may hear the first messages late: a new participant here matched 1.8 to
    # 2.9 s after start-up (a clean-clone CI run heard the clock from 2.7 s of bag time)
    assert STAMPS_NS[0] <= clock[0] < STAMPS_NS[-1] and clock[-1] <= STAMPS_NS[-1]
    assert clock[-1] >= STAMPS_NS[-1] - 0.5e9, (clock[-1], STAMPS_NS[-1])
    assert clock[-1] - clock[0] > 0.25 * (STAMPS_NS[-1] - STAMPS_NS[0])


def test_node_timing_follows_the_bag_clock(replays):
    # under use_sim_time the camera watchdog measures bag time: it reports each 4 s gap of
    # bag time between frames, which took 1 s of wall time (less than camera_timeout)
    sim, _ = replays
    between = [s for s in sim['status']
               if s.get('reason') == NO_CAMERA_IMAGES and 0 < s['frames_received'] < 4]
    assert {s['frames_received'] for s in between} == {1, 2, 3}, sim['status']
    for report in between:
        assert CAMERA_TIMEOUT_S <= report['seconds_without_images'] <= GAP_S + 0.5, report


def test_no_camera_report_counts_from_before_the_bag_clock(replays):
    sim, _ = replays
    silent = [s for s in sim['status'] if s.get('reason') == NO_CAMERA_IMAGES]
    assert all(s['seconds_without_images'] <= GAP_S + 0.5 for s in silent), silent
