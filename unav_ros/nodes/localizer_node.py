"""
localizer_node: localizes camera frames against the map; publishes pose and status.

Thin glue over :class:`unav_ros.localization.Localizer`. The image callback only
puts the message in a one-slot mailbox (:class:`LatestFrame`); a worker thread
takes the newest frame, localizes it at most ``max_rate`` times per second and
publishes ``unav/pose`` (geometry_msgs/PoseWithCovarianceStamped, frame ``map``,
REP-103, stamped with the image's stamp) on success and ``unav/status``
(std_msgs/String, JSON) for every attempt. Frames that arrive while a
localization runs are dropped and counted. With no frame for ``camera_timeout``
seconds the status says so (``reason: "no camera images"``), repeatedly, so the
planner can tell the traveller.

Every option of :class:`~unav_ros.localization.config.LocalizerConfig` is a
parameter of the same name; its dict options (``extractor_conf``,
``matcher_conf``, ``global_conf``: runtime, device, weights paths...) take JSON
strings.
"""

from dataclasses import fields, MISSING
import json
import math
import threading
import time
from typing import Any, Dict, Optional

from geometry_msgs.msg import PoseWithCovarianceStamped
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data, QoSProfile
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import String

from unav_ros.geometry import yaw_to_quaternion
from unav_ros.localization import Localizer
from unav_ros.localization.config import ConfigError, LocalizerConfig
from unav_ros.mapfile import MapError
from unav_ros.models import ModelError
from unav_ros.nodes.image_msgs import (check_image_msg, compressed_to_bgr8, ImageMessageError,
                                       msg_to_bgr8)
from unav_ros.nodes.latest_frame import LatestFrame, RateLimiter
from unav_ros.nodes.params import declare
from unav_ros.nodes.spin import spin_node
from unav_ros.status import NO_CAMERA_IMAGES

# Yaw variance published with a pose (rad^2): PnP headings are good to a few degrees,
# the paper's weighted-average fallback keeps the PnP heading but its position is coarser.
YAW_VARIANCE = {'pnp': math.radians(3.0) ** 2, 'weighted': math.radians(10.0) ** 2}
UNKNOWN_VARIANCE = 1e6  # z, roll, pitch: not estimated (the traveller walks on a floor)

OPTION_HELP = {
    'top_k': 'Reference views retrieved per query (paper K)',
    'min_matches': 'Verified matches for a candidate to join the weighted average (paper: 75)',
    'fallback_matches': 'Matches for the best candidate alone to be used (paper: 30)',
    'k_step': 'Increase of K when no candidate passes',
    'k_max': 'Largest K before the localization fails',
    'extractor_conf': 'JSON options of the local feature extractor (runtime, device, weights)',
    'matcher_conf': 'JSON options of the matcher (runtime, device, weights)',
    'global_conf': 'JSON options of the global descriptor (runtime, device, weights)',
    'matcher': "Matcher name; empty = the map's default",
    'evolution': 'Add confidently localized frames to the map (written atomically)',
    'position_rule': "Published position: 'auto' (PnP when it agrees with the average), "
                     "'pnp' or 'weighted'",
    'triangulate_matches': 'Give query matches seen by two reference views a 3D point from '
                           'their known poses, pooled with the landmarks for PnP',
}


def _default(f) -> Any:
    if f.default is not MISSING:
        return f.default
    return f.default_factory()


class LocalizerNode(Node):
    """Subscribes ``image_raw``; publishes ``unav/pose`` and ``unav/status``."""

    def __init__(self) -> None:
        super().__init__('localizer_node')
        map_dir = declare(self, 'map_dir', '', 'Map directory built by `unav map build` '
                          '(required)', read_only=True)
        self.max_rate = declare(self, 'max_rate', 2.0, 'Most localizations per second (0: no '
                                'limit beyond the localization time)')
        use_compressed = declare(self, 'use_compressed', False, 'Subscribe '
                                 'image_raw/compressed (sensor_msgs/CompressedImage) instead '
                                 'of image_raw')
        self.camera_timeout = declare(self, 'camera_timeout', 3.0, 'Seconds without images '
                                      'before the status reports that the camera stopped')
        self.config = self._declare_config()
        if not map_dir:
            raise ConfigError('parameter map_dir is required (a map directory)')
        started = time.monotonic()
        self.localizer = Localizer.from_map_dir(map_dir, self.config)
        self.get_logger().info(f'map {map_dir} loaded in {time.monotonic() - started:.1f} s')
        self.slot = LatestFrame()
        self.limiter = RateLimiter(self.max_rate)
        self.bad_kinds: Dict[str, int] = {}
        self.attempts = 0
        self.successes = 0
        self.last_frame_time: Optional[float] = None
        self.started_time = self._clock_s()
        self.last_timeout_report = -float('inf')
        self.pose_pub = self.create_publisher(PoseWithCovarianceStamped, 'unav/pose', 10)
        self.status_pub = self.create_publisher(String, 'unav/status', QoSProfile(depth=10))
        if use_compressed:
            self.create_subscription(CompressedImage, 'image_raw/compressed', self._on_image,
                                     qos_profile_sensor_data)
        else:
            self.create_subscription(Image, 'image_raw', self._on_image,
                                     qos_profile_sensor_data)
        self.create_timer(0.5, self._watch_camera)
        self._stop = threading.Event()
        self._worker = threading.Thread(target=self._work, daemon=True)
        self._worker.start()

    def _declare_config(self) -> LocalizerConfig:
        values = {}
        for f in fields(LocalizerConfig):
            default = _default(f)
            help_text = OPTION_HELP.get(f.name, f'Localizer option {f.name} '
                                        '(see unav_ros.localization.config)')
            if isinstance(default, dict):
                raw = declare(self, f.name, json.dumps(default), help_text)
                try:
                    values[f.name] = json.loads(raw) if raw else {}
                except json.JSONDecodeError as exc:
                    raise ConfigError(f'parameter {f.name} is not valid JSON: {exc}') from exc
            else:
                values[f.name] = declare(self, f.name, default, help_text)
        return LocalizerConfig.from_dict(values)

    def _clock_s(self) -> float:
        """Return the node's clock in seconds (simulated time under use_sim_time)."""
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_image(self, msg) -> None:
        self.last_frame_time = self._clock_s()
        if isinstance(msg, Image):
            try:  # a malformed message must never displace a good frame in the slot
                check_image_msg(msg)
            except ImageMessageError as exc:
                self._report_bad(exc, msg)
                return
        self.slot.put(msg)

    def _report_bad(self, exc: ImageMessageError, msg) -> None:
        count = self.bad_kinds.get(exc.kind, 0)
        self.bad_kinds[exc.kind] = count + 1
        if count == 0:
            self.get_logger().error(f'skipping malformed image ({exc.kind}): {exc}; further '
                                    f'images with this fault are skipped silently')
        self._publish_status({'ok': False, 'reason': f'bad image: {exc.kind}'},
                             stamp=msg.header.stamp)

    def _watch_camera(self) -> None:
        now = self._clock_s()
        last = self.last_frame_time if self.last_frame_time is not None else self.started_time
        if now - last > self.camera_timeout and \
                now - self.last_timeout_report > self.camera_timeout:
            self.last_timeout_report = now
            self._publish_status({'ok': False, 'reason': NO_CAMERA_IMAGES,
                                  'seconds_without_images': round(now - last, 1)})

    def _decode(self, msg) -> Optional[Any]:
        try:
            if isinstance(msg, CompressedImage):
                return compressed_to_bgr8(msg)
            return msg_to_bgr8(msg)
        except ImageMessageError as exc:
            self._report_bad(exc, msg)
            return None

    def _work(self) -> None:
        while not self._stop.is_set():
            wait = self.limiter.wait_time()
            if wait > 0:
                self._stop.wait(wait)
                continue
            msg = self.slot.take(timeout=0.2)
            if msg is None:
                continue
            self.limiter.mark()
            image = self._decode(msg)
            if image is None:
                continue
            started = time.monotonic()
            result = self.localizer.localize(image)
            self.attempts += 1
            status = result.to_json()
            status.pop('cam_to_world', None)
            status['latency_ms'] = round(1000.0 * (time.monotonic() - started), 1)
            if result.ok and result.x_m is not None:
                self.successes += 1
                self.pose_pub.publish(self._pose(result, msg.header.stamp))
            self._publish_status(status, stamp=msg.header.stamp)

    def _pose(self, result, stamp) -> PoseWithCovarianceStamped:
        msg = PoseWithCovarianceStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = 'map'
        msg.pose.pose.position.x = float(result.x_m)
        msg.pose.pose.position.y = float(result.y_m)
        qx, qy, qz, qw = yaw_to_quaternion(float(result.yaw))
        o = msg.pose.pose.orientation
        o.x, o.y, o.z, o.w = qx, qy, qz, qw
        cov = [0.0] * 36
        cxy = result.covariance_xy
        if cxy is not None:
            cov[0], cov[1], cov[6], cov[7] = (float(cxy[0][0]), float(cxy[0][1]),
                                              float(cxy[1][0]), float(cxy[1][1]))
        else:
            cov[0] = cov[7] = 1.0
        cov[14] = cov[21] = cov[28] = UNKNOWN_VARIANCE
        cov[35] = YAW_VARIANCE.get(result.position_source or 'weighted',
                                   YAW_VARIANCE['weighted'])
        msg.pose.covariance = cov
        return msg

    def _publish_status(self, status: Dict[str, Any], stamp=None) -> None:
        received, dropped = self.slot.counts()
        status.update({'frames_received': received, 'frames_dropped': dropped,
                       'frames_malformed': sum(self.bad_kinds.values()),
                       'attempts': self.attempts, 'successes': self.successes})
        if stamp is not None:
            status['stamp'] = stamp.sec + stamp.nanosec * 1e-9
        self.status_pub.publish(String(data=json.dumps(status)))

    def destroy_node(self) -> None:
        """Stop the worker, then destroy the node."""
        self._stop.set()
        self.slot.close()
        self._worker.join(timeout=10.0)
        super().destroy_node()


def main(args=None) -> int:
    """Run localizer_node; exit 1 with one clear line if the map or models cannot load."""
    return spin_node(LocalizerNode, 'localizer_node', fatal=(MapError, ModelError, ConfigError),
                     prefix='cannot start: ', args=args)


if __name__ == '__main__':
    raise SystemExit(main())
