"""
planner_node: routes to a destination and speaks turn-by-turn guidance.

Thin glue over :mod:`unav_ros.navigation`: poses (``unav/pose``, frame
``map``, REP-103) and the localizer's ``unav/status`` go into
:class:`~unav_ros.navigation.guidance.Guidance`; its prompts are published on
``unav/instruction`` (urgent ones start with ``!``), the current route on
``unav/route`` (``PoseArray`` in ``map``, each pose facing along its leg; an
empty array when there is no route; kept for the trial runner and the tests) and
the same poses as a ``nav_msgs/Path`` on ``unav/path`` (for RViz), the
destinations once, transient-local, on ``unav/destinations`` as a JSON list of
``{"name", "x_px", "y_px", "x_m", "y_m"}`` (``x_m``, ``y_m``: metres in
``map``). For RViz (``config/unav.rviz``) it also publishes, transient-local, the
walls once as ``unav/map`` (``nav_msgs/OccupancyGrid``, ``map_resolution_m``) and
``unav/map_markers`` (``visualization_msgs/MarkerArray``: walls, navigation graph,
destinations with their names, the current target; published again when the
target changes); :mod:`unav_ros.ros.map_msgs` builds these. A destination name on
``unav/destination`` starts guidance; an empty one stops it. ``unav/command``
(JSON ``{"command": "next"}`` or ``{"command": "stop"}``, from the voice node)
says the current step again from the traveller's position, or stops guidance.

Once a second ``/diagnostics`` carries ``planner_node: guidance`` (hardware_id: the
map directory): the guidance state and destination, WARN when the localizer reports
no camera images or guidance has lost the traveller
(:func:`unav_ros.health.planner_health`); a map that cannot load is one ERROR
before the node exits.
"""

import json
import math

from geometry_msgs.msg import Pose, PoseArray, PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Path
from rclpy.node import Node
from std_msgs.msg import String

from unav_ros import mapfile
from unav_ros.geometry import quaternion_to_yaw, yaw_to_heading, yaw_to_quaternion
from unav_ros.health import Health, planner_health
from unav_ros.navigation import wording
from unav_ros.navigation.guidance import Guidance, GuidanceConfig, NAVIGATING, WAITING
from unav_ros.navigation.map_planner import load_map_planner
from unav_ros.navigation.route import COMFORT_M
from unav_ros.ros import map_msgs, qos
from unav_ros.ros.diagnostics import Diagnostics
from unav_ros.ros.params import declare, LiveParameters
from unav_ros.ros.spin import spin_node
from visualization_msgs.msg import MarkerArray

DIAGNOSTIC = 'guidance'   # /diagnostics status 'planner_node: guidance'

# The GuidanceConfig fields that are parameters: help text and range (checked again,
# with the strict bounds and the units, by GuidanceConfig.check). All are live.
GUIDANCE_PARAMETERS = {
    'units': ('Spoken distances', None),
    'arrival_radius_m': ('Arrival is announced within this distance, metres', (0.0, 20.0)),
    'off_route_m': ('Re-plan when farther than this from the route, metres', (0.0, 50.0)),
    'wrong_way_m': ('Re-plan after walking back this far along the route, metres',
                    (0.0, 50.0)),
    'look_ahead_m': ("Warn of a turn this far ahead ('In 10 feet, turn left', counted "
                     'from where the traveller will be when it is heard), m', (0.0, 50.0)),
    'turn_radius_m': ('Announce a turn this close to its corner, metres', (0.0, 10.0)),
    'repeat_interval_s': ('The same prompt is not repeated within this, seconds',
                          (0.0, 600.0)),
    'replan_interval_s': ('Least time between two re-plans, seconds', (0.0, 600.0)),
    'failure_streak': ('Localization failures in a row before asking to turn', (1, 100)),
    'start_confirmations': ('Poses in a row that must agree (within start_agree_m) before a '
                            'route starts', (1, 100)),
    'start_agree_m': ('How close the poses that start a route must be, metres', (0.0, 20.0)),
    'replan_confirmations': ('Poses in a row off the route (or walking back) before a '
                             're-plan is said', (1, 100)),
    'arrival_confirmations': ('Poses in a row within arrival_radius_m before arrival is '
                              'said (it is final: the traveller stops)', (1, 100)),
    'max_position_sigma_m': ('Poses whose position standard deviation (from their '
                             'covariance) is larger are not used, metres (0: use all)',
                             (0.0, 50.0)),
    'robust_steps': ('Choose each step so that it works when the turn is made with the '
                     'error below (false: the nearest clock hour)', None),
    'over_rotation_deg': ("The traveller's mean over-rotation of a turn, degrees",
                          (0.0, 90.0)),
    'slight_over_rotation_deg': ('The same for a slight (30 degree) turn', (0.0, 90.0)),
    'turn_spread_deg': ("The spread of the traveller's turns, degrees", (0.0, 90.0)),
    'body_radius_m': ("The traveller's half width, for wall contact, metres", (0.0, 2.0)),
    'view_clear_m': ('A step that leaves the camera facing a wall nearer than this costs '
                     'view_cost_m (full below 0.5 m less), metres', (0.0, 10.0)),
    'view_cost_m': ('What such a step costs, metres of walk (0: steps may end facing a '
                    "wall at arm's length, where the camera localizes worst)", (0.0, 20.0)),
}


class PlannerNode(Node):
    """Subscribes pose, destination and status; publishes route, instructions, map for RViz."""

    def __init__(self) -> None:
        super().__init__('planner_node')
        map_dir = declare(self, 'map_dir', '', 'Map directory (unav map output); required',
                          read_only=True)
        d = GuidanceConfig()
        values = {name: declare(self, name, getattr(d, name), text, limits=limits,
                                choices=wording.UNITS if name == 'units' else None)
                  for name, (text, limits) in GUIDANCE_PARAMETERS.items()}
        config = GuidanceConfig(**values)
        comfort_m = declare(self, 'route_comfort_m', COMFORT_M,
                            'Routes keep this far from walls where they can, metres (0: '
                            'routes pulled taut round corners)', limits=(0.0, 5.0))
        destination = declare(self, 'destination', '',
                              'Destination to guide to from start-up (empty: wait for one)')
        self.frame_id = declare(self, 'frame_id', 'map',
                                'Frame of poses, the route and the map (unav/map, ...)')
        resolution_m = declare(self, 'map_resolution_m', 0.05,
                               'Cell size of the walls grid on unav/map (for RViz), metres',
                               read_only=True, limits=(0.01, 1.0))
        if not map_dir:
            raise ValueError('parameter map_dir is required (a map directory)')
        self.map = load_map_planner(map_dir, comfort_m)
        self.guidance = Guidance(self.map.planner, config)
        reliable, latched = qos.reliable(), qos.latched()
        self.instruction_pub = self.create_publisher(String, 'unav/instruction', reliable)
        self.route_pub = self.create_publisher(PoseArray, 'unav/route', latched)
        self.destinations_pub = self.create_publisher(String, 'unav/destinations', latched)
        self.path_pub = self.create_publisher(Path, 'unav/path', latched)
        self.grid_pub = self.create_publisher(OccupancyGrid, 'unav/map', latched)
        self.markers_pub = self.create_publisher(MarkerArray, 'unav/map_markers', latched)
        self.create_subscription(PoseWithCovarianceStamped, 'unav/pose', self._on_pose, reliable)
        self.create_subscription(String, 'unav/destination', self._on_destination, reliable)
        self.create_subscription(String, 'unav/status', self._on_status, reliable)
        self.create_subscription(String, 'unav/command', self._on_command, reliable)
        self._route = None
        self._target = None
        self._warned = set()
        self._localizer_reason = None   # the reason of the last unav/status
        self.diagnostics = Diagnostics(self, DIAGNOSTIC, self._health, hardware_id=map_dir)
        self._publish_destinations()
        self._publish_map(resolution_m)
        self.get_logger().info(f'navigation map {self.map.map_dir}: '
                               f'{len(self.map.places)} destinations')
        if destination:
            self._speak(self.guidance.set_destination(destination, self._now()))
        self.live = LiveParameters(self, restart={
            'route_comfort_m': 'the navigation graph is built with it',
            'frame_id': 'the map messages are published once with it'})
        self.live.add(GUIDANCE_PARAMETERS, self._set_guidance)
        self.live.add(['destination'], self._set_destination)

    def _set_guidance(self, values):
        """Check a change of guidance thresholds; return what hands them to the guidance."""
        config = GuidanceConfig(**self.live.current(GUIDANCE_PARAMETERS, values)).check()
        return lambda: self.guidance.reconfigure(config)

    def _set_destination(self, values):
        name = values['destination'].strip()
        return lambda: self._on_destination(String(data=name))

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    def _on_pose(self, msg: PoseWithCovarianceStamped) -> None:
        if msg.header.frame_id != self.frame_id:
            self._warn_once(f'frame:{msg.header.frame_id}',
                            f'ignoring poses in frame {msg.header.frame_id!r} '
                            f'(expected {self.frame_id!r})')
            return
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        if not all(math.isfinite(v) for v in (p.x, p.y, q.x, q.y, q.z, q.w)):
            self._warn_once('nan', 'ignoring a pose with NaN or infinite values')
            return
        x_px, y_px = self.map.frame.m_to_px([p.x, p.y])
        heading = yaw_to_heading(quaternion_to_yaw(q.x, q.y, q.z, q.w))
        cov = msg.pose.covariance
        sigma = math.sqrt(max(cov[0], cov[7])) if max(cov[0], cov[7]) > 0 else None
        self._speak(self.guidance.update_pose(float(x_px), float(y_px), heading, self._now(),
                                              sigma_m=sigma))

    def _on_destination(self, msg: String) -> None:
        name = msg.data.strip()
        now = self._now()
        prompts = self.guidance.set_destination(name, now) if name else self.guidance.stop(now)
        self._speak(prompts)

    def _on_command(self, msg: String) -> None:
        try:
            command = json.loads(msg.data)['command']
        except (ValueError, TypeError, KeyError):
            command = None
        if command == 'next':
            self._speak(self.guidance.next_step(self._now()))
        elif command == 'stop':
            self._speak(self.guidance.stop(self._now()))
        else:
            self._warn_once(f'command:{msg.data}', f'ignoring unknown unav/command {msg.data!r}')

    def _on_status(self, msg: String) -> None:
        try:
            status = json.loads(msg.data)
            # a localization the tracker did not believe (yet) guides no one: a failure
            ok = bool(status['ok']) and bool(status.get('tracked', True))
        except (ValueError, TypeError, KeyError):
            self._warn_once('status', f'ignoring unav/status without a JSON "ok": {msg.data!r}')
            return
        reason = str(status.get('reason', ''))
        self._localizer_reason = reason
        self._speak(self.guidance.update_localization(ok, self._now(), reason))

    def _health(self) -> Health:
        g = self.guidance
        return planner_health(state=g.state, destination=g.destination,
                              route_m=g.route.length_m if g.route is not None else None,
                              failures=g.failures, failure_streak=g.config.failure_streak,
                              replans=g.replans, last_reason=self._localizer_reason)

    def _speak(self, prompts) -> None:
        for p in prompts:
            self.get_logger().info(f'say: {p.message}')
            self.instruction_pub.publish(String(data=p.message))
        route = self.guidance.route if self.guidance.state == 'navigating' else None
        if route is not self._route:
            self._route = route
            self._publish_route(route)
        active = self.guidance.state in (WAITING, NAVIGATING)
        target = self.guidance.destination if active else None
        if target != self._target:
            self._target = target
            self._publish_markers()

    def _publish_route(self, route) -> None:
        msg = PoseArray()
        msg.header.frame_id = self.frame_id
        msg.header.stamp = self.get_clock().now().to_msg()
        if route is not None:
            pts = self.map.frame.px_to_m(route.points_px)
            yaws = [math.atan2(b[1] - a[1], b[0] - a[0]) for a, b in zip(pts[:-1], pts[1:])]
            for (x, y), yaw in zip(pts, yaws + yaws[-1:] if yaws else [0.0]):
                pose = Pose()
                pose.position.x, pose.position.y = float(x), float(y)
                (pose.orientation.x, pose.orientation.y, pose.orientation.z,
                 pose.orientation.w) = yaw_to_quaternion(yaw)
                msg.poses.append(pose)
        self.route_pub.publish(msg)
        self.path_pub.publish(map_msgs.route_path(msg))

    def _publish_map(self, resolution_m: float) -> None:
        planner, stamp = self.map.planner, self.get_clock().now().to_msg()
        boundaries_px = planner.index.segments
        width_px = mapfile.read_manifest(self.map.map_dir)['floorplan_size'][0]
        grid = map_msgs.occupancy_grid(boundaries_px, self.map.frame, width_px, resolution_m,
                                       self.frame_id, stamp)
        self.grid_pub.publish(grid)
        self._static_markers = map_msgs.static_markers(boundaries_px, planner.graph,
                                                       self.map.places, self.map.frame,
                                                       self.frame_id, stamp)
        self._publish_markers()

    def _publish_markers(self) -> None:
        place = self.guidance.planner.places.get(self._target) if self._target else None
        target = map_msgs.target_marker(place, self.map.frame, self.frame_id,
                                        self.get_clock().now().to_msg())
        self.markers_pub.publish(map_msgs.marker_array(self._static_markers, target))

    def _publish_destinations(self) -> None:
        rows = []
        for p in self.map.places:
            x, y = self.map.frame.px_to_m([p.x_px, p.y_px])
            rows.append({'name': p.name, 'x_px': p.x_px, 'y_px': p.y_px,
                         'x_m': round(float(x), 3), 'y_m': round(float(y), 3)})
        self.destinations_pub.publish(String(data=json.dumps(rows)))


def main(args=None) -> int:
    """Run planner_node; exit 1 with one clear line for a bad map or parameters."""
    return spin_node(PlannerNode, 'planner_node', fatal=(mapfile.MapError, ValueError), args=args,
                     what=DIAGNOSTIC)


if __name__ == '__main__':
    raise SystemExit(main())
