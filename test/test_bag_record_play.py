"""
unav bag record / play through rclpy: byte-identical recording, original timing, QoS.

``unav bag record`` runs as its own process; the bag is played into it from
the test's rclpy node (another process), like the demo plays a walk into the
runtime nodes.
"""

from pathlib import Path
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from std_msgs.msg import String
from unav_ros.bag import bag_info, play_bag, read_bag_raw, write_bag
from unav_ros.bag.frames import stamp_to_ns
from unav_ros.node_runner import ros_env
from unav_ros.ros.image_msgs import bgr8_to_msg
from unav_ros.ros.messages import ns_to_stamp
import yaml

REPO = Path(__file__).resolve().parents[1]
TOPICS = ['image_raw', 'unav/ground_truth', 'unav/status']
START_NS = 1_734_220_800_000_000_000


def _walk_messages(frames=12, period_ns=50_000_000):
    rng = np.random.default_rng(7)
    for k in range(frames):
        stamp_ns = START_NS + k * period_ns
        image = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
        yield 'image_raw', stamp_ns, bgr8_to_msg(image, ns_to_stamp(stamp_ns), 'camera')
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = ns_to_stamp(stamp_ns), 'map'
        pose.pose.position.x, pose.pose.orientation.w = 0.1 * k, 1.0
        yield 'unav/ground_truth', stamp_ns, pose
        if k % 4 == 0:
            yield 'unav/status', stamp_ns + 1, String(data=f'{{"frame": {k}}}')


@pytest.fixture(scope='module')
def walk_bag(tmp_path_factory):
    """12 frames at 20 Hz with ground truth and a few status strings."""
    path = tmp_path_factory.mktemp('walk') / 'walk_bag'
    write_bag(path, _walk_messages())
    return path


def _start_recorder(out, domain_id, log_path, *args):
    log = open(log_path, 'wb')
    command = [sys.executable, '-m', 'unav_ros.cli', 'bag', 'record', '--out', str(out),
               *args]
    process = subprocess.Popen(command, cwd=REPO, env=ros_env(domain_id), stdout=log,
                               stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    log.close()
    return process


def _wait_for_text(path, text, process, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and process.poll() is None:
        if text in path.read_text(errors='replace'):
            return True
        time.sleep(0.05)
    return text in path.read_text(errors='replace')


def _type_hash_of_live_publisher(ros_client, msg_class, topic):
    """Return the type hash rclpy's typesupport advertises for ``msg_class`` on the graph."""
    publisher = ros_client.node.create_publisher(msg_class, topic, 1)
    try:
        assert ros_client.wait_for(
            lambda: ros_client.node.get_publishers_info_by_topic('/' + topic), 5)
        return str(ros_client.node.get_publishers_info_by_topic('/' + topic)[0].topic_type_hash)
    finally:
        ros_client.node.destroy_publisher(publisher)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_recording_is_byte_identical(walk_bag, tmp_path, ros_domain, ros_client, storage):
    out, log = tmp_path / 'recorded', tmp_path / 'record.log'
    recorder = _start_recorder(out, ros_domain, log, '--storage', storage, '--topics', 'image_raw',
                               '/unav/ground_truth', 'unav/status:std_msgs/msg/String')
    try:
        assert _wait_for_text(log, 'recording unav/status', recorder, 20), log.read_text()
        # images are best effort: one sent before the recorder's side has matched the
        # player's publisher is lost, and under the full suite's load that took over 0.3 s
        stats = play_bag(walk_bag, node=ros_client.node, rate=0.5, wait_for_subscribers_s=10,
                         wait_topics=TOPICS, settle_s=2.0)
        assert stats.published == 27
        time.sleep(0.5)
        recorder.send_signal(signal.SIGINT)  # Ctrl-C: the bag is closed cleanly
        assert recorder.wait(15) == 0, log.read_text()
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.wait()
    original, recorded = list(read_bag_raw(walk_bag)), list(read_bag_raw(out))
    for topic in TOPICS:
        sent = [m.data for m in original if m.topic == topic]
        got = [m.data for m in recorded if m.topic == topic]
        assert len(got) == len(sent), f'{topic}: {len(got)} of {len(sent)} recorded'
        # the bytes as received: the transport pads a payload to a multiple of 4 bytes
        # (the odd-length strings); images and poses are already aligned
        assert got == [data + bytes(-len(data) % 4) for data in sent], \
            f'{topic}: recorded bytes differ from the published ones'
        if topic != 'unav/status':
            assert got == sent
    # bag times are receive times: increasing, spanning about the 1.1 s the walk's 0.55 s
    # take at half speed
    images = [m.stamp_ns for m in recorded if m.topic == 'image_raw']
    assert all(b > a for a, b in zip(images, images[1:]))
    assert 0.8 < (images[-1] - images[0]) / 1e9 < 1.6
    # metadata: Jazzy v9, cdr, the type hashes the live rclpy publishers advertise,
    # the QoS they offered (images best effort, the rest reliable)
    info = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert (info['version'], info['storage_identifier']) == (9, storage)
    meta = {t['topic_metadata']['name']: t['topic_metadata']
            for t in info['topics_with_message_count']}
    for topic, cls in zip(TOPICS, (Image, PoseStamped, String)):
        assert meta['/' + topic]['serialization_format'] == 'cdr'
        assert meta['/' + topic]['type_description_hash'] == \
            _type_hash_of_live_publisher(ros_client, cls, f'probe_{cls.__name__}')
    reliability = {t: meta['/' + t]['offered_qos_profiles'][0]['reliability'] for t in TOPICS}
    assert reliability == {'image_raw': 'best_effort', 'unav/ground_truth': 'reliable',
                           'unav/status': 'reliable'}
    assert 'differs' not in log.read_text() and 'type hash' not in log.read_text()


def test_recording_stops_after_duration(tmp_path, ros_domain):
    out, log = tmp_path / 'empty', tmp_path / 'record.log'
    began = time.monotonic()
    recorder = _start_recorder(out, ros_domain, log, '--duration', '1', '--topics', 'image_raw')
    assert recorder.wait(20) == 0, log.read_text()
    assert time.monotonic() - began < 15
    info = bag_info(out)  # a complete bag with the topic declared and no messages
    assert info.message_count == 0 and info.topics['image_raw'].msgtype == 'sensor_msgs/msg/Image'
    assert info.storage == 'mcap'  # the default, as Jazzy's ros2 bag record
    assert 'no messages on image_raw' in log.read_text()


def test_play_keeps_timing_at_rate(walk_bag, ros_client):
    arrivals = {t: [] for t in TOPICS}
    deep_best_effort = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
    for topic, cls, qos in (('image_raw', Image, deep_best_effort),
                            ('unav/ground_truth', PoseStamped, QoSProfile(depth=50)),
                            ('unav/status', String, QoSProfile(depth=50))):
        ros_client.node.create_subscription(
            cls, topic, lambda msg, t=topic: arrivals[t].append((time.monotonic(), msg)), qos)
    stats = play_bag(walk_bag, node=ros_client.node, rate=0.5, wait_for_subscribers_s=10,
                     wait_topics=TOPICS, linger_s=0.3)
    assert ros_client.wait_for(lambda: len(arrivals['unav/ground_truth']) == 12, 5)
    # 12 frames 50 ms apart span 0.55 s of bag time: 1.1 s at half speed (0.55 s at the
    # wrong rate 1). Tolerances allow for a loaded, shared 2-core machine.
    times = np.array([t for t, _ in arrivals['unav/ground_truth']])
    gaps = np.round(np.diff(times), 3)
    assert np.median(gaps) == pytest.approx(0.1, abs=0.04), gaps
    assert times[-1] - times[0] == pytest.approx(1.1, abs=0.3), gaps
    assert stats.wall_s == pytest.approx(1.1, abs=0.3), stats
    assert stats.max_late_s < 0.3, stats
    # messages keep their stamps; images arrive intact and in order
    stamps = [m.header.stamp for _, m in arrivals['unav/ground_truth']]
    assert [s.sec * 10**9 + s.nanosec for s in stamps] == \
        [START_NS + k * 50_000_000 for k in range(12)]
    image_stamps = [m.header.stamp.nanosec for _, m in arrivals['image_raw']]
    assert len(image_stamps) >= 10 and image_stamps == sorted(image_stamps), image_stamps
    assert [m.data for _, m in arrivals['unav/status']] == \
        ['{"frame": 0}', '{"frame": 4}', '{"frame": 8}']


def test_play_publishes_the_bag_time_on_clock(walk_bag, ros_client):
    clock, poses = [], []
    ros_client.node.create_subscription(
        Clock, '/clock', lambda m: clock.append((time.monotonic(), stamp_to_ns(m.clock))),
        QoSProfile(depth=500, reliability=ReliabilityPolicy.BEST_EFFORT))
    ros_client.node.create_subscription(
        PoseStamped, 'unav/ground_truth',
        lambda m: poses.append((time.monotonic(), stamp_to_ns(m.header.stamp))),
        QoSProfile(depth=50))
    stats = play_bag(walk_bag, node=ros_client.node, rate=0.5, wait_for_subscribers_s=10,
                     wait_topics=['unav/ground_truth', 'clock'], linger_s=0.3,
                     clock_hz=100, clock_topics=['unav/ground_truth'])
    assert ros_client.wait_for(lambda: len(poses) == 12, 5)
    values = [v for _, v in clock]
    # about 100 Hz for the 1.1 s of the walk at half speed, and one before each pose
    assert 80 <= stats.clock_published <= 200, stats
    assert len(values) >= 0.8 * stats.clock_published
    assert all(b >= a for a, b in zip(values, values[1:])), 'the /clock went back'
    # the bag's time: from its first message to its last, advancing at half the wall rate
    last_ns = START_NS + 11 * 50_000_000
    assert values[0] == START_NS, values[:3]
    assert values[-1] <= last_ns, values[-3:]
    for stamp in range(START_NS, last_ns + 1, 50_000_000):  # --clock-topics: the pose's time
        assert any(stamp <= v <= stamp + 10_000_000 for v in values), stamp  # (or a tick's)
    (t0, v0), (t1, v1) = clock[len(clock) // 4], clock[3 * len(clock) // 4]
    assert (v1 - v0) / 1e9 / (t1 - t0) == pytest.approx(0.5, abs=0.15)
    # each pose's time was on the clock before the pose arrived
    for arrived, stamp in poses:
        assert max(v for t, v in clock if t <= arrived) >= stamp - 1_000_000


def test_play_without_clock_publishes_none(walk_bag, ros_client):
    clock = ros_client.collect(Clock, '/clock', QoSProfile(
        depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    stats = play_bag(walk_bag, node=ros_client.node, rate=4, linger_s=0.3)
    assert stats.clock_published == 0 and stats.published == 27
    assert not ros_client.node.get_publishers_info_by_topic('/clock') and clock == []


def test_play_command_loops_until_ctrl_c(walk_bag, tmp_path, ros_domain, ros_client):
    received = ros_client.collect(String, 'unav/status', QoSProfile(depth=50))
    log_path = tmp_path / 'play.log'
    with open(log_path, 'wb') as log:
        player = subprocess.Popen(
            [sys.executable, '-m', 'unav_ros.cli', 'bag', 'play', str(walk_bag), '--loop',
             '--rate', '2', '--topics', 'unav/status', '--wait-for-subscribers', '10'],
            cwd=REPO, env=ros_env(ros_domain), stdout=log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL)
    try:
        assert ros_client.wait_for(lambda: len(received) >= 4, 20), log_path.read_text()
        player.send_signal(signal.SIGINT)
        assert player.wait(10) == 0, log_path.read_text()
    finally:
        if player.poll() is None:
            player.kill()
            player.wait()
    assert [m.data for m in received[:4]] == ['{"frame": 0}', '{"frame": 4}', '{"frame": 8}',
                                              '{"frame": 0}']
    assert 'pass(es)' in log_path.read_text()
