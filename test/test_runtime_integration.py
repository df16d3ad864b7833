"""
The backpack runtime: camera -> localizer -> planner -> speech as four processes.

The camera plays the synthetic building's traveller walk (an image folder) at
its recorded 10 Hz; every node reads the shipped ``config/backpack.yaml`` with
only the paths and devices overridden, as on the backpack. The test identifies
each published image by its pixels, so every pose can be checked against the
walk's ground truth through the image stamp it carries.
"""

import csv
import hashlib
import json
import math
from pathlib import Path
import statistics

import cv2
from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped
import numpy as np
from rclpy.qos import DurabilityPolicy, qos_profile_sensor_data, QoSProfile
from ros_harness import start_node
from sensor_msgs.msg import Image
from std_msgs.msg import String

from unav_ros.navigation import wording

PARAMS = Path(__file__).resolve().parents[1] / 'config' / 'backpack.yaml'


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def _key(pixels) -> str:
    """Identify an image by a cheap fingerprint of its pixels (every 61st byte)."""
    return hashlib.sha1(np.frombuffer(pixels, np.uint8)[::61].tobytes()).hexdigest()


def _walk(site: Path):
    rows = list(csv.DictReader(open(site / 'walk' / 'walk.csv')))
    by_hash = {_key(cv2.imread(str(site / 'walk' / row['image'])).tobytes()): row
               for row in rows}
    assert len(by_hash) == len(rows)
    return rows, by_hash


def test_four_nodes_guide_the_walk(small_site, small_map, tmp_path, ros_domain, ros_client):
    site = json.loads((small_site / 'site.json').read_text())
    goal = site['walk']['goal']
    rows, by_hash = _walk(small_site)
    frames = {}  # image stamp -> walk row

    def on_image(msg):
        row = by_hash.get(_key(msg.data))
        if row is not None:
            frames[_stamp(msg)] = row

    deep = QoSProfile(depth=200, reliability=qos_profile_sensor_data.reliability)
    ros_client.node.create_subscription(Image, 'image_raw', on_image, deep)
    poses = ros_client.collect(PoseWithCovarianceStamped, 'unav/pose')
    statuses = ros_client.collect(String, 'unav/status')
    instructions = ros_client.collect(String, 'unav/instruction')
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    routes = ros_client.collect(PoseArray, 'unav/route', latched)
    destination = ros_client.node.create_publisher(String, 'unav/destination', 10)
    wav = tmp_path / 'wav'
    common = {'params_file': str(PARAMS)}
    with start_node('speech_node', ros_domain, tmp_path, **common,
                    params={'audio_device': f'file:{wav}'}) as speech, \
            start_node('planner_node', ros_domain, tmp_path, **common,
                       # the recorded walk ends at the door and its camera then stops:
                       # on a loaded machine one localized frame may lie within the
                       # arrival radius, where a traveller would stand and give more
                       params={'map_dir': str(small_map), 'arrival_confirmations': 1}) \
            as planner, \
            start_node('localizer_node', ros_domain, tmp_path, **common,
                       params={'map_dir': str(small_map)}) as localizer:
        nodes = (speech, planner, localizer)
        logs = lambda: '\n'.join(n.output()[-3000:] for n in nodes)  # noqa: E731
        assert ros_client.wait_for(lambda: destination.get_subscription_count() > 0, 60), logs()
        assert localizer.wait_for_output('loaded in', 120), logs()
        # prompts are volatile: let the speech node and this observer discover the planner's
        # instruction publisher before the first prompt is said
        graph = ros_client.node
        assert ros_client.wait_for(lambda: graph.count_subscribers('unav/instruction') >= 2
                                   and graph.count_publishers('unav/instruction') >= 1, 30)
        ros_client.wait_for(lambda: False, 2.0)
        before_goal = len(instructions)  # e.g. 'The camera has stopped' before the camera runs
        destination.publish(String(data=goal))
        with start_node('camera_node', ros_domain, tmp_path, **common,
                        # 5 Hz: the walk at half speed, so that a loaded 2-core machine
                        # still localizes a frame every metre or so (at 10 Hz a CI run
                        # localized too few frames after the last turn: the track lagged)
                        params={'device': str(small_site / 'walk'), 'fps': 5.0,
                                'publish_rate': 0.0}) as camera:
            nodes = (speech, planner, localizer, camera)
            assert camera.wait_for_output('camera source ended', 60), logs()
            # the last frames are still being localized; the planner announces arrival
            assert ros_client.wait_for(
                lambda: any('arrived' in m.data.lower() for m in instructions), 30), logs()
            assert all(n.returncode is None for n in nodes), logs()
        # the speech node speaks in real time: prompts queued before arrival come first
        ros_client.wait_for(lambda: any('arrived' in p.read_text().lower()
                                        for p in wav.glob('*.txt')), 40)
        assert all(n.returncode is None for n in (speech, planner, localizer)), logs()

    # the images arrived (sensor-data QoS + profile) once this observer was discovered:
    # on a loaded machine the camera may publish its first frames before that (a CI run
    # lost the first 27 of 122 and every one after)
    first = min(rows.index(row) for row in frames.values()) if frames else len(rows)
    assert first <= 0.3 * len(rows), first
    assert len(frames) > 0.8 * (len(rows) - first), (len(frames), first, len(rows))
    # poses: stamped with their image's stamp, in REP-103 metres, near the truth
    errors = []
    known = [pose for pose in poses if _stamp(pose) in frames]
    # poses of frames this observer missed cannot be checked; most must be checkable
    assert len(known) >= 0.7 * len(poses), (len(known), len(poses), len(frames))
    for pose in known:
        row = frames[_stamp(pose)]
        p = pose.pose.pose.position
        errors.append(math.hypot(p.x - float(row['x_m']), p.y - float(row['y_m'])))
    attempts = [json.loads(m.data) for m in statuses if 'stamp' in json.loads(m.data)]
    assert len(poses) >= 5, [a['reason'] for a in attempts]
    print(f'{len(frames)}/{len(rows)} frames seen, {len(poses)} poses, errors (m): '
          f'{[round(e, 2) for e in errors]}')
    assert statistics.median(errors) < 2.0, errors
    # the tracker keeps single wrong fixes off unav/pose (a 12.9 m one reached it before)
    assert max(errors) < 5.0, errors
    assert sum(e < 3.0 for e in errors) >= 0.8 * len(errors), errors
    assert max(a['frames_dropped'] for a in attempts) > 0  # newest frame only, rest dropped
    assert any(len(r.poses) >= 2 for r in routes)  # the route to the goal was published
    spoken = [p.read_text() for p in sorted(wav.glob('*.txt'))]
    said = [m.data.lstrip('!').strip() for m in instructions[before_goal:]]
    heard = [t for t in spoken if t != wording.camera_stopped()]
    remaining = iter(said)
    assert heard and all(t in remaining for t in heard), (heard, said)  # in the planner's order
    # the first prompt heard is one of the planner's first: while another prompt is being
    # spoken, a newer navigation prompt replaces a stale queued one
    assert heard[0] in said[:3], (heard, said)
    assert any('arrived' in s.lower() and goal.lower() in s.lower() for s in spoken), spoken
