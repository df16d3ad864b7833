"""
The judge of a trial: every spoken sentence against the traveller's TRUE pose.

A prompt is wrong when, at the moment it started to be spoken:

* its turn-and-walk step points more than ``angle_tol_deg`` (45) away from the
  true route: the route the planner would plan from the true position, any of
  whose segments starting within ``window_m`` (2 m) of it counts, so a turn said
  just before its corner is right (segments, not the merged legs guidance speaks:
  a merge that cuts through a wall must not excuse its step); the route being
  followed counts too where it is as short from the true position (within
  ``same_length`` of the true route's length, plus ``window_m``), in sight: round
  a block of rooms two ways can be equally short, and the planner's choice flips
  between them with a few centimetres of the start;
* its look-ahead names a turn that the true route does not make within
  ``window_m`` of the spoken distance (the turn's angle within ``angle_tol_deg``),
  from the true pose where the sentence ends: the distance counts from there, as
  the traveller hears it (:mod:`unav_ros.trials.runner`); the route being followed
  counts too where it is as short from the true position, as for a step;
* it says "off the route" or "wrong way" while the true pose was on the route
  being followed (within ``on_route_m``) and heading along it (within
  ``angle_tol_deg``);
* it announces arrival farther than ``arrival_m`` (2 m) from the destination;
* it is a failing sentence (unknown destination, unreachable, no route, stopped).

Missed prompts: a true off-route or wrong-way situation (the guidance thresholds
applied to the true pose and the route being followed) that no re-plan sentence
announced within ``detect_s`` (5 s) of its onset.
"""

from dataclasses import dataclass
import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

from unav_ros.geometry import heading_difference_deg, wrap_deg
from unav_ros.navigation.instructions import heading_between_deg, route_legs
from unav_ros.navigation.route import Route, RouteError, RoutePlanner
from unav_ros.trials.grammar import FAILING_KINDS, Heard, REPLAN_KINDS


@dataclass
class JudgeConfig:
    """Tolerances of the judge (metres, degrees, seconds)."""

    angle_tol_deg: float = 45.0
    window_m: float = 2.0
    on_route_m: float = 1.5
    arrival_m: float = 2.0
    detect_s: float = 5.0
    early_s: float = 2.0
    off_route_m: float = 3.0
    wrong_way_m: float = 3.0
    same_length: float = 0.1


@dataclass
class TruePose:
    """The traveller's true pose in floor-plan pixels and heading (deg)."""

    x_px: float
    y_px: float
    heading_deg: float


@dataclass
class Verdict:
    """What the judge says of one sentence: ``wrong`` with a reason, or right."""

    judged: bool
    wrong: bool = False
    reason: str = ''


def _project(points_px: np.ndarray, p: np.ndarray
             ) -> Tuple[float, float, float, np.ndarray]:
    """Return (distance along, distance from, segment heading, nearest point) of p (px)."""
    pts = np.asarray(points_px, np.float64)
    if len(pts) < 2:
        return 0.0, float(np.linalg.norm(p - pts[0])), math.nan, pts[0]
    a, ab = pts[:-1], np.diff(pts, axis=0)
    lengths = np.linalg.norm(ab, axis=1)
    t = np.clip(np.einsum('ij,ij->i', p - a, ab) / np.maximum(lengths ** 2, 1e-18), 0.0, 1.0)
    d = np.linalg.norm(a + t[:, None] * ab - p, axis=1)
    i = int(np.argmin(d))
    along = float(np.sum(lengths[:i]) + t[i] * lengths[i])
    return along, float(d[i]), heading_between_deg(pts[i], pts[i + 1]), a[i] + t[i] * ab[i]


class Judge:
    """Judges sentences with the map's planner and the true destination."""

    def __init__(self, planner: RoutePlanner, destination: str, destination_px: Sequence[float],
                 config: Optional[JudgeConfig] = None, merge_deg: float = 15.0,
                 simplify_m: float = 0.5, min_leg_m: float = 3.0) -> None:
        """Judge routes to ``destination`` (true position ``destination_px``)."""
        self.planner = planner
        self.destination = destination
        self.destination_px = np.asarray(destination_px, np.float64)
        self.config = config or JudgeConfig()
        self.mpp = planner.meters_per_pixel
        self._legs_args = (merge_deg, simplify_m, min_leg_m)

    def true_route(self, pose: TruePose):
        """Return the route the planner plans from the true position (``None`` if none)."""
        try:
            return self.planner.plan([pose.x_px, pose.y_px], self.destination)
        except RouteError:
            return None

    def _legs(self, route) -> list:
        """Return a route's legs, merged as guidance merges them."""
        return route_legs(route, *self._legs_args, is_clear=self.planner.is_clear)

    def distance_to_destination_m(self, pose: TruePose) -> float:
        """Straight-line distance from the true pose to the true destination."""
        return float(np.linalg.norm(np.array([pose.x_px, pose.y_px]) - self.destination_px)) \
            * self.mpp

    def judge(self, heard: Heard, pose: TruePose,
              previous_route_px: Optional[np.ndarray] = None,
              followed_route_px: Optional[np.ndarray] = None) -> Verdict:
        """
        Judge one sentence spoken while the traveller stood at ``pose``.

        ``previous_route_px``: the route being followed when a re-plan was said;
        ``followed_route_px``: the route being followed when a step was said.
        """
        cfg = self.config
        if heard.kind in FAILING_KINDS:
            return Verdict(True, True, f'{heard.kind} said during a trial')
        if heard.kind == 'arrived':
            d = self.distance_to_destination_m(pose)
            return Verdict(True, d > cfg.arrival_m,
                           f'arrival announced {d:.1f} m from the destination'
                           if d > cfg.arrival_m else '')
        if heard.kind in REPLAN_KINDS and previous_route_px is not None and \
                len(previous_route_px) >= 2:
            here = np.array([pose.x_px, pose.y_px])
            _, off_px, seg_heading, nearest = _project(previous_route_px, here)
            along = heading_difference_deg(pose.heading_deg, seg_heading)
            # on the route: near it, heading along it, and with no wall between (a
            # traveller who walked past the door the route goes through is off it)
            if off_px * self.mpp <= cfg.on_route_m and along <= cfg.angle_tol_deg and \
                    self.planner.is_clear(here, nearest):
                return Verdict(True, True, f'{heard.kind} said {off_px * self.mpp:.1f} m from '
                               f'the route, heading {along:.0f} deg from it')
        if heard.has_step:
            return self._judge_step(heard, pose, followed_route_px)
        if heard.kind == 'look_ahead':
            return self._judge_look_ahead(heard, pose, followed_route_px)
        return Verdict(False)

    def _judge_step(self, heard: Heard, pose: TruePose,
                    followed_px: Optional[np.ndarray] = None) -> Verdict:
        cfg = self.config
        if self.distance_to_destination_m(pose) <= cfg.arrival_m:
            return Verdict(True)   # at the destination any short step is harmless
        route = self.true_route(pose)
        if route is None or len(route.points_px) < 2:
            return Verdict(False)
        # the route's own segments, not merged legs: a merge must not excuse a wrong step
        pts, cum = route.points_px, route.cumulative_m
        headings = [heading_between_deg(a, b) for a, b, start in zip(pts[:-1], pts[1:], cum)
                    if start <= cfg.window_m and np.any(a != b)]
        said = pose.heading_deg + heard.turn_deg
        best = min(heading_difference_deg(said, h) for h in headings)
        if best > cfg.angle_tol_deg and followed_px is not None:
            best = min(best, self._followed_off_deg(said, pose, followed_px, route.length_m))
        if best <= cfg.angle_tol_deg:
            return Verdict(True)
        return Verdict(True, True, f'step points {best:.0f} deg off the true route '
                       f'(true route at {headings[0]:.0f} deg, said {said % 360:.0f})')

    def _followed_off_deg(self, said: float, pose: TruePose, followed_px: np.ndarray,
                          true_length_m: float) -> float:
        """How far the step points from the followed route, if that is as short (else inf)."""
        cfg = self.config
        pts = np.asarray(followed_px, np.float64).reshape(-1, 2)
        here = np.array([pose.x_px, pose.y_px])
        near = self._followed_from(here, pts, true_length_m)
        if near is None:
            return math.inf
        along_px, off_px, nearest = near
        ends = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        headings = [heading_between_deg(here, nearest)] if off_px > 1e-6 else []
        headings += [heading_between_deg(a, b) for a, b, s0, s1 in
                     zip(pts[:-1], pts[1:], ends[:-1], ends[1:])
                     if s1 > along_px and s0 <= along_px + cfg.window_m / self.mpp
                     and np.any(a != b)]
        return min((heading_difference_deg(said, h) for h in headings), default=math.inf)

    def _judge_look_ahead(self, heard: Heard, pose: TruePose,
                          followed_px: Optional[np.ndarray] = None) -> Verdict:
        cfg = self.config
        route = self.true_route(pose)
        legs = None if route is None else self._legs(route)
        if not legs:
            return Verdict(False)
        best = _turn_off_deg(legs, 0.0, heard, cfg.window_m)
        if best > cfg.angle_tol_deg and followed_px is not None:
            # as for a step: the route being followed counts where it is as short from the
            # true position (the two ways through a door's waypoints, or round a block)
            best = min(best, self._followed_turn_off_deg(heard, pose, followed_px,
                                                         route.length_m))
        if heard.turn_deg == 0.0 and not math.isfinite(best):
            return Verdict(True)   # 'continue straight' where the route does not turn
        if best <= cfg.angle_tol_deg:
            return Verdict(True)
        return Verdict(True, True, 'no such turn on the true route near '
                       f'{heard.ahead_m:.1f} m' if not math.isfinite(best) else
                       f'the true turn there is {best:.0f} deg off the spoken one')

    def _followed_turn_off_deg(self, heard: Heard, pose: TruePose, followed_px: np.ndarray,
                               true_length_m: float) -> float:
        """How far the look-ahead's turn is from the followed route's, if that is as short."""
        here = np.array([pose.x_px, pose.y_px])
        pts = np.asarray(followed_px, np.float64).reshape(-1, 2)
        near = self._followed_from(here, pts, true_length_m)
        if near is None:
            return math.inf
        legs = self._legs(Route(None, pts, (None,) * len(pts), self.mpp))
        return _turn_off_deg(legs, near[0] * self.mpp, heard, self.config.window_m)

    def _followed_from(self, here: np.ndarray, pts: np.ndarray, true_length_m: float
                       ) -> Optional[Tuple[float, float, np.ndarray]]:
        """
        Return where ``here`` projects onto the followed route: (along px, off px, point).

        None when the followed route is no route, is longer from ``here`` than the true one
        (by more than ``same_length``, plus ``window_m``), or is out of sight.
        """
        cfg = self.config
        if len(pts) < 2:
            return None
        along_px, off_px, _, nearest = _project(pts, here)
        total_px = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        left_m = (off_px + total_px - along_px) * self.mpp
        if left_m > true_length_m * (1.0 + cfg.same_length) + cfg.window_m or \
                not self.planner.is_clear(here, nearest):
            return None
        return along_px, off_px, nearest


def _turn_off_deg(legs, along_m: float, heard: Heard, window_m: float) -> float:
    """Smallest difference (deg) between the spoken turn and a turn of ``legs`` near it."""
    best = math.inf
    for prev, leg in zip(legs[:-1], legs[1:]):
        if abs(leg.start_m - along_m - heard.ahead_m) <= window_m:
            turn = wrap_deg(leg.heading_deg - prev.heading_deg)
            best = min(best, abs(wrap_deg(turn - heard.turn_deg)))
    return best


@dataclass
class Episode:
    """A true off-route / wrong-way situation and whether a re-plan announced it in time."""

    start_s: float
    kind: str
    detected_s: Optional[float] = None
    scripted: bool = False

    @property
    def delay_s(self) -> Optional[float]:
        """Seconds from onset to the announcing re-plan sentence."""
        return None if self.detected_s is None else self.detected_s - self.start_s


def route_at(routes: Sequence[Tuple[float, Optional[np.ndarray]]],
             t: float) -> Optional[np.ndarray]:
    """Return the route being followed at ``t`` (the latest published at or before it)."""
    changes = [r for ts, r in routes if ts <= t + 1e-9]
    return changes[-1] if changes else None


def route_before(routes: Sequence[Tuple[float, Optional[np.ndarray]]],
                 t: float) -> Optional[np.ndarray]:
    """
    Return the route followed before the latest route change at or before ``t``.

    ``routes``: (time, route points px or None) as the planner published them; a re-plan
    sentence is judged against the route it replaced.
    """
    changes = [r for ts, r in routes if ts <= t + 1e-9]
    return changes[-2] if len(changes) >= 2 else None


def true_episodes(path: Sequence[Tuple[float, float, float, float]],
                  routes: Sequence[Tuple[float, Optional[np.ndarray]]],
                  replans_s: Sequence[float], mpp: float, config: JudgeConfig,
                  scripted_from_s: Optional[float] = None) -> List[Episode]:
    """
    Find the true off-route / wrong-way situations of a walk and match re-plans to them.

    ``path``: (t, x_px, y_px, heading) samples of the true walk; ``routes``: (t, route
    points px or None) as the planner published them; ``replans_s``: when each re-plan
    sentence started to be spoken. An episode starts when the guidance thresholds
    hold for the true pose and lasts until the route changes (one per route); it is
    detected by a re-plan sentence started between ``early_s`` before and
    ``detect_s`` after its onset. Episodes from ``scripted_from_s`` on are scripted.
    """
    episodes: List[Episode] = []
    route_i, best, open_ = -1, -math.inf, False
    for t, x, y, _ in path:
        while route_i + 1 < len(routes) and routes[route_i + 1][0] <= t:
            route_i += 1
            best, open_ = -math.inf, False   # a new route: a new situation can start
        route = routes[route_i][1] if route_i >= 0 else None
        if route is None or len(route) < 2:
            continue
        along_px, off_px, _, _ = _project(route, np.array([x, y]))
        along, off = along_px * mpp, off_px * mpp
        kind = 'off_route' if off > config.off_route_m else \
            'wrong_way' if along < best - config.wrong_way_m else None
        best = max(best, along)
        if kind is not None and not open_:
            open_ = True   # one episode per route: it lasts until the route changes
            episodes.append(Episode(t, kind, scripted=scripted_from_s is not None and
                                    t >= scripted_from_s))
    for ep in episodes:
        hits = [s for s in replans_s if ep.start_s - config.early_s <= s <=
                ep.start_s + config.detect_s]
        ep.detected_s = min(hits) if hits else None
    return episodes
