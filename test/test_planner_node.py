"""planner_node as its own process: destinations, route and spoken guidance over ROS topics."""

import json
import math
import re
import time

from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import start_node
from std_msgs.msg import String
from test_navigation_guidance import MPP, PLAN_SIZE_PX, px, write_t_corridor_map

from unav_ros.geometry import FloorPlanFrame, heading_to_yaw, yaw_to_quaternion

FRAME = FloorPlanFrame(MPP, PLAN_SIZE_PX[1])
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture(scope='module')
def t_map(tmp_path_factory):
    """Return the T corridor map directory, written once for this module."""
    return write_t_corridor_map(tmp_path_factory.mktemp('planner') / 'map')


def _pose(x, y, heading_deg):
    """Return a map-frame pose message at corridor metres (x, y) facing a floor-plan heading."""
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = 'map'
    xm, ym = FRAME.px_to_m(px(x, y))
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(xm), float(ym)
    q = msg.pose.pose.orientation
    q.x, q.y, q.z, q.w = yaw_to_quaternion(heading_to_yaw(heading_deg))
    return msg


def test_planner_node_guides_to_a_destination(t_map, tmp_path, ros_domain, ros_client):
    """Destinations (late join), a request, route, prompts, failures, 'next' and arrival."""
    node_client = ros_client.node
    with start_node('planner_node', ros_domain, tmp_path,
                    params={'map_dir': str(t_map), 'units': 'feet'}) as node:
        said = ros_client.collect(String, 'unav/instruction')
        routes = ros_client.collect(PoseArray, 'unav/route', LATCHED)
        assert node.wait_for_output('navigation map', 20), node.output()
        # Subscribed after the node published them: transient-local delivers them anyway.
        destinations = ros_client.collect(String, 'unav/destinations', LATCHED)
        assert ros_client.wait_for(lambda: destinations, 10), node.output()
        rows = json.loads(destinations[0].data)
        assert [r['name'] for r in rows] == ['Room 101', 'Room 110', 'Closet']
        assert (rows[0]['x_m'], rows[0]['y_m']) == pytest.approx(FRAME.px_to_m(px(15, 9)))

        dest_pub = node_client.create_publisher(String, 'unav/destination', 10)
        pose_pub = node_client.create_publisher(PoseWithCovarianceStamped, 'unav/pose', 10)
        status_pub = node_client.create_publisher(String, 'unav/status', 10)
        assert ros_client.wait_for(lambda: min(p.get_subscription_count() for p in (
            dest_pub, pose_pub, status_pub)) > 0, 10), node.output()

        dest_pub.publish(String(data='Rom 101'))
        assert ros_client.wait_for(lambda: len(said) >= 1, 10), node.output()
        dest_pub.publish(String(data='Room 101'))
        assert ros_client.wait_for(lambda: len(said) >= 2, 10), node.output()
        pose_pub.publish(_pose(2.0, 0.0, 0.0))
        time.sleep(0.05)
        pose_pub.publish(_pose(2.0, 0.0, 0.0))   # a route starts when two poses agree
        assert ros_client.wait_for(lambda: len(said) >= 3 and routes and routes[-1].poses, 10)
        route = routes[-1]
        assert route.header.frame_id == 'map'
        start, end = route.poses[0].position, route.poses[-1].position
        np.testing.assert_allclose([start.x, start.y], FRAME.px_to_m(px(2, 0)), atol=1e-6)
        np.testing.assert_allclose([end.x, end.y], FRAME.px_to_m(px(15, 9)), atol=1e-6)
        q = route.poses[0].orientation
        assert abs(math.atan2(2 * q.w * q.z, 1 - 2 * q.z * q.z)) < math.radians(5)  # east

        for _ in range(3):
            status_pub.publish(String(data=json.dumps({'ok': False, 'reason': 'too few matches'})))
        assert ros_client.wait_for(lambda: len(said) >= 4, 10), node.output()
        cmd_pub = node_client.create_publisher(String, 'unav/command', 10)
        assert ros_client.wait_for(lambda: cmd_pub.get_subscription_count() > 0, 10)
        cmd_pub.publish(String(data=json.dumps({'command': 'next'})))
        assert ros_client.wait_for(lambda: len(said) >= 5, 10), node.output()
        # the step is heard when its sentence ends (about 2.3 s): no look-ahead before that
        time.sleep(2.5)
        # Walk at 20 poses/s (a burst could overrun the depth-10 queues).
        for x in np.arange(3.0, 14.1, 1.0):
            pose_pub.publish(_pose(x, 0.0, 0.0))
            time.sleep(0.05)
        # ... to the door, where the traveller stands: arrival needs two poses there
        for y in list(np.arange(1.0, 8.1, 1.0)) + [8.1]:
            pose_pub.publish(_pose(15.0, y, 90.0))
            time.sleep(0.05)
        assert ros_client.wait_for(lambda: any('arrived' in s.data for s in said), 15), \
            node.output()
        assert ros_client.wait_for(lambda: routes and not routes[-1].poses, 10)
    assert node.returncode == 0, node.output()
    texts = [s.data for s in said]
    assert texts[:5] == [
        'I do not know Rom 101. Did you mean Room 101 or Room 110?',
        'Going to Room 101. Waiting to see where you are',
        # the comfortable route: 0.6 m from the walls round the branch's corner
        '!Route to Room 101, 70 feet. Walk straight ahead 43 feet',
        '!I cannot see where you are. Please turn slowly.',
        'Walk straight ahead 43 feet',             # {"command": "next"}
    ], texts
    # the look-ahead's distance counts from where it will be heard, so it depends on the
    # walking speed the poses show (test_navigation_guidance checks it); its turn is the
    # traveller's to make: this one makes it (south into the branch) and walks on to the
    # room, so nothing more is said until arrival
    assert re.fullmatch(r'In \d+ feet, turn right', texts[5]), texts
    assert texts[6:] == ["!You have arrived at Room 101, on your left at 9 o'clock"], texts


def test_planner_node_without_a_map_exits_with_one_clear_line(tmp_path, ros_domain):
    """A missing map directory is a fatal start-up error naming it, exit status 1."""
    missing = tmp_path / 'no_such_map'
    with start_node('planner_node', ros_domain, tmp_path,
                    params={'map_dir': str(missing)}) as node:
        node.process.wait(20)
    assert node.returncode == 1, node.output()
    assert str(missing) in node.output() and 'Traceback' not in node.output()
