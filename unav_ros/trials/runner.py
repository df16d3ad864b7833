"""
One closed-loop trial through the real runtime graph, in simulated time.

``speech_node``, ``planner_node`` and ``localizer_node`` run as processes, as
``ros2 run`` starts them, with the shipped ``config/backpack.yaml`` and
``use_sim_time``. This module owns ``/clock`` and the world:

* every ``dt_s`` of simulated time the traveller (:mod:`unav_ros.trials.traveller`)
  moves, then ``/clock`` advances, paced to at most ``speed`` times real time;
* whenever the localizer is free (every ``localization_period_s``, the Jetson's rate:
  ``max_rate`` 2 Hz), the camera frame of that instant is rendered at the true pose
  (640x360, the trial's FOV, a little pitch and exposure noise) and published on
  ``image_raw``; simulated time stops until the localizer has answered, so this
  slow CPU behaves like the Jetson. Frames the camera takes while the localizer is
  busy are not rendered: it would drop them (it keeps only the newest);
* the localizer's ``unav/pose`` and ``unav/status`` are remapped to ``trial/...`` and
  passed on to the planner ``latency_s`` after the frame (the Jetson's localization
  time), so guidance sees poses as old as it would on the backpack;
* what the speech node says (``unav/spoken``, after its queue) is judged against
  the true pose when it starts (:mod:`unav_ros.trials.judge`) and acted on by the
  traveller when it ends; a traveller standing idle asks ``unav/command`` "next".

Simulated rather than real time: on two shared CPU cores, rendering and
localization would otherwise make the traveller walk on while frames queue,
which neither the Jetson nor a person experiences; with the clock held during
each localization the figures do not depend on how loaded this machine is.
"""

from dataclasses import asdict, dataclass, field
import json
import logging
import math
from pathlib import Path
import threading
import time
from typing import Any, Dict, List, Optional

import numpy as np

from unav_ros.bag.frames import stamp_to_ns
from unav_ros.geometry import quaternion_to_yaw, yaw_to_heading
from unav_ros.trials.grammar import parse, REPLAN_KINDS, UnknownSentence
from unav_ros.trials.judge import (Judge, JudgeConfig, route_at, route_before, true_episodes,
                                   TruePose)
from unav_ros.trials.metrics import longest_silence_s
from unav_ros.trials.scenario import time_limit_s, TrialSpec
from unav_ros.trials.traveller import Deviation, DONE, Traveller, TravellerConfig, WALK

LOG = logging.getLogger(__name__)
NODES = ('speech_node', 'planner_node', 'localizer_node')


@dataclass
class TrialSettings:
    """How a trial is run (simulated seconds unless named otherwise)."""

    dt_s: float = 0.05
    localization_period_s: float = 0.5
    latency_s: float = 0.5
    speed: float = 1.0
    stuck_s: float = 40.0
    startup_timeout_s: float = 180.0
    frame_timeout_s: float = 30.0
    time_limit_s: Optional[float] = None
    traveller: TravellerConfig = field(default_factory=TravellerConfig)
    judge: JudgeConfig = field(default_factory=JudgeConfig)


@dataclass
class Utterance:
    """One spoken sentence: when it started and ended, what the judge said of it."""

    start_s: float
    end_s: float
    text: str
    kind: str
    x_m: float
    y_m: float
    judged: bool
    wrong: bool
    reason: str


@dataclass
class TrialResult:
    """Everything a trial measured; ``metrics`` is the flat row of the batch table."""

    spec: TrialSpec
    end: str
    metrics: Dict[str, Any]
    utterances: List[Utterance]
    path: List[List[float]]
    fixes: List[List[float]]   # released at, frame stamp, x_m, y_m, heading, sigma m, deg
    routes: List[List[List[float]]]
    collisions: List[Dict[str, Any]]
    episodes: List[Dict[str, Any]]
    files: Dict[str, str] = field(default_factory=dict)
    raw_fixes: List[List[float]] = field(default_factory=list)   # unav/fix: stamp, x, y, h, sigma
    answers: List[Dict[str, Any]] = field(default_factory=list)  # the localizer's, per frame

    def to_dict(self) -> Dict[str, Any]:
        """Plain-JSON form (what ``trial.json`` holds)."""
        return {'spec': self.spec.to_dict(), 'end': self.end, 'metrics': self.metrics,
                'utterances': [asdict(u) for u in self.utterances], 'path': self.path,
                'fixes': self.fixes, 'raw_fixes': self.raw_fixes, 'answers': self.answers,
                'routes': self.routes,
                'collisions': self.collisions, 'episodes': self.episodes, 'files': self.files}


class _Graph:
    """The trial's own rclpy node: clock, camera, delay line, speech and route listener."""

    def __init__(self, domain_id: int) -> None:
        from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Image
        from std_msgs.msg import String

        from unav_ros.ros import qos
        from unav_ros.ros.client import RosClient
        self.client = RosClient(domain_id, 'unav_trial')
        node = self.client.node
        reliable, latched = qos.reliable(50), qos.latched()
        self.lock = threading.Lock()
        self.clock_pub = node.create_publisher(Clock, '/clock', 10)
        self.image_pub = node.create_publisher(Image, 'image_raw', qos.SENSOR)
        self.pose_pub = node.create_publisher(PoseWithCovarianceStamped, 'unav/pose', reliable)
        self.status_pub = node.create_publisher(String, 'unav/status', reliable)
        self.destination_pub = node.create_publisher(String, 'unav/destination', reliable)
        self.command_pub = node.create_publisher(String, 'unav/command', reliable)
        self.poses: List[Any] = []
        self.raw: List[Any] = []
        self.statuses: List[Dict[str, Any]] = []
        self.spoken: List[Dict[str, Any]] = []
        self.routes: List[Any] = []
        node.create_subscription(PoseWithCovarianceStamped, 'trial/pose', self._add(self.poses),
                                 reliable)
        node.create_subscription(PoseWithCovarianceStamped, 'unav/fix', self._add(self.raw),
                                 reliable)
        node.create_subscription(String, 'trial/status', self._on_status, reliable)
        node.create_subscription(String, 'unav/spoken', self._on_spoken, reliable)
        node.create_subscription(PoseArray, 'unav/route', self._add(self.routes), latched)
        self._Clock, self._String = Clock, String

    def _add(self, target: List[Any]):
        def add(msg) -> None:
            with self.lock:
                target.append(msg)
        return add

    def _on_status(self, msg) -> None:
        try:
            status = json.loads(msg.data)
        except ValueError:
            return
        with self.lock:
            self.statuses.append(status)

    def _on_spoken(self, msg) -> None:
        try:
            spoken = json.loads(msg.data)
        except ValueError:
            LOG.warning('unparsable unav/spoken: %r', msg.data[:200])
            return
        with self.lock:
            self.spoken.append(spoken)

    def take(self, name: str) -> List[Any]:
        """Return and clear what arrived on one of the lists."""
        with self.lock:
            items = list(getattr(self, name))
            getattr(self, name).clear()
        return items

    def publish_clock(self, t_s: float) -> None:
        """Publish simulated time ``t_s``."""
        self.clock_pub.publish(self._Clock(clock=_stamp_msg(t_s)))

    def say(self, publisher, text: str) -> None:
        """Publish a String."""
        publisher.publish(self._String(data=text))

    def close(self) -> None:
        """Shut the trial's node down."""
        self.client.close()


def _stamp_msg(t_s: float):
    """Return seconds as a ``builtin_interfaces/Time``."""
    from unav_ros.ros.messages import ns_to_stamp
    return ns_to_stamp(int(round(t_s * 1e9)))


def _stamp_s(stamp) -> float:
    return stamp_to_ns(stamp) * 1e-9


def _floor_pose(msg) -> tuple:
    """Return a PoseWithCovarianceStamped as (stamp s, x m, y m, heading, sigma m, deg)."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    cov = msg.pose.covariance
    return (_stamp_s(msg.header.stamp), p.x, p.y,
            yaw_to_heading(quaternion_to_yaw(q.x, q.y, q.z, q.w)),
            math.sqrt(max(cov[0], cov[7], 0.0)), math.degrees(math.sqrt(max(cov[35], 0.0))))


class TrialRun:
    """A trial in progress: the world, the traveller, the judge and the graph."""

    def __init__(self, site, map_dir: Path, spec: TrialSpec, settings: TrialSettings,
                 out_dir: Path, domain_id: int, params_file: Path) -> None:
        from unav_ros.navigation.map_planner import load_map_planner
        self.site, self.spec, self.settings = site, spec, settings
        self.map_dir, self.out_dir = Path(map_dir), Path(out_dir)
        self.domain_id, self.params_file = domain_id, params_file
        self.frame = site.frame
        self.map = load_map_planner(map_dir)
        dest = site.destination(spec.destination)
        self.judge = Judge(self.map.planner, spec.destination, [dest['x_px'], dest['y_px']],
                           settings.judge)
        full = site.walls_z_m[:, 0] <= 0.0
        rng = np.random.default_rng([spec.seed, spec.index, 5])
        self.traveller = Traveller(site.walls_m[full], spec.start_x_m, spec.start_y_m,
                                   spec.start_heading_deg, settings.traveller, rng,
                                   Deviation(spec.deviation, spec.deviation_turn)
                                   if spec.deviation else None)
        self.camera_rng = np.random.default_rng([spec.seed, spec.index, 11])
        self.t = 0.0
        self.utterances: List[Utterance] = []
        self.heard_queue: List[tuple] = []  # (end_s, Heard, Utterance)
        self.fixes: List[List[float]] = []
        self.raw_fixes: List[List[float]] = []   # frame stamp, x_m, y_m, heading, sigma m
        self.answers: List[Dict[str, Any]] = []  # per frame: what the localizer's status said
        self.routes: List[tuple] = []   # (t, points px or None)
        self.first_fix_s: Optional[float] = None
        self.arrived_s: Optional[float] = None
        self.frames = self.localized = 0
        self.node_ms: List[float] = []
        self.unknown: List[str] = []
        self._last_moved_s, self._last_xy = 0.0, (self.traveller.x_m, self.traveller.y_m)

    # --- the world -------------------------------------------------------------------

    def true_pose(self) -> TruePose:
        """Return the traveller's true pose in floor-plan pixels."""
        x, y = self.frame.m_to_px([self.traveller.x_m, self.traveller.y_m])
        return TruePose(float(x), float(y), self.traveller.heading_deg)

    def render(self) -> np.ndarray:
        """Render the camera frame at the traveller's true pose now."""
        from unav_ros.sim.photometric import degrade
        p = self.true_pose()
        rng = self.camera_rng
        pitch = float(rng.normal(0.0, 1.5))
        bob = 0.01 * math.sin(2 * math.pi * 1.8 * self.t)
        image = self.site.render_perspective(p.x_px, p.y_px, p.heading_deg, self.spec.fov_deg,
                                             640, 360, self.spec.camera_height_m + bob, pitch)
        return degrade(image, rng, float(rng.uniform(0.85, 1.15)), float(rng.uniform(1, 3)))

    # --- the loop --------------------------------------------------------------------

    def run(self) -> TrialResult:
        """Start the nodes, walk the trial, stop the nodes; return the result."""
        from unav_ros.node_runner import start_node
        from unav_ros.ros.image_msgs import bgr8_to_msg

        cfg = self.settings
        limit = cfg.time_limit_s or time_limit_s(self.spec, cfg.traveller.pace_mps)
        logs = self.out_dir / 'logs'
        common = {'params_file': str(self.params_file)}
        wav = self.out_dir / 'wav'
        graph = _Graph(self.domain_id)
        end = 'crashed'
        try:
            graph.publish_clock(0.0)
            with start_node('speech_node', self.domain_id, logs, **common,
                            params={'audio_device': f'file:{wav}', 'use_sim_time': True}) \
                    as speech, \
                    start_node('planner_node', self.domain_id, logs, **common,
                               params={'map_dir': str(self.map_dir), 'use_sim_time': True}) \
                    as planner, \
                    start_node('localizer_node', self.domain_id, logs, **common,
                               params={'map_dir': str(self.map_dir), 'use_sim_time': True,
                                       'max_rate': 0.0},
                               remaps={'unav/pose': 'trial/pose',
                                       'unav/status': 'trial/status'}) as localizer:
                self.nodes = (speech, planner, localizer)
                self._wait_ready(graph, localizer)
                graph.say(graph.destination_pub, self.spec.destination)
                end = self._loop(graph, limit, bgr8_to_msg)
        finally:
            graph.close()
        return self._result(end)

    def _wait_ready(self, graph: _Graph, localizer) -> None:
        cfg = self.settings
        node = graph.client.node
        deadline = time.monotonic() + cfg.startup_timeout_s
        while time.monotonic() < deadline:
            graph.publish_clock(0.0)
            dead = [n for n in self.nodes if n.returncode is not None]
            if dead:
                raise RuntimeError(f'{dead[0].exe} exited at start-up: '
                                   f'{dead[0].output()[-1500:]}')
            if (graph.destination_pub.get_subscription_count() > 0 and
                    graph.image_pub.get_subscription_count() > 0 and
                    node.count_publishers('unav/spoken') > 0 and
                    'loaded in' in localizer.output()):
                return
            time.sleep(0.1)
        raise RuntimeError(f'the nodes were not up after {cfg.startup_timeout_s:.0f} s')

    def _loop(self, graph: _Graph, limit: float, bgr8_to_msg) -> str:
        cfg = self.settings
        next_frame = 0.0
        held: List[tuple] = []   # (release_s, kind, message)
        while True:
            step_started = time.monotonic()
            if any(n.returncode is not None for n in self.nodes):
                return 'crashed'
            if self.t >= next_frame:
                stamp_s = self.t
                msg = bgr8_to_msg(self.render(), _stamp_msg(stamp_s), 'camera')
                graph.image_pub.publish(msg)
                self.frames += 1
                status = self._await_status(graph, stamp_s)
                self._record_answer(stamp_s, status)
                for fix in graph.take('raw'):
                    self._record_raw(*_floor_pose(fix)[:5])
                for pose in graph.take('poses'):
                    held.append((_stamp_s(pose.header.stamp) + cfg.latency_s, 'pose', pose))
                if status is not None:
                    held.append((stamp_s + cfg.latency_s, 'status', status))
                next_frame = stamp_s + cfg.localization_period_s
            for status in graph.take('statuses'):   # the camera watchdog's, unstamped
                held.append((self.t, 'status', status))
            held.sort(key=lambda h: h[0])
            while held and held[0][0] <= self.t + 1e-9:
                _, kind, item = held.pop(0)
                if kind == 'pose':
                    self._release_pose(graph, item)
                else:
                    graph.say(graph.status_pub, json.dumps(item))
            self._listen(graph)
            if self.traveller.mode == DONE:
                return 'failed' if self.traveller.failed else 'arrived'
            if self.traveller.wants_to_ask(self.t, listening=bool(self.heard_queue)):
                graph.say(graph.command_pub, json.dumps({'command': 'next'}))
            end = self._advance(limit)
            if end is not None:
                return end
            graph.publish_clock(self.t)
            spare = cfg.dt_s / cfg.speed - (time.monotonic() - step_started)
            if spare > 0:
                time.sleep(spare)

    def _advance(self, limit: float) -> Optional[str]:
        """Move the traveller for one step, then the clock; return how the trial ended, if."""
        cfg = self.settings
        self.traveller.step(cfg.dt_s, self.t)
        xy = (self.traveller.x_m, self.traveller.y_m)
        if math.dist(xy, self._last_xy) > 0.05 or self.traveller.mode == WALK:
            self._last_moved_s, self._last_xy = self.t, xy
        if self.t - self._last_moved_s > cfg.stuck_s:
            return 'stuck'
        if self.t >= limit and not self._hearing_arrival(limit):
            return 'timeout'
        self.t = round(self.t + cfg.dt_s, 6)
        return None

    def _hearing_arrival(self, limit: float) -> bool:
        """
        Tell whether "You have arrived", begun before ``limit``, is still being spoken.

        The traveller acts on a sentence when it ends; an arrival said in time is heard
        to its end (a node trial's arrival, said 0.65 m from the door 4 s before the
        limit, ended 0.4 s after it and was counted a timeout).
        """
        last = self.utterances[-1] if self.utterances else None
        return (last is not None and last.kind == 'arrived' and last.start_s < limit
                and self.t < last.end_s + 1.0)

    def _await_status(self, graph: _Graph, stamp_s: float) -> Optional[Dict[str, Any]]:
        """Wait (real time; the simulated clock stands) for the localizer's answer."""
        timeout = self.settings.frame_timeout_s
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for status in graph.take('statuses'):
                if status.get('stamp') is not None and abs(status['stamp'] - stamp_s) < 1e-3:
                    if status.get('latency_ms') is not None:
                        self.node_ms.append(float(status['latency_ms']))
                    time.sleep(0.02)   # its pose, published just before, may be in flight
                    return status
            if any(n.returncode is not None for n in self.nodes):
                return None
            time.sleep(0.002)
        LOG.warning('no localizer answer for the frame at %.2f s within %.0f s', stamp_s,
                    timeout)
        return None

    def _release_pose(self, graph: _Graph, pose) -> None:
        graph.pose_pub.publish(pose)
        self._record_pose(*_floor_pose(pose))

    def _record_raw(self, stamp_s: float, x_m: float, y_m: float, heading_deg: float,
                    sigma_m: float) -> None:
        """Record a raw per-frame fix (``unav/fix``), before the tracker judged it."""
        self.raw_fixes.append([round(stamp_s, 3), round(x_m, 3), round(y_m, 3),
                               round(heading_deg, 1), round(sigma_m, 3)])

    def _record_answer(self, stamp_s: float, status: Optional[Dict[str, Any]]) -> None:
        """
        Record what the localizer said of the frame at ``stamp_s`` (None: no answer).

        ``ok``, PnP ``inliers``, ``source`` (pnp / weighted), ``guided`` ('' without a
        prior, 'guided', or 'fallback: why') and the tracker's ``event``: what tells a
        wrong fix's cause afterwards without localizing the trial again.
        """
        status = status or {}
        track = status.get('track') or {}
        self.answers.append({'stamp': round(stamp_s, 3), 'ok': bool(status.get('ok')),
                             'inliers': status.get('num_inliers'),
                             'source': status.get('position_source'),
                             'guided': status.get('guided'), 'event': track.get('event'),
                             'reason': status.get('reason') or None})

    def _record_pose(self, stamp_s: float, x_m: float, y_m: float, heading_deg: float,
                     sigma_m: float, sigma_deg: float) -> None:
        """Record a pose released to the planner now (``fixes`` of the result)."""
        self.fixes.append([round(self.t, 3), round(stamp_s, 3), round(x_m, 3), round(y_m, 3),
                           round(heading_deg, 1), round(sigma_m, 3), round(sigma_deg, 1)])
        self.localized += 1
        if self.first_fix_s is None:
            self.first_fix_s = self.t

    def _listen(self, graph: _Graph) -> None:
        """Judge what started to be spoken; let the traveller act on what ended."""
        for msg in graph.take('routes'):
            pts = None
            if msg.poses:
                pts = self.frame.m_to_px([[p.position.x, p.position.y] for p in msg.poses])
            self.routes.append((self.t, pts))
        self._hear(graph.take('spoken'))

    def _hear(self, spoken_items: List[Dict[str, Any]]) -> None:
        """Judge ``unav/spoken`` items as they start; pass the ended ones to the traveller."""
        for spoken in spoken_items:
            start = float(spoken.get('stamp', self.t))
            end = start + float(spoken.get('duration_s', 0.0))
            text = str(spoken.get('text', ''))
            try:
                heard = parse(text)
            except UnknownSentence:
                self.unknown.append(text)
                LOG.error('the traveller does not understand %r', text)
                continue
            utterance = Utterance(round(start, 3), round(end, 3), text, heard.kind,
                                  round(self.traveller.x_m, 3), round(self.traveller.y_m, 3),
                                  False, False, '')
            self.utterances.append(utterance)
            if heard.kind != 'look_ahead':
                self._judge(utterance, heard, start)
            self.heard_queue.append((end, heard, utterance))
            self.traveller.notice_speech(self.t)
        self.heard_queue.sort(key=lambda h: h[0])
        while self.heard_queue and self.heard_queue[0][0] <= self.t + 1e-9:
            end, heard, utterance = self.heard_queue.pop(0)
            if heard.kind == 'look_ahead':
                # 'in 10 feet' counts from where the traveller hears the sentence end (as
                # the traveller acts on it): judged from the true pose there
                self._judge(utterance, heard, utterance.start_s)
            if heard.kind == 'arrived' and self.arrived_s is None:
                self.arrived_s = end
            self.traveller.hear(heard, self.t)

    def _judge(self, utterance: Utterance, heard, start: float) -> None:
        """Fill ``utterance``'s verdict: ``heard`` against the true pose now."""
        previous = route_before(self.routes, start) if heard.kind in REPLAN_KINDS else None
        verdict = self.judge.judge(heard, self.true_pose(), previous,
                                   route_at(self.routes, start))
        utterance.judged, utterance.wrong = verdict.judged, verdict.wrong
        utterance.reason = verdict.reason

    # --- the result ------------------------------------------------------------------

    def _result(self, end: str) -> TrialResult:
        tr = self.traveller
        dest = self.site.destination(self.spec.destination)
        final = math.dist((tr.x_m, tr.y_m), (dest['x_m'], dest['y_m']))
        path_px = [(t, *self.frame.m_to_px([x, y]), h) for t, x, y, h in tr.path]
        replans = [u.start_s for u in self.utterances if u.kind in REPLAN_KINDS]
        dev = tr.deviation
        episodes = true_episodes(path_px, self.routes, replans, self.map.planner.meters_per_pixel,
                                 self.settings.judge,
                                 dev.started_s if dev is not None else None)
        scripted = [e for e in episodes if e.scripted]
        judged = [u for u in self.utterances if u.judged]
        wrong = [u for u in judged if u.wrong]
        arrived_heard = any(u.kind == 'arrived' for u in self.utterances)
        success = end == 'arrived' and final <= self.settings.judge.arrival_m
        metrics = {
            'trial': self.spec.name, 'destination': self.spec.destination,
            'deviation': self.spec.deviation or '', 'end': end, 'success': success,
            'final_distance_m': round(final, 2), 'route_m': self.spec.route_m,
            'walked_m': round(tr.walked_m, 2),
            'path_efficiency': round(tr.walked_m / self.spec.route_m, 3)
            if self.spec.route_m > 0 else None,
            'time_s': round(self.t, 2),
            'time_to_first_fix_s': self.first_fix_s,
            'time_to_arrival_s': self.arrived_s if success else None,
            'prompts': len(self.utterances), 'judged_prompts': len(judged),
            'wrong_prompts': len(wrong), 'unknown_sentences': len(self.unknown),
            'replans': len(replans),
            'episodes': len(episodes), 'missed': sum(e.detected_s is None for e in episodes),
            'scripted_episodes': len(scripted),
            'scripted_detected': sum(e.detected_s is not None for e in scripted),
            'deviation_started_s': dev.started_s if dev is not None else None,
            'collisions': sum(c.caused_by_prompt and not c.deviating for c in tr.collisions),
            'collisions_human': sum(not c.caused_by_prompt and not c.deviating
                                    for c in tr.collisions),
            'collisions_deviating': sum(c.deviating for c in tr.collisions),
            'longest_silence_s': round(longest_silence_s(
                tr.path, [(u.start_s, u.end_s) for u in self.utterances]), 2),
            'frames': self.frames, 'fixes': self.localized,
            'node_ms_median': round(float(np.median(self.node_ms)), 1) if self.node_ms else None,
            'arrived_heard': arrived_heard,
        }
        return TrialResult(
            self.spec, end, metrics, self.utterances,
            [[round(t, 2), round(x, 3), round(y, 3), round(h, 1)] for t, x, y, h in tr.path],
            self.fixes,
            [[[round(float(v), 1) for v in p] for p in pts] if pts is not None else []
             for _, pts in self.routes],
            [asdict(c) for c in tr.collisions], [asdict(e) for e in episodes],
            raw_fixes=self.raw_fixes, answers=self.answers)


def run_trial(site, map_dir: Path, spec: TrialSpec, out_dir: Path, domain_id: int,
              settings: Optional[TrialSettings] = None,
              params_file: Optional[Path] = None) -> TrialResult:
    """Run one trial (see the module docstring); write ``trial.json`` into ``out_dir``."""
    from ament_index_python.packages import get_package_share_directory
    if params_file is None:
        params_file = Path(get_package_share_directory('unav_ros')) / 'config' / 'backpack.yaml'
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for old in list((out_dir / 'wav').glob('[0-9][0-9][0-9][0-9].*')):
        old.unlink()   # a rerun into the same folder: its utterances start from 0001 again
    run = TrialRun(site, map_dir, spec, settings or TrialSettings(), out_dir, domain_id,
                   Path(params_file))
    result = run.run()
    result.files['wav'] = str(out_dir / 'wav')
    result.files['logs'] = str(out_dir / 'logs')
    from unav_ros.fileio import atomic_write_bytes
    atomic_write_bytes(out_dir / 'trial.json', json.dumps(result.to_dict(), indent=1).encode())
    return result
