"""
A closed-loop trial in one process, with a localizer model: guidance developed in seconds.

The same traveller, judge, metrics and picture as :mod:`unav_ros.trials.runner`, the
same guidance (:class:`~unav_ros.navigation.guidance.Guidance`), tracker
(:class:`~unav_ros.tracking.Tracker`), speech queue
(:class:`~unav_ros.speech.prompt_queue.PromptQueue`) and espeak-ng durations, with
the parameters of ``config/backpack.yaml``, wired as the nodes wire them; but each
frame's localization is drawn from :class:`~unav_ros.trials.localizer_model.LocalizerModel`
instead of rendering the frame and localizing it. A trial takes seconds instead of
minutes, so guidance can be tried over many draws; the figures that count still come
from the real nodes (``unav trial`` without ``--localizer model``).
"""

from dataclasses import fields
import math
from pathlib import Path
from typing import Any, Dict, List, Optional

import numpy as np

from unav_ros.geometry import heading_to_yaw, yaw_to_heading
from unav_ros.navigation.guidance import Guidance, GuidanceConfig, NAVIGATING
from unav_ros.speech.prompt_queue import PromptQueue
from unav_ros.tracking import make_fix, Tracker, TrackerConfig, walls_of_map
from unav_ros.trials.localizer_model import BANDS, LocalizerModel, PERFECT
from unav_ros.trials.runner import TrialResult, TrialRun, TrialSettings
from unav_ros.trials.scenario import time_limit_s, TrialSpec
from unav_ros.trials.traveller import DONE

#: What the localizer's status says when a frame does not localize.
NO_ANSWER = 'not enough matches'


def node_parameters(params_file: Path, node: str) -> Dict[str, Any]:
    """
    Return one node's ``ros__parameters`` of a ROS 2 params file (``{}`` if absent).

    The sections that reach the node in the root namespace, merged in file order as
    rclpy merges them: ``/**``, ``/**/<node>``, ``<node>`` and ``/<node>``.
    """
    import yaml
    data = yaml.safe_load(Path(params_file).read_text()) or {}
    out: Dict[str, Any] = {}
    for key, section in data.items():
        if key in ('/**', f'/**/{node}', node, f'/{node}'):
            out.update((section or {}).get('ros__parameters') or {})
    return out


def _config(cls, params: Dict[str, Any]):
    names = {f.name for f in fields(cls)}
    return cls(**{k: v for k, v in params.items() if k in names})


class _Speech:
    """speech_node's policy in process: its queue, one utterance at a time, real durations."""

    def __init__(self, params: Dict[str, Any], clock) -> None:
        from unav_ros.speech.engines import make_engine
        self.engine = make_engine(params.get('engine', 'espeak-ng'), params.get('voice', 'en-us'),
                                  int(params.get('rate_wpm', 160)), params.get('piper_model', ''))
        self.queue = PromptQueue(int(params.get('max_queue', 8)),
                                 float(params.get('min_repeat_interval', 5.0)), clock=clock)
        self.clock = clock
        self.busy_until = -math.inf
        self._durations: Dict[str, float] = {}

    def duration_s(self, text: str) -> float:
        from unav_ros.speech.output import wav_duration
        if text not in self._durations:
            self._durations[text] = wav_duration(self.engine.synthesize(text))
        return self._durations[text]

    def poll(self) -> List[Dict[str, Any]]:
        """Start the next utterance if none is being spoken; return what started."""
        now = self.clock()
        if now < self.busy_until:
            return []
        prompt = self.queue.get(timeout=0.0)
        if prompt is None:
            return []
        self.queue.mark_spoken(prompt)
        duration = self.duration_s(prompt.text)
        self.busy_until = now + duration
        return [{'text': prompt.text, 'urgent': prompt.urgent, 'duration_s': duration,
                 'stamp': now}]


class ModelTrialRun(TrialRun):
    """A :class:`TrialRun` whose nodes are in process and whose localizer is a model."""

    def __init__(self, site, map_dir: Path, spec: TrialSpec, settings: TrialSettings,
                 out_dir: Path, params_file: Path, perfect: bool = False) -> None:
        super().__init__(site, map_dir, spec, settings, out_dir, 0, params_file)
        from unav_ros.mapfile import load_map
        planner_params = node_parameters(params_file, 'planner_node')
        localizer_params = node_parameters(params_file, 'localizer_node')
        self.guidance = Guidance(self.map.planner, _config(GuidanceConfig, planner_params))
        self.tracking = bool(localizer_params.get('tracking', True))
        data = load_map(map_dir, with_features=False)
        walls = walls_of_map(data)
        self.tracker = Tracker(_config(TrackerConfig, localizer_params).check(), walls)
        self.speech = _Speech(node_parameters(params_file, 'speech_node'), lambda: self.t)
        full = site.walls_z_m[:, 0] <= 0.0
        self.model = LocalizerModel(site.walls_m[full],
                                    np.random.default_rng([spec.seed, spec.index, 13]),
                                    PERFECT if perfect else BANDS,
                                    sigma_yaw_deg=0.0 if perfect else 0.3,
                                    seed=spec.seed * 1000 + spec.index,
                                    places_m=_panoramas_m(data))
        self._route_said = None

    def run(self) -> TrialResult:
        """Walk the trial in process; return the result."""
        cfg = self.settings
        limit = cfg.time_limit_s or time_limit_s(self.spec, cfg.traveller.pace_mps)
        self._planner(self.guidance.set_destination(self.spec.destination, self.t))
        return self._result(self._loop_model(limit))

    def _planner(self, prompts) -> None:
        """Publish prompts and the route when it changes, as planner_node does."""
        for p in prompts:
            self.speech.queue.put(p.message)
        route = self.guidance.route if self.guidance.state == NAVIGATING else None
        if route is not self._route_said:
            self._route_said = route
            self.routes.append((self.t, np.asarray(route.points_px) if route is not None
                                else None))

    def _localize(self, stamp_s: float) -> tuple:
        """Localize the frame of now as localizer_node does: ``(pose or None, status)``."""
        tr = self.traveller
        self.frames += 1
        answer = self.model.localize(tr.x_m, tr.y_m, tr.heading_deg)
        if answer is None:
            if self.tracking:
                self.tracker.predict(stamp_s)
            return None, {'ok': False, 'tracked': False, 'reason': NO_ANSWER}
        x, y, heading, inliers = answer
        sigma = self.model.reported_sigma_m
        self._record_raw(stamp_s, x, y, heading, sigma)
        fix = make_fix(stamp_s, x, y, heading_to_yaw(heading), np.eye(2) * sigma ** 2, 'pnp',
                       inliers)
        if not self.tracking:
            return (stamp_s, x, y, heading, sigma, math.degrees(fix.sigma_yaw)), \
                {'ok': True, 'tracked': True}
        track = self.tracker.update(fix)
        pose = None
        if track.believed:
            pose = (stamp_s, track.x_m, track.y_m, yaw_to_heading(track.yaw),
                    track.sigma_m, math.degrees(track.sigma_yaw))
        return pose, {'ok': True, 'tracked': track.believed}

    def _loop_model(self, limit: float) -> str:
        cfg = self.settings
        next_frame = 0.0
        held: List[tuple] = []   # (release_s, kind, item)
        while True:
            if self.t >= next_frame:
                pose, status = self._localize(self.t)
                self._record_answer(self.t, status)
                if pose is not None:
                    held.append((self.t + cfg.latency_s, 'pose', pose))
                held.append((self.t + cfg.latency_s, 'status', status))
                next_frame = self.t + cfg.localization_period_s
            held.sort(key=lambda h: h[0])
            while held and held[0][0] <= self.t + 1e-9:
                _, kind, item = held.pop(0)
                if kind == 'pose':
                    self._give_pose(item)
                else:
                    ok = bool(item['ok']) and bool(item.get('tracked', True))
                    reason = item.get('reason', '')
                    self._planner(self.guidance.update_localization(ok, self.t, reason))
            self._hear(self.speech.poll())
            if self.traveller.mode == DONE:
                return 'failed' if self.traveller.failed else 'arrived'
            if self.traveller.wants_to_ask(self.t, listening=bool(self.heard_queue)):
                self._planner(self.guidance.next_step(self.t))
            end = self._advance(limit)
            if end is not None:
                return end

    def _give_pose(self, pose: tuple) -> None:
        stamp_s, x_m, y_m, heading, sigma_m, sigma_deg = pose
        self._record_pose(stamp_s, x_m, y_m, heading, sigma_m, sigma_deg)
        x_px, y_px = self.frame.m_to_px([x_m, y_m])
        self._planner(self.guidance.update_pose(float(x_px), float(y_px), heading, self.t,
                                                sigma_m=sigma_m))


def run_model_trial(site, map_dir: Path, spec: TrialSpec, out_dir: Path,
                    settings: Optional[TrialSettings] = None,
                    params_file: Optional[Path] = None, perfect: bool = False) -> TrialResult:
    """Run one model trial (``perfect``: fixes at the true pose); write ``trial.json``."""
    import json

    from unav_ros.fileio import atomic_write_bytes
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    run = ModelTrialRun(site, map_dir, spec, settings or TrialSettings(), out_dir,
                        Path(params_file) if params_file else default_params_file(), perfect)
    result = run.run()
    result.metrics['localizer'] = 'perfect' if perfect else 'model'
    atomic_write_bytes(out_dir / 'trial.json', json.dumps(result.to_dict(), indent=1).encode())
    return result


def default_params_file() -> Path:
    """Return the shipped ``config/backpack.yaml`` (installed share, else the source tree)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('unav_ros')) / 'config' / 'backpack.yaml'
    except (ImportError, LookupError):
        return Path(__file__).resolve().parents[2] / 'config' / 'backpack.yaml'


def _panoramas_m(map_data) -> Optional[np.ndarray]:
    """Return the map's panorama positions (M, 2, sorted) in the trial's metres, or None."""
    positions = map_data.reference_positions_px()
    if not map_data.meters_per_pixel or not positions:
        return None
    return np.unique(np.array(list(positions.values()), np.float64), axis=0) \
        * float(map_data.meters_per_pixel)
