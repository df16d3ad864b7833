"""
localizer_node: localizes camera frames against the map; publishes pose and status.

Thin glue over :class:`unav_ros.localization.Localizer`. The image callback only
puts the message in a one-slot mailbox (:class:`LatestFrame`); a worker thread
takes the newest frame, localizes it at most ``max_rate`` times per second and
publishes, stamped with the image's stamp, in frame ``map`` (REP-103):

* ``unav/fix`` (geometry_msgs/PoseWithCovarianceStamped): the raw per-frame
  localization, on every success (what ``unav eval`` scores);
* ``unav/pose`` (the same type): the tracked pose
  (:class:`unav_ros.tracking.Tracker`, a particle filter over the fixes that
  rejects outliers, keeps the track out of walls and re-localizes after agreeing
  fixes), whenever the track is believed; with ``tracking`` false, the raw fix;
* ``unav/status`` (std_msgs/String, JSON) for every attempt: the localization's
  outcome, plus ``tracked`` (a pose went out on ``unav/pose`` for this frame),
  ``pose_source`` ('track', 'fix' or null) and ``track`` (the tracker's state).

With a believed track, each frame is localized with the track's prediction as
prior (``prior_guided``: fewer, nearer candidates are matched). The camera's focal
length is learned once (``focal_learn_fixes`` confident fixes, 10 here) and kept
per camera ``frame_id`` in ``focal_store`` (JSON, written atomically; default
``$ROS_HOME/unav_ros/focal_lengths.json``); setting ``focal_reset`` true forgets
it (it is then learned again). The focal length in use goes out on the latched
``unav/camera_info_learned`` (sensor_msgs/CameraInfo, the images' frame_id and size,
pinhole ``K`` of :func:`unav_ros.intrinsics.from_focal_ratio`; all-zero ``K`` once
forgotten) whenever it changes; camera_node puts it in its ``camera_info``.

With ``publish_tf``, each pose on ``unav/pose`` is also the TF ``map`` ->
``base_frame`` (``base_link``, REP-105; :func:`unav_ros.frames.planar_pose`) through
tf2_ros where it is installed.

Frames that arrive while a localization runs are dropped and counted. With no
frame for ``camera_timeout`` seconds the status says so (``reason: "no camera
images"``), repeatedly, so the planner can tell the traveller.

Once a second ``/diagnostics`` (diagnostic_msgs/DiagnosticArray) carries
``localizer_node: localization`` (hardware_id: the map directory): WARN while no
images arrive or when the last localizations all failed, with frame counts and the
median stage timings (:func:`unav_ros.health.localizer_health`); a map that cannot
load is one ERROR before the node exits.

Every option of :class:`~unav_ros.localization.config.LocalizerConfig` is a
parameter of the same name; its dict options (``extractor_conf``,
``matcher_conf``, ``global_conf``: runtime, device, weights paths...) take JSON
strings.
"""

from collections import deque
from dataclasses import fields, MISSING
import json
import os
from pathlib import Path
import threading
import time
from typing import Any, Dict, Optional

from geometry_msgs.msg import PoseWithCovarianceStamped
import numpy as np
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data, QoSProfile
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from std_msgs.msg import String

from unav_ros.frames import BASE_FRAME, MAP_FRAME, planar_pose
from unav_ros.geometry import quaternion_to_yaw, yaw_to_quaternion
from unav_ros.health import Health, localizer_health, TIMING_WINDOW
from unav_ros.intrinsics import from_focal_ratio, uncalibrated
from unav_ros.latest_frame import LatestFrame, RateLimiter
from unav_ros.localization import Localizer
from unav_ros.localization.config import (ConfigError, LocalizerConfig, PNP_CANDIDATES,
                                          POSITION_RULES, RETRIEVAL_METHODS,
                                          VERIFICATION_METHODS)
from unav_ros.localization.focal import load_focal, remove_focal, save_focal
from unav_ros.mapfile import MapError
from unav_ros.models import ModelError
from unav_ros.models.registry import MATCHERS
from unav_ros.ros.camera_info_msgs import intrinsics_to_msg, learned_qos, LEARNED_TOPIC
from unav_ros.ros.diagnostics import Diagnostics
from unav_ros.ros.image_msgs import (check_image_msg, compressed_to_bgr8, ImageMessageError,
                                     msg_to_bgr8)
from unav_ros.ros.params import declare, LiveParameters
from unav_ros.ros.spin import spin_node
from unav_ros.ros.tf_msgs import broadcaster, transform_msg
from unav_ros.status import NO_CAMERA_IMAGES
from unav_ros.tracking import (fix_from_result, prior_of, Tracker, TrackerConfig,
                               walls_of_map)

DIAGNOSTIC = 'localization'   # /diagnostics status 'localizer_node: localization'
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
    'pose_support_share': "Share of a candidate's verified matches that must agree with "
                          'the pose for it to support the pose; when supporters hold less '
                          'than this share of the matches, other poses are tried (0: off)',
    'pose_support_px': 'Sampson distance (pixels) within which a verified match agrees with '
                       'the pose',
    'prior_min_views': "A guided pose on fewer of the prior's views (accepted candidates) "
                       'is checked by the unguided search, whose pose wins with more inliers',
    'pnp_sure_inliers': 'A pose with fewer PnP inliers is thin: the next candidates are '
                        'matched too, and their pose wins with more inliers (0: off; the '
                        'search near the tracked pose does not do this)',
    'triangulate_matches': 'Give query matches seen by two reference views a 3D point from '
                           'their known poses, pooled with the landmarks for PnP',
}


TRACKER_HELP = {
    'particles': 'Tracker particles (more: smoother, slower)',
    'max_speed_mps': 'Fastest plausible walk, m/s (the tracker caps its particles at it)',
    'accel_sigma_mps2': 'Random acceleration of the walker model, m/s^2',
    'turn_sigma_dps': 'Random turning of the heading, deg per square-root second',
    'min_fix_sigma_m': 'Least position standard deviation believed of a fix, metres',
    'min_fix_sigma_yaw_deg': 'Least heading standard deviation believed of a fix, degrees',
    'gate_chi2': 'Squared Mahalanobis distance (position and heading) beyond which a fix is '
                 'an outlier (16.27: 99.9 %, 3 degrees of freedom)',
    'confirm_fixes': 'Agreeing fixes before a new track is published (1: the first fix)',
    'relocalize_fixes': 'Agreeing outliers in a row that move the track there (a jump)',
    'relocalize_min_s': 'Least seconds those agreeing outliers must span (a traveller '
                        'standing before a look-alike view repeats one wrong fix)',
    'lost_after_s': 'Seconds without an accepted fix before the track is dropped',
    'max_sigma_m': 'A track broader than this (metres) is dropped',
    'inject_share': 'Share of the particles moved to an accepted precise fix (wall '
                    'permitting)',
    'inject_max_sigma_m': 'Only fixes this precise (metres, after the floor) move particles',
    'likelihood_floor_chi2': 'Squared Mahalanobis distance from a fix beyond which a '
                             "particle's weight falls no further (a wrong fix cannot prune "
                             'the particles where the traveller is)',
    'weak_inlier_share': 'A PnP fix with fewer inliers than this share of the median of '
                         'recent accepted fixes is weak: used only within weak_gate_chi2, '
                         'it never re-localizes or confirms the track (0: every fix is '
                         'strong)',
    'weak_gate_chi2': 'A weak fix is used only this close to the track (squared '
                      'Mahalanobis distance; 9: 97 %, 3 degrees of freedom)',
    'seed': 'Random seed of the particle filter',
}


# Ranges of the numeric options (the configs' own checks, run again on every set, add the
# strict and cross-option bounds); options not named here: 0 to LARGE.
LARGE = 1e6
OPTION_LIMITS = {
    'top_k': (1, 1000), 'k_step': (1, 1000), 'k_max': (1, 1000), 'min_matches': (0, 10000),
    'fallback_matches': (0, 10000), 'num_threads': (0, 256), 'verification_confidence': (0, 1),
    'mnn_ratio_threshold': (0, 1), 'refine_ratio': (0, 1), 'focal_max_disagreement': (0, 1),
    'initial_fov_deg': (10, 170), 'min_fov_deg': (10, 170), 'max_fov_deg': (10, 170),
    'known_focal': (0, 10), 'refine_max_view_angle_deg': (0, 180),
    'evolution_min_heading_deg': (0, 180), 'prior_max_yaw_deg': (0, 180),
    'particles': (10, 100000), 'inject_share': (0, 1), 'gate_chi2': (0, 1000),
    'likelihood_floor_chi2': (0, 1000), 'max_speed_mps': (0, 10), 'turn_sigma_dps': (0, 720),
    'min_fix_sigma_yaw_deg': (0, 180), 'seed': (0, 2 ** 31 - 1), 'weak_inlier_share': (0, 1),
    'pose_support_share': (0, 1), 'pose_support_px': (0, 100),
    'weak_gate_chi2': (0, 1000), 'prior_min_views': (1, 1000),
}
# String options and the values they take
OPTION_CHOICES = {
    'retrieval': RETRIEVAL_METHODS, 'verification': VERIFICATION_METHODS,
    'position_rule': POSITION_RULES, 'pnp_candidates': PNP_CANDIDATES,
    'matcher': ('',) + tuple(MATCHERS), 'cascade_matcher': ('',) + tuple(MATCHERS),
}


def _limits(name: str, default: Any):
    if isinstance(default, bool) or not isinstance(default, (int, float)):
        return None
    return OPTION_LIMITS.get(name, (0, LARGE))


# Node defaults that differ from the library's: a node serves one camera, whose focal
# length is worth learning (the library's query sets mix cameras).
NODE_DEFAULTS = {'focal_learn_fixes': 10}


def _default(f) -> Any:
    if f.name in NODE_DEFAULTS:
        return NODE_DEFAULTS[f.name]
    if f.default is not MISSING:
        return f.default
    return f.default_factory()


class LocalizerNode(Node):
    """Subscribes ``image_raw``; publishes ``unav/fix``, ``unav/pose`` and ``unav/status``."""

    def __init__(self) -> None:
        super().__init__('localizer_node')
        map_dir = declare(self, 'map_dir', '', 'Map directory built by `unav map build` '
                          '(required)', read_only=True)
        self.max_rate = declare(self, 'max_rate', 2.0, 'Most localizations per second (0: no '
                                'limit beyond the localization time)', limits=(0.0, 100.0))
        use_compressed = declare(self, 'use_compressed', False, 'Subscribe '
                                 'image_raw/compressed (sensor_msgs/CompressedImage) instead '
                                 'of image_raw')
        self.camera_timeout = declare(self, 'camera_timeout', 3.0, 'Seconds without images '
                                      'before the status reports that the camera stopped',
                                      limits=(0.1, 3600.0))
        self.config = self._declare_config()
        self.tracking = declare(self, 'tracking', True, 'Publish the tracked pose on '
                                'unav/pose (false: the raw fix, as on unav/fix)')
        tracker_config = self._declare_tracker()
        self.prior_guided = declare(self, 'prior_guided', True, 'Localize with the tracked '
                                    "pose's prediction as prior (needs tracking)")
        store = declare(self, 'focal_store', '', 'JSON file of the learned focal length per '
                        'camera frame_id (empty: $ROS_HOME/unav_ros/focal_lengths.json)')
        self.focal_store = Path(store).expanduser() if store else Path(os.environ.get(
            'ROS_HOME', Path.home() / '.ros')) / 'unav_ros' / 'focal_lengths.json'
        declare(self, 'focal_reset', False, "Set true to forget the camera's learned focal "
                'length (it is learned again)')
        self.frame_id = declare(self, 'frame_id', MAP_FRAME, 'Frame of unav/fix and unav/pose '
                                "and the TF's parent: the map's (the planner's frame_id)")
        self.base_frame = declare(self, 'base_frame', BASE_FRAME, "The traveller's frame: "
                                  'child of the map TF from unav/pose (REP-105)')
        publish_tf = declare(self, 'publish_tf', True, 'Broadcast map -> base_frame on /tf '
                             'with each unav/pose (needs tf2_ros)')
        self._focal_reset = threading.Event()
        self.camera_id: Optional[str] = None
        if not map_dir:
            raise ConfigError('parameter map_dir is required (a map directory)')
        started = time.monotonic()
        self.localizer = Localizer.from_map_dir(map_dir, self.config)
        self.get_logger().info(f'map {map_dir} loaded in {time.monotonic() - started:.1f} s')
        walls = walls_of_map(self.localizer.map)
        self.tracker = Tracker(tracker_config, walls)
        if self.tracking:
            self.get_logger().info(f'tracking on, {len(walls) if walls else 0} wall segments')
        self.slot = LatestFrame()
        self.limiter = RateLimiter(self.max_rate, clock=self._clock_s)   # use_sim_time
        self.bad_kinds: Dict[str, int] = {}
        self.attempts = 0
        self.successes = 0
        self.failures_in_row = 0
        self.last_reason = ''
        self.recent = deque(maxlen=TIMING_WINDOW)   # (latency_ms, timing_ms) of attempts
        self.last_frame_time: Optional[float] = None
        self.started_time = self._clock_s()
        self.last_timeout_report = -float('inf')
        self.pose_pub = self.create_publisher(PoseWithCovarianceStamped, 'unav/pose', 10)
        self.fix_pub = self.create_publisher(PoseWithCovarianceStamped, 'unav/fix', 10)
        self.status_pub = self.create_publisher(String, 'unav/status', QoSProfile(depth=10))
        self.learned_pub = self.create_publisher(CameraInfo, LEARNED_TOPIC, learned_qos())
        self._learned_sent = None   # (frame_id, focal ratio) last on unav/camera_info_learned
        self.tf = broadcaster(self, False, f'{MAP_FRAME} -> {self.base_frame}') \
            if publish_tf else None
        if use_compressed:
            self.create_subscription(CompressedImage, 'image_raw/compressed', self._on_image,
                                     qos_profile_sensor_data)
        else:
            self.create_subscription(Image, 'image_raw', self._on_image,
                                     qos_profile_sensor_data)
        self.create_timer(0.5, self._watch_camera)
        self.diagnostics = Diagnostics(self, DIAGNOSTIC, self._health, hardware_id=map_dir)
        self._stop = threading.Event()
        self._worker = threading.Thread(target=self._work, daemon=True)
        self._worker.start()
        self._live_parameters()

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
                values[f.name] = declare(self, f.name, default, help_text,
                                         limits=_limits(f.name, default),
                                         choices=OPTION_CHOICES.get(f.name))
        return LocalizerConfig.from_dict(values)

    def _declare_tracker(self) -> TrackerConfig:
        values = {f.name: declare(self, f.name, _default(f), TRACKER_HELP[f.name],
                                  limits=_limits(f.name, _default(f)))
                  for f in fields(TrackerConfig)}
        try:
            return TrackerConfig(**values).check()
        except ValueError as exc:
            raise ConfigError(f'tracker parameter: {exc}') from exc

    def _live_parameters(self) -> None:
        """Apply max_rate, camera_timeout, prior_guided, the tracker's thresholds, focal_reset."""
        built = 'the localizer and its models are built with it at start-up'
        restart = {f.name: built for f in fields(LocalizerConfig)}
        restart.update(particles='the particle filter is made with it at start-up',
                       seed='the particle filter is made with it at start-up',
                       use_compressed='the image subscription is made with it at start-up')
        self.live = LiveParameters(self, restart)
        self.live.add(['max_rate'],
                      lambda v: lambda: self.limiter.set_rate(v['max_rate']))
        self.live.attribute('camera_timeout', self)
        self.live.attribute('prior_guided', self)
        thresholds = [f.name for f in fields(TrackerConfig) if f.name not in restart]
        self.live.add(thresholds, self._set_tracker)
        self.live.add(['focal_reset'],
                      lambda v: self._focal_reset.set if v['focal_reset'] else lambda: None)

    def _set_tracker(self, values):
        """Check new tracker thresholds; return what hands them to the running tracker."""
        names = [f.name for f in fields(TrackerConfig)]
        try:
            config = TrackerConfig(**self.live.current(names, values)).check()
        except ValueError as exc:
            raise ValueError(f'tracker parameter: {exc}') from None
        return lambda: self.tracker.reconfigure(config)

    def _camera_focal(self, frame_id: str) -> None:
        """On the first frame of a camera, take its stored focal length (or learn it)."""
        camera = frame_id or 'camera'
        learner = self.localizer.focal_learner
        if self._focal_reset.is_set():
            self._focal_reset.clear()
            self._store_focal(remove_focal, camera)
            if learner is not None:
                learner.reset('focal_reset parameter')
            self.localizer.known_focal = None
            self.get_logger().info(f'focal length of camera {camera!r} forgotten; learning it '
                                   'again')
        if camera == self.camera_id or learner is None:
            self.camera_id = camera
            return
        if self.camera_id is not None:   # another camera: what was learned is not its
            learner.reset(f'camera {camera!r}')
            self.localizer.known_focal = None
        self.camera_id = camera
        ratio = load_focal(self.focal_store, camera)
        if ratio is None:
            return
        try:
            self.localizer.known_focal = ratio
        except ValueError as exc:
            self.get_logger().warning(f'ignoring the stored focal length of {camera!r}: {exc}')
            return
        self.get_logger().info(f'camera {camera!r}: focal length {ratio:.4f} x width from '
                               f'{self.focal_store}')

    def _store_focal(self, action, camera: str, *args, **kwargs) -> None:
        try:
            action(self.focal_store, camera, *args, **kwargs)
        except (OSError, ValueError) as exc:
            self.get_logger().error(f'cannot update the focal store {self.focal_store}: {exc}')

    def _after_focal_event(self, event: str) -> None:
        if event == 'learned':
            ratio = self.localizer.known_focal
            self.get_logger().info(f'camera {self.camera_id!r}: focal length learned, '
                                   f'{ratio:.4f} x width; kept in {self.focal_store}')
            self._store_focal(save_focal, self.camera_id, ratio,
                              fixes=self.localizer.config.focal_learn_fixes)
        elif event == 'reset':
            self.get_logger().warning(f'camera {self.camera_id!r}: learned focal length reset '
                                      '(fixes disagreed); learning it again')
            self._store_focal(remove_focal, self.camera_id)

    def _publish_learned(self, header, shape) -> None:
        """Publish the focal length in use on unav/camera_info_learned when it changed."""
        ratio = self.localizer.known_focal
        sent = (header.frame_id, ratio)
        if sent == self._learned_sent or (ratio is None and self._learned_sent is None):
            return
        self._learned_sent = sent
        height, width = shape[:2]
        intrinsics = (uncalibrated(width, height) if ratio is None
                      else from_focal_ratio(ratio, width, height))
        self.learned_pub.publish(intrinsics_to_msg(intrinsics, header.stamp, header.frame_id))

    def _publish_pose(self, msg: PoseWithCovarianceStamped) -> None:
        """Publish ``unav/pose`` and, with tf2_ros, the TF map -> base_frame of it."""
        self.pose_pub.publish(msg)
        if self.tf is None:
            return
        pose = msg.pose.pose
        yaw = quaternion_to_yaw(pose.orientation.x, pose.orientation.y, pose.orientation.z,
                                pose.orientation.w)
        self.tf.sendTransform(transform_msg(planar_pose(pose.position.x, pose.position.y, yaw),
                                            msg.header.stamp, self.frame_id, self.base_frame))

    def _prior(self, stamp):
        """Return the track's prediction at ``stamp`` as a localization prior, or None."""
        if not (self.tracking and self.prior_guided):
            return None
        return prior_of(self.tracker.predict(stamp.sec + stamp.nanosec * 1e-9))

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

    def _seconds_without_images(self, now: float) -> float:
        """Return the seconds since the last image (since start-up before the first)."""
        if self.last_frame_time is not None:
            return now - self.last_frame_time
        return now - self.started_time if self.started_time > 0.0 else 0.0

    def _watch_camera(self) -> None:
        now = self._clock_s()
        if self.started_time <= 0.0:   # use_sim_time before the first /clock: count from it
            self.started_time = now
            return
        without = self._seconds_without_images(now)
        if without > self.camera_timeout and \
                now - self.last_timeout_report > self.camera_timeout:
            self.last_timeout_report = now
            self._publish_status({'ok': False, 'reason': NO_CAMERA_IMAGES,
                                  'seconds_without_images': round(without, 1)})

    def _health(self) -> Health:
        received, dropped = self.slot.counts()
        recent = list(self.recent)
        return localizer_health(
            seconds_without_images=self._seconds_without_images(self._clock_s()),
            camera_timeout=self.camera_timeout, received=received, dropped=dropped,
            malformed=sum(self.bad_kinds.values()), attempts=self.attempts,
            successes=self.successes, failures_in_row=self.failures_in_row,
            last_reason=self.last_reason, latencies_ms=[r[0] for r in recent],
            timings_ms=[r[1] for r in recent],
            track_state=self.tracker.state if self.tracking else None)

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
            if wait > 0:   # node-clock seconds: recheck often, a sim clock may run fast
                self._stop.wait(min(wait, 0.05))
                continue
            msg = self.slot.take(timeout=0.2)
            if msg is None:
                continue
            self.limiter.mark()
            image = self._decode(msg)
            if image is None:
                continue
            self._camera_focal(msg.header.frame_id)
            started = time.monotonic()
            result = self.localizer.localize(image, prior=self._prior(msg.header.stamp))
            self._after_focal_event(result.focal_event)
            self._publish_learned(msg.header, image.shape)
            self.attempts += 1
            status = result.to_json()
            status.pop('cam_to_world', None)
            status['latency_ms'] = round(1000.0 * (time.monotonic() - started), 1)
            self.recent.append((status['latency_ms'], status['timing_ms']))
            self.failures_in_row = 0 if result.ok else self.failures_in_row + 1
            self.last_reason = status.get('reason') or ''
            status.update(self._publish_poses(result, msg.header.stamp))
            self._publish_status(status, stamp=msg.header.stamp)

    def _publish_poses(self, result, stamp) -> Dict[str, Any]:
        """Publish the fix and the tracked pose of one attempt; return their status fields."""
        t = stamp.sec + stamp.nanosec * 1e-9
        fix = fix_from_result(result, t)
        if fix is None:
            track = self.tracker.predict(t) if self.tracking else None
            return {'tracked': False, 'pose_source': None,
                    'track': track.to_json() if track is not None else None}
        self.successes += 1
        cov = (np.asarray(result.covariance_xy, np.float64) if result.covariance_xy is not None
               else np.eye(2))
        fix_msg = _pose_msg(self.frame_id, stamp, fix.x_m, fix.y_m, fix.yaw, cov,
                            fix.sigma_yaw ** 2)
        self.fix_pub.publish(fix_msg)
        if not self.tracking:
            self._publish_pose(fix_msg)
            return {'tracked': True, 'pose_source': 'fix', 'track': None}
        track = self.tracker.update(fix)
        if track.believed:
            self._publish_pose(_pose_msg(self.frame_id, stamp, track.x_m, track.y_m, track.yaw,
                                         track.cov_xy, track.sigma_yaw ** 2))
        return {'tracked': track.believed, 'pose_source': 'track' if track.believed else None,
                'track': track.to_json()}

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


def _pose_msg(frame_id: str, stamp, x_m: float, y_m: float, yaw: float, cov_xy: np.ndarray,
              var_yaw: float) -> PoseWithCovarianceStamped:
    """Build a floor pose in ``frame_id``: x, y, yaw and covariance; z, roll, pitch unknown."""
    msg = PoseWithCovarianceStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.pose.position.x = float(x_m)
    msg.pose.pose.position.y = float(y_m)
    qx, qy, qz, qw = yaw_to_quaternion(float(yaw))
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = qx, qy, qz, qw
    cov = [0.0] * 36
    cov[0], cov[1], cov[6], cov[7] = (float(cov_xy[0][0]), float(cov_xy[0][1]),
                                      float(cov_xy[1][0]), float(cov_xy[1][1]))
    cov[14] = cov[21] = cov[28] = UNKNOWN_VARIANCE
    cov[35] = float(var_yaw)
    msg.pose.covariance = cov
    return msg


def main(args=None) -> int:
    """Run localizer_node; exit 1 with one clear line if the map or models cannot load."""
    return spin_node(LocalizerNode, 'localizer_node', fatal=(MapError, ModelError, ConfigError),
                     prefix='cannot start: ', args=args, what=DIAGNOSTIC)


if __name__ == '__main__':
    raise SystemExit(main())
