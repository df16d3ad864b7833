"""
Guidance: the state machine between localized poses and spoken prompts.

Feed it the traveller's poses (:meth:`Guidance.update_pose`), the localizer's
success or failure (:meth:`Guidance.update_localization`) and destination
requests; it returns the prompts to speak. It tracks progress along the route,
warns of turns ahead, announces each turn as a clock direction from the
traveller's own heading, announces arrival within ``arrival_radius_m``,
re-plans when the traveller strays more than ``off_route_m`` from the route or
walks back more than ``wrong_way_m`` against it, asks the traveller to turn
slowly after ``failure_streak`` localization failures in a row, and does not
repeat the same prompt within ``repeat_interval_s``. Each step's clock hour and
distance are chosen so that the step works however the traveller makes the turn
(:mod:`unav_ros.navigation.step_choice`). The poses are believed as
given: outliers, jumps and walls are the tracker's business
(:mod:`unav_ros.tracking`, in the localizer node), which publishes only a pose it
believes.
"""

from dataclasses import dataclass, replace
import logging
import math
from typing import Dict, List, Optional, Tuple

import numpy as np

from unav_ros.geometry import heading_unit_px, wrap_deg
from unav_ros.navigation import wording
from unav_ros.navigation.instructions import (arrival_sentence, heading_between_deg, Leg,
                                              relative_hour, route_legs)
from unav_ros.navigation.route import Route, RouteError, RoutePlanner
from unav_ros.navigation.step_choice import choose_step, GoalField, TurnError
from unav_ros.status import NO_CAMERA_IMAGES

LOG = logging.getLogger(__name__)
AIM_STEP_M = 0.25   # route points tried, back from a leg's end, when its end is out of sight
SAFE_MARGIN_M = 0.5   # a spoken step ends this far before the wall it points at
MIN_STEP_M = 0.5      # the shortest step said
STEP_DONE_M = 0.3     # a step is walked when the traveller is this close to its length
STILL_M = 0.1         # and has moved less than this since the previous pose
STILL_DEG = 10.0      # nor turned more than this
AGREE_DEG = 30.0      # two poses agree on the heading within this (a slow turn: 10 deg)
NEAR_DEG = 40.0       # a step's clock hour is this close to the wanted direction (or walled)
SECONDS_PER_WORD = 0.45   # a spoken sentence's length (espeak-ng at 160 wpm: 0.375) + latency
STEP_SENTENCE_S = 9 * SECONDS_PER_WORD   # "Turn left to 10 o'clock, then walk 12 feet"
MIN_WALKING_MPS = 0.2    # slower than this between two poses is standing
MAX_WALKING_MPS = 2.0
MAX_POSE_GAP_S = 2.0     # poses farther apart in time tell nothing of the walking speed
LOOK_AHEAD_SLACK_M = 1.0   # walked this far past a look-ahead's turn: say the turn


def sentence_s(text: str) -> float:
    """Return how long (s) a sentence takes to be heard, by its words."""
    return SECONDS_PER_WORD * len(text.split())


IDLE, WAITING, NAVIGATING, ARRIVED = 'idle', 'waiting', 'navigating', 'arrived'
_REPLAN_WORDING = {'off_route': wording.off_route, 'wrong_way': wording.wrong_way}


@dataclass
class GuidanceConfig:
    """Thresholds of the guidance (metres, seconds)."""

    units: str = 'feet'
    arrival_radius_m: float = 1.5
    off_route_m: float = 3.0
    wrong_way_m: float = 3.0
    look_ahead_m: float = 4.0
    turn_radius_m: float = 0.75
    repeat_interval_s: float = 10.0
    replan_interval_s: float = 3.0
    failure_streak: int = 3
    merge_deg: float = 15.0
    simplify_m: float = 0.5
    min_leg_m: float = 3.0
    start_confirmations: int = 2
    replan_confirmations: int = 2
    arrival_confirmations: int = 2
    max_position_sigma_m: float = 0.75
    start_agree_m: float = 1.0
    # how the traveller makes a spoken turn (the literature on blind travellers: about
    # 17 deg too far on average, more for slight turns); steps are chosen to work for it
    robust_steps: bool = True
    over_rotation_deg: float = 17.0
    slight_over_rotation_deg: float = 25.0
    turn_spread_deg: float = 10.0
    body_radius_m: float = 0.25
    # a step that leaves the traveller facing a wall nearer than view_clear_m costs up
    # to view_cost_m (metres of walk): the camera then sees a wall at arm's length (off
    # by default: with a perfect localizer it tripled the steps that met a wall)
    view_clear_m: float = 1.5
    view_cost_m: float = 0.0

    def check(self) -> 'GuidanceConfig':
        """Return self if every threshold is sensible; raise ValueError naming the bad one."""
        wording.check_units(self.units)
        for name in ('arrival_radius_m', 'off_route_m', 'wrong_way_m', 'turn_radius_m'):
            if not getattr(self, name) > 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
        for name in ('look_ahead_m', 'repeat_interval_s', 'replan_interval_s', 'merge_deg',
                     'max_position_sigma_m', 'simplify_m', 'min_leg_m', 'over_rotation_deg',
                     'slight_over_rotation_deg', 'turn_spread_deg', 'view_clear_m',
                     'view_cost_m'):
            if not getattr(self, name) >= 0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')
        for name in ('start_agree_m', 'body_radius_m'):
            if not getattr(self, name) > 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
        for name in ('failure_streak', 'start_confirmations', 'replan_confirmations',
                     'arrival_confirmations'):
            if getattr(self, name) < 1:
                raise ValueError(f'{name} must be >= 1, got {getattr(self, name)}')
        return self


@dataclass(frozen=True)
class _Step:
    """A step worded for the traveller: its text and the walk it says."""

    text: str
    walk_m: float
    hold: bool = False   # a turn short of its corner that cannot be walked from here


@dataclass(frozen=True)
class Prompt:
    """A sentence to speak; urgent ones interrupt (``message`` carries the '!' prefix)."""

    text: str
    urgent: bool = False
    kind: str = 'step'

    @property
    def message(self) -> str:
        """Return the text as published on ``unav/instruction``."""
        return wording.urgent(self.text) if self.urgent else self.text


class Guidance:
    """Turns poses and localization results into prompts for one traveller."""

    def __init__(self, planner: RoutePlanner, config: Optional[GuidanceConfig] = None) -> None:
        """Guide over ``planner``'s map with ``config`` (defaults if None)."""
        self.planner = planner
        self.config = (config or GuidanceConfig()).check()
        self.state = IDLE
        self.destination: Optional[str] = None
        self.route: Optional[Route] = None
        self.legs: List[Leg] = []
        self.replans = 0
        self.failures = 0
        self.position_px: Optional[np.ndarray] = None
        self.heading_deg: Optional[float] = None
        self.progress_m = 0.0
        self._best_m = 0.0
        self._leg = 0
        self._look_ahead_said: set = set()
        self._last_replan = -math.inf
        self._last_said: Dict[str, Tuple[str, float]] = {}
        self._last_step: Optional[Prompt] = None
        self.imprecise = 0   # poses in a row less precise than max_position_sigma_m
        self._routed = False  # a route to the destination was planned at least once
        self._unroutable = 0  # poses in a row, since then, with no route from them
        self._lost_said = False  # 'turn slowly' was asked since the last believed pose
        self._lost_heard_s = -math.inf   # when that sentence is likely to have been heard
        self._start_poses: List[np.ndarray] = []  # the latest poses while waiting to start
        self._astray = 0   # poses in a row off the route or walking back along it
        self._near_goal = 0   # poses in a row within the arrival radius
        self._step_along = 0.0   # progress when the last step was said
        self._step_px: Optional[np.ndarray] = None   # and where the traveller stood then
        self._walk_from: Optional[np.ndarray] = None   # where the last step was said
        self._walk_m: Optional[float] = None   # and how far it said to walk
        self._walk_start_s = math.inf   # when that sentence is likely to have been heard
        self._look_ahead_walk = False   # the last walk said was a look-ahead's
        self._held_turn = False   # and its turn, reached, is left to the traveller
        self._now = -math.inf   # the time of the latest input
        self._previous_px: Optional[np.ndarray] = None   # the pose before the latest
        self._previous_t = -math.inf   # and its time
        self._previous_heading: Optional[float] = None   # and its heading
        self._pose_t = -math.inf   # the time of the latest pose
        self._field: Optional[GoalField] = None   # the walk left to the route's end

    # --- requests ------------------------------------------------------------------------

    def reconfigure(self, config: GuidanceConfig) -> None:
        """
        Guide with ``config`` from now on (raises ValueError, keeping the old one, if bad).

        Thresholds, units and intervals take effect with the next pose or prompt; the
        options that shape a route's legs (``merge_deg``, ``simplify_m``, ``min_leg_m``,
        ``robust_steps``, the turn model) with the next route or re-plan.
        """
        self.config = replace(config).check()

    def set_destination(self, name: str, now: float) -> List[Prompt]:
        """Start guidance to ``name`` (from the last pose, or as soon as one arrives)."""
        self._now = now
        try:
            place = self.planner.place(name)
        except RouteError as exc:
            return self._say([Prompt(wording.unknown_destination(name, exc.suggestions),
                                     kind='error')], now)
        self.destination = place.name
        self.route, self.legs = None, []
        self._routed = False
        if self.position_px is None:
            self.state = WAITING
            return self._say([Prompt(wording.waiting_for_position(place.name), kind='status')],
                             now)
        return self._start(now)

    def stop(self, now: float) -> List[Prompt]:
        """Cancel guidance."""
        was_active = self.state in (WAITING, NAVIGATING)
        self.state, self.destination, self.route, self.legs = IDLE, None, None, []
        return self._say([Prompt(wording.navigation_stopped(), kind='status')], now) \
            if was_active else []

    def next_step(self, now: float) -> List[Prompt]:
        """
        Say what to do now: the current leg from the traveller's heading and what is left of it.

        Asked for explicitly (e.g. 'what is next'), so never rate-limited.
        """
        self._now = now
        if self.state == WAITING and self.destination is not None:
            return [Prompt(wording.waiting_for_position(self.destination), kind='status')]
        if self.state != NAVIGATING or not self.legs or self.heading_deg is None:
            return [Prompt(wording.no_route(), kind='status')]
        self._lost_said = False   # told what to do now: no need to say it when found
        leg = self.legs[self._leg]
        if leg.end_m - self.progress_m < self.config.turn_radius_m and \
                self._leg + 1 < len(self.legs):
            self._leg += 1   # at the end of this leg: the next one is what to do now
            self._step_along = self.progress_m
        return [self._step(self._word_step(self._leg, self.progress_m))]

    def repeat(self, now: float) -> List[Prompt]:
        """Say the last step again (never rate-limited)."""
        if self._last_step is None:
            return []
        self._last_said.pop(self._last_step.kind, None)
        return self._say([self._last_step], now)

    # --- inputs --------------------------------------------------------------------------

    def update_localization(self, ok: bool, now: float, reason: str = '') -> List[Prompt]:
        """
        Count localization failures; after ``failure_streak`` in a row, ask to turn slowly.

        A stopped camera (``reason`` :data:`NO_CAMERA_IMAGES`) is said at once, whatever the
        streak, since turning will not help.
        """
        if ok:
            self.failures = 0
            return []
        if reason == NO_CAMERA_IMAGES:
            return self._say([Prompt(wording.camera_stopped(), urgent=True, kind='camera')], now)
        self.failures += 1
        return self._lost_after(self.failures, now)

    def update_pose(self, x_px: float, y_px: float, heading_deg: float,
                    now: float, sigma_m: Optional[float] = None) -> List[Prompt]:
        """
        Take a localized pose (floor-plan pixels, heading in deg) and return prompts.

        ``sigma_m``: the pose's position standard deviation (from its covariance). A pose
        less precise than ``max_position_sigma_m`` (0: take all) is not used: in the
        closed-loop trials the localizer's weighted-average poses (sigma 1 m, no PnP)
        were 4.2 m off in the median and their headings 151 deg off at p90, while its
        PnP poses were 0.06 m off. ``failure_streak`` of them in a row are said like
        lost localization.
        """
        self._now = now
        limit = self.config.max_position_sigma_m
        if sigma_m is not None and limit > 0 and sigma_m > limit:
            self.imprecise += 1
            return self._lost_after(self.imprecise, now)
        self.imprecise = 0
        self._previous_px, self._previous_t = self.position_px, self._pose_t
        self._previous_heading = self.heading_deg
        self.position_px = np.array([x_px, y_px], dtype=np.float64)
        self._pose_t = now
        self.heading_deg = float(heading_deg)
        self.failures = 0
        if self.state == WAITING:
            if not self._start_agrees():
                return []
            return self._start(now)
        if self.state != NAVIGATING or self.route is None:
            return []
        prompts = self._follow(now)
        if self._lost_said and self.state == NAVIGATING and now < self._lost_heard_s:
            # found again before 'turn slowly' is heard: a step said now is heard after it,
            # from a heading the traveller has turned away from (model trials: 15 of 26
            # wrong steps); the step is said from a pose taken once it has been heard
            return [p for p in prompts if p.urgent]
        if self._lost_said and self.state == NAVIGATING and not prompts:
            if not self._agrees_with_previous():
                # one pose after frames that failed (a camera at a wall) is often wrong:
                # wait for the next to agree (localizer model: 15 of 144 steps said at
                # once were wrong)
                return prompts
            # found again after 'turn slowly': say what to do from the new heading now,
            # rather than leave the traveller turning until they ask
            prompts = self._say([self._step(self._word_step(self._leg, self.progress_m))],
                                now)
        self._lost_said = False
        return prompts

    # --- internals -----------------------------------------------------------------------

    def _start_agrees(self) -> bool:
        """
        Tell whether the last ``start_confirmations`` poses agree on where a route starts.

        A route's first words come from one pose; a wrong localization there sends the
        traveller the wrong way before the next pose can say otherwise. Poses agree
        when each is within ``start_agree_m`` of the newest.
        """
        need = self.config.start_confirmations
        self._start_poses = (self._start_poses + [self.position_px.copy()])[-need:]
        if len(self._start_poses) < need:
            return False
        mpp = self.planner.meters_per_pixel
        return all(float(np.linalg.norm(p - self.position_px)) * mpp <= self.config.start_agree_m
                   for p in self._start_poses)

    def _start(self, now: float, why: str = 'start') -> List[Prompt]:
        """Plan from the current position: a new route (``why='start'``) or a re-plan."""
        try:
            route = self.planner.plan(self.position_px, self.destination)
        except RouteError as exc:
            LOG.info('no route to %s: %s', self.destination, exc)
            if self._routed:
                # it was reachable from an earlier pose: this one is suspect (a wrong
                # localization outside the building or in a shut-in corner), so keep
                # the traveller on the last instruction and plan again from the next;
                # the same wrong place again and again (a look-alike seen while standing)
                # is said like lost localization, so that the traveller turns and the
                # camera sees something else (model trials whose look-alike fixes could
                # lie outside the building: two travellers stood waiting for a route
                # until the time ran out)
                self.state, self.route, self.legs = WAITING, None, []
                self._unroutable += 1
                return self._lost_after(self._unroutable, now)
            if exc.reason == 'unreachable':
                self.state = IDLE
            else:
                self.state = WAITING   # e.g. a pose inside a wall: retry with the next pose
            return self._say([Prompt(wording.unreachable(self.destination), urgent=True,
                                     kind='error')], now)
        self.route = route
        self._unroutable = 0
        self._field = None
        if self.config.robust_steps:
            field = GoalField(self.planner.index.segments, route.points_px,
                              self.planner.meters_per_pixel, self.config.body_radius_m)
            self._field = field if field.ok else None
        self._routed = True
        self._start_poses = []
        self.legs = route_legs(route, self.config.merge_deg, self.config.simplify_m,
                               self.config.min_leg_m, self.planner.is_clear)
        self.progress_m = self._best_m = 0.0
        self._astray = self._near_goal = 0
        self._leg = 0
        self._look_ahead_said = set()
        self.state = NAVIGATING
        if not self.legs or self._remaining_m() <= self.config.arrival_radius_m:
            return self._arrive(now)
        first = self._word_step(0, 0.0)
        if len(self.legs) > 1 and self.legs[0].length_m < 2.0 * self.config.turn_radius_m and \
                self.planner.is_clear(self.position_px, self.legs[1].end_px):
            # a first leg of a step or two would be followed at once by the next turn,
            # said from a heading the traveller no longer has: go for the next leg's end
            self._leg = 1
            first = self._word_step(1, self.legs[1].start_m)
        self._step_along = 0.0
        if why == 'start':
            # urgent, like a re-plan: the answer to the traveller's choice must not be
            # replaced in the speech queue by the next step before it is spoken
            text = wording.route_start(route.place.name, route.length_m, first.text,
                                       self.config.units)
            return self._say([self._step(first, Prompt(text, urgent=True))], now)
        return self._say([self._step(first, Prompt(_REPLAN_WORDING[why](first.text),
                                                   urgent=True, kind='replan'))], now)

    def _follow(self, now: float) -> List[Prompt]:
        cfg = self.config
        along, cross = self._project(self.position_px)
        self.progress_m = along
        end = self.route.points_px[-1]
        if self._remaining_direct_m() <= cfg.arrival_radius_m and \
                self.planner.is_clear(self.position_px, end):
            # arrival is final (the traveller stops): one wrong pose must not say it (model
            # trials: 'You have arrived' said 11.9 m from the door on one look-alike fix)
            self._near_goal += 1
            return self._arrive(now) if self._near_goal >= cfg.arrival_confirmations else []
        self._near_goal = 0
        why = 'off_route' if cross > cfg.off_route_m or not self._route_in_sight(along) else \
            'wrong_way' if along < self._best_m - cfg.wrong_way_m else None
        self._astray = self._astray + 1 if why else 0
        # one wrong localization must not re-plan: the next pose has to agree
        if why and self._astray >= cfg.replan_confirmations and \
                now - self._last_replan >= cfg.replan_interval_s:
            return self._replan(now, why)
        if why:
            return []
        self._best_m = max(self._best_m, along)
        prompts = self._turn_prompts(along)
        if not prompts and self._held_turn and self._walked_past_look_ahead():
            prompts = [self._step(self._word_step(self._leg, along))]
        if not prompts and self._step_walked():
            prompts = [self._step(self._word_step(self._leg, along))]
        return self._say(prompts, now)

    def _turn_prompts(self, along: float) -> List[Prompt]:
        """Announce the turn onto the leg the traveller reached, or warn of the next one."""
        cfg = self.config
        reached = self._leg
        while reached + 1 < len(self.legs) and \
                along >= self.legs[reached + 1].start_m - cfg.turn_radius_m:
            reached += 1
        if reached > self._leg and (self._now < self._walk_start_s or self._walked_since_step_m(
                along) < 0.5 * min(1.0, self.legs[self._leg].length_m)):
            # not walked since the last step was said, or that step is still being spoken
            # (or turned): a new direction now would be said from a heading about to change,
            # and made on top of the last one (closed-loop trials, perfect localizer: at a
            # door the projection onto the route jumped 0.5 m while the traveller stood, and
            # a second 'turn left to 10 o'clock' said as the first ended turned it 150 deg)
            return []
        if reached > self._leg and self._look_ahead_walk:
            # told 'in 10 feet, turn left', the traveller makes that turn itself: a turn
            # said now, from the heading before it, was made on top of it (a closed-loop
            # traveller walked back the way it came); the step comes once it stands, or
            # once it walks on more than LOOK_AHEAD_SLACK_M past where it was to turn
            self._step_along, self._step_px = along, self.position_px.copy()
            self._leg = reached
            self._held_turn = True
            return []
        if reached > self._leg:
            step = self._word_step(reached, along)
            if step.hold:
                # the turn cannot be walked from here, short of its corner: say it there
                return []
            self._step_along = along
            self._leg = reached
            return [self._step(step)]
        k = self._leg + 1
        if k >= len(self.legs) or k in self._look_ahead_said or self._held_turn or \
                self._now < self._walk_start_s or \
                self.legs[k - 1].length_m <= cfg.look_ahead_m + cfg.turn_radius_m:
            # (a held turn: the last look-ahead's turn is not made yet; the next look-ahead,
            # said at its corner, replaced it and the traveller walked on past it; and not
            # while the last step is still being said: heard right after it, the
            # look-ahead's walk replaced the step's)
            return []
        hour = relative_hour(self.legs[k - 1].heading_deg, self.legs[k].heading_deg)
        # 'In 10 feet' counts from where the sentence ends: a traveller walking on while it
        # is spoken (2 s, 2 m) turned that much past the corner (closed-loop trials, perfect
        # localizer: past the door the route turns into, or into the corridor's end wall)
        spoken_s = sentence_s(wording.look_ahead(cfg.look_ahead_m, hour, cfg.units))
        left_m = self.legs[k].start_m - along - self._ahead_when_heard(spoken_s)
        if left_m > cfg.look_ahead_m:
            return []
        self._look_ahead_said.add(k)
        if left_m < cfg.turn_radius_m:
            return []   # at the corner by the time it is heard: the turn itself is said there
        prompt = Prompt(wording.look_ahead(left_m, hour, cfg.units), kind='look_ahead')
        # a traveller standing when told 'in 10 feet, turn left' walks the 10 feet: the
        # next step is due once that is walked (said at once, a second step sent a
        # closed-loop traveller on from where the look-ahead's walk had taken it)
        self._walk_from, self._walk_m = None, left_m
        self._walk_start_s = self._now + spoken_s
        self._look_ahead_walk = True
        return [prompt]

    def _word_step(self, k: int, along: float) -> _Step:
        """
        Say leg ``k`` from where the traveller will be when the sentence ends.

        A traveller still walking the last step goes on while this one is spoken
        (:meth:`_ahead_when_heard`), and makes it from there: said from the pose now,
        a step walked from 1-3 m on ran into the wall in the closed-loop trials.
        """
        here = self.position_px
        ahead_m = self._ahead_when_heard()
        if ahead_m > 0:
            self.position_px = here + heading_unit_px(self.heading_deg) * (
                ahead_m / self.planner.meters_per_pixel)
            along += ahead_m
        try:
            return self._word_step_from_here(k, along)
        finally:
            self.position_px = here

    def _ahead_when_heard(self, spoken_s: float = STEP_SENTENCE_S) -> float:
        """Return how far (m) the traveller walks on while ``spoken_s`` of speech is said."""
        dt = self._pose_t - self._previous_t
        if self._previous_px is None or not 0 < dt <= MAX_POSE_GAP_S:
            return 0.0
        mpp = self.planner.meters_per_pixel
        speed = float(np.linalg.norm(self.position_px - self._previous_px)) * mpp / dt
        if speed < MIN_WALKING_MPS:
            return 0.0
        ahead = min(speed, MAX_WALKING_MPS) * spoken_s
        if self._walk_m is not None and self._walk_from is not None:
            walked = float(np.linalg.norm(self.position_px - self._walk_from)) * mpp
            ahead = min(ahead, max(self._walk_m - walked, 0.0))   # the last step ends there
        if ahead <= 0:
            return 0.0
        hit = self.planner.body_hit_m(self.position_px, self.heading_deg, ahead)
        return max(0.0, min(ahead, hit - SAFE_MARGIN_M)) if hit is not None else ahead

    def _word_step_from_here(self, k: int, along: float) -> _Step:
        """
        Say leg ``k`` from the traveller's heading: 'turn to H o'clock, then walk N'.

        Just before the leg's start (a turn said within ``turn_radius_m`` of its corner)
        the direction is the leg's own. Elsewhere it is the direction from the traveller
        to the leg's end where that walk is clear, so a traveller beside the leg (past a
        door, off the corridor's centre) or still short of its corner is steered back to
        it rather than alongside it.
        """
        leg = self.legs[k]
        heading, walk = leg.heading_deg, max(leg.end_m - max(along, leg.start_m), 0.0)
        corner_m = float(np.linalg.norm(np.asarray(leg.start_px) - self.position_px)) \
            * self.planner.meters_per_pixel
        at_corner = along < leg.start_m and corner_m <= self.config.turn_radius_m
        aim = None if at_corner else self._aim(leg, along)
        if aim is not None:
            d_m = float(np.linalg.norm(aim - self.position_px)) * self.planner.meters_per_pixel
            if d_m > 1e-6:
                heading, walk = heading_between_deg(self.position_px, aim), d_m
        hour, walk, blocked = self._spoken_step(heading, walk)
        return _Step(wording.turn_then_walk(hour, walk, self.config.units), walk,
                     hold=blocked and at_corner)

    def _spoken_step(self, heading_deg: float, walk_m: float) -> Tuple[int, float, bool]:
        """
        Return the clock hour and distance to say for a walk along ``heading_deg``.

        The clock hour rounds the direction to 30 degrees: over 5 m that is 2.6 m to the
        side, into the wall beside a door. Each hour's walk is followed with the
        traveller's body (:meth:`RoutePlanner.body_hit_m`) and ends ``SAFE_MARGIN_M``
        before the first wall it meets squarely; an hour within ``NEAR_DEG`` of the
        wanted heading whose walk ends where the wanted point can still be walked to is
        said, the one that gets nearest to it. None such (``blocked``, returned third):
        the traveller is cornered, and the hour of any other direction that gets nearer is said (a
        step along the wall), else the nearest hour for ``MIN_STEP_M``. In the closed-
        loop trials with a perfect localizer the rounded hour alone walked 165 times
        into a wall in 40 trials, again and again from where the traveller stood.
        """
        rel = wrap_deg(heading_deg - self.heading_deg)
        nearest = relative_hour(self.heading_deg, heading_deg)
        origin = self.position_px
        if origin is None:
            return nearest, walk_m, False
        if self._field is not None:
            cfg = self.config
            error = TurnError(cfg.over_rotation_deg, cfg.slight_over_rotation_deg,
                              cfg.turn_spread_deg)
            near = [k for k in range(12) if abs(wrap_deg(k * 30.0 - rel)) <= NEAR_DEG]
            view = {'view_clear_m': cfg.view_clear_m, 'view_cost_m': cfg.view_cost_m,
                    'arrive_m': cfg.arrival_radius_m}
            best = choose_step(self._field, origin, self.heading_deg, walk_m, error,
                               cfg.body_radius_m, hours=near, **view)
            if best is not None:
                return best[0], best[1], False
            best = choose_step(self._field, origin, self.heading_deg, walk_m, error,
                               cfg.body_radius_m, **view)
            if best is not None:   # cornered: the wanted direction is walled off
                return best[0], best[1], True
        mpp = self.planner.meters_per_pixel
        aim = origin + heading_unit_px(heading_deg) * (walk_m / mpp)
        near, far = [], []   # (gain, -off, hour, length): within NEAR_DEG / any other hour
        for k in range(-5, 7):
            off = abs(wrap_deg(k * 30.0 - rel))
            length = walk_m * max(math.cos(math.radians(off)), 0.0) if off <= NEAR_DEG \
                else min(walk_m, 1.0)
            said = self.heading_deg + k * 30.0
            hit = self.planner.body_hit_m(origin, said, length + SAFE_MARGIN_M)
            if hit is not None:
                length = min(length, hit - SAFE_MARGIN_M)
            if length < min(MIN_STEP_M, walk_m):
                continue
            end = origin + heading_unit_px(said) * (length / mpp)
            if walk_m - length > 1e-6 and not self.planner.walk_is_clear(end, aim):
                continue   # e.g. along the wall past the door the route goes through
            gain = walk_m - float(np.linalg.norm(aim - end)) * mpp
            (near if off <= NEAR_DEG else far).append((round(gain, 3), -off, k % 12 or 12, length))
        if near:
            return (*max(near)[2:], False)
        ahead = [c for c in far if c[0] > 0]
        if ahead:   # cornered: the wanted direction is walled off, step along the wall
            return (*max(ahead)[2:], True)
        return nearest, min(walk_m, MIN_STEP_M), True

    def _aim(self, leg: Leg, along: float) -> Optional[np.ndarray]:
        """
        Return the farthest point of the route on this leg that the traveller can walk to.

        The leg's end when the straight walk there is clear; else the farthest route
        point before it (every 0.25 m back to 0.5 m ahead of the traveller), then the
        route's point nearest to the traveller (walked past a corner: back to it), then
        the route just behind that (beside a door: to the front of the door), each
        walked to with the body's clearance (:meth:`RoutePlanner.walk_is_clear`).
        A traveller beside the leg, whose line to the leg's end crosses a wall, is so
        steered back to the route instead of along a heading into the wall (a
        closed-loop trial walked into the same wall four times). None: nothing in sight.
        """
        back = np.arange(leg.end_m - AIM_STEP_M, along + 0.5 - 1e-9, -AIM_STEP_M)
        behind = np.arange(along, max(along - 1.5, 0.0) - 1e-9, -AIM_STEP_M)
        points = np.array([np.asarray(leg.end_px, np.float64)] +
                          [self._point_at(float(s)) for s in list(back) + list(behind)])
        clear = self.planner.walks_clear(self.position_px, points)
        return points[int(np.argmax(clear))] if clear.any() else None

    def _route_in_sight(self, along: float) -> bool:
        """
        Tell whether a stretch of the route just ahead can be walked to straight from here.

        A traveller who walked past the door the route goes through stands near the
        route (less than ``off_route_m``) with a wall between: steering them 'back to the
        route' walks them into that wall (closed-loop trials, perfect localizer), so that
        is off the route too.
        """
        ahead = np.arange(max(along - 0.5, 0.0), min(along + 4.0, self.route.length_m) + 1e-9,
                          AIM_STEP_M)
        points = np.array([self._point_at(float(s)) for s in ahead]).reshape(-1, 2)
        return bool(self.planner.walks_clear(self.position_px, points).any())

    def _point_at(self, along_m: float) -> np.ndarray:
        """Return the route's point (pixels) ``along_m`` metres from its start."""
        cum, pts = self.route.cumulative_m, self.route.points_px
        i = int(np.clip(np.searchsorted(cum, along_m, side='right') - 1, 0, len(pts) - 2))
        f = (along_m - cum[i]) / max(cum[i + 1] - cum[i], 1e-12)
        return pts[i] + float(np.clip(f, 0.0, 1.0)) * (pts[i + 1] - pts[i])

    def _replan(self, now: float, why: str) -> List[Prompt]:
        self._last_replan = now
        self.replans += 1
        LOG.info('re-planning to %s (%s)', self.destination, why)
        return self._start(now, why)

    def _arrive(self, now: float) -> List[Prompt]:
        self.state = ARRIVED
        heading = self.heading_deg if self.heading_deg is not None else 0.0
        return self._say([Prompt(arrival_sentence(self.route, heading), urgent=True,
                                 kind='arrival')], now)

    def _remaining_m(self) -> float:
        return self.route.length_m - self.progress_m

    def _remaining_direct_m(self) -> float:
        d_px = float(np.linalg.norm(self.route.points_px[-1] - self.position_px))
        return d_px * self.route.meters_per_pixel

    def _project(self, p: np.ndarray) -> Tuple[float, float]:
        """Return (distance along the route, distance from it) in metres for a point."""
        pts = self.route.points_px
        cum = self.route.cumulative_m
        mpp = self.route.meters_per_pixel
        if len(pts) == 1:
            return 0.0, float(np.linalg.norm(p - pts[0]) * mpp)
        a, ab = pts[:-1], np.diff(pts, axis=0)
        denom = np.maximum(np.einsum('ij,ij->i', ab, ab), 1e-18)
        t = np.clip(np.einsum('ij,ij->i', p - a, ab) / denom, 0.0, 1.0)
        d = np.linalg.norm(a + t[:, None] * ab - p, axis=1) * mpp
        along = cum[:-1] + t * np.diff(cum)
        # Where the route passes near itself, keep the projection nearest the progress so far.
        near = np.flatnonzero(d <= d.min() + 0.5)
        i = near[np.argmin(np.abs(along[near] - self._best_m))]
        return float(along[i]), float(d[i])

    def _lost_after(self, streak: int, now: float) -> List[Prompt]:
        """Ask the traveller to turn slowly once ``streak`` reaches ``failure_streak``."""
        if streak >= self.config.failure_streak and self.state in (WAITING, NAVIGATING):
            self._lost_said = True
            said = self._say([Prompt(wording.localization_lost(), urgent=True, kind='lost')],
                             now)
            if said:
                # heard once a step being said ends (urgent: ahead of the queue, not over it)
                start = max(now, self._walk_start_s if math.isfinite(self._walk_start_s)
                            else now)
                self._lost_heard_s = start + sentence_s(said[0].text)
            return said
        return []

    def _step(self, step: _Step, prompt: Optional[Prompt] = None) -> Prompt:
        """Return the prompt that says ``step`` (default: its text alone), and remember it."""
        prompt = prompt or Prompt(step.text)
        self._last_step = prompt
        self._look_ahead_walk = self._held_turn = False
        # where it was said: a turn reached before it is walked is not said on top of it
        # (from the heading it is about to leave; a walked step's next step kept the
        # progress of the turn before, and the next pose said a second turn at once)
        self._step_along = self.progress_m
        self._step_px = None if self.position_px is None else self.position_px.copy()
        # the traveller starts walking when the sentence ends: from then on it counts
        self._walk_from = None
        self._walk_m = step.walk_m
        self._walk_start_s = self._now + sentence_s(prompt.text)
        return prompt

    def _walked_since_step_m(self, along: float) -> float:
        """
        Return how far (m) the traveller has got since the last step was said.

        The lesser of the progress along the route and the straight distance from where
        it stood: near a corner the projection onto the route jumps with a few
        centimetres of the pose.
        """
        progress = along - self._step_along
        if self._step_px is None:
            return progress
        moved = float(np.linalg.norm(self.position_px - self._step_px)) * \
            self.planner.meters_per_pixel
        return min(progress, moved)

    def _agrees_with_previous(self) -> bool:
        """Tell whether the pose before, close in time, is near this one (place, heading)."""
        if self._previous_px is None or not 0 < self._pose_t - self._previous_t <= MAX_POSE_GAP_S:
            return False
        d_m = float(np.linalg.norm(self.position_px - self._previous_px)) * \
            self.planner.meters_per_pixel
        return d_m <= self.config.start_agree_m and self._turned_deg() <= AGREE_DEG

    def _turned_deg(self) -> float:
        """Return how far the heading turned since the pose before (inf: none before)."""
        if self._previous_heading is None:
            return math.inf
        return abs(wrap_deg(self.heading_deg - self._previous_heading))

    def _walked_past_look_ahead(self) -> bool:
        """Tell whether the traveller walked on past a look-ahead's turn without making it."""
        if self._walk_from is None or self._walk_m is None:
            return False
        moved = float(np.linalg.norm(self.position_px - self._walk_from)) * \
            self.planner.meters_per_pixel
        return moved > self._walk_m + LOOK_AHEAD_SLACK_M

    def _step_walked(self) -> bool:
        """
        Tell whether the traveller has walked the last step said (within ``STEP_DONE_M``).

        A step shortened before a wall ends short of the leg's end: the traveller then
        stands there until asking what next (the closed-loop trials: 10 s per step), so
        the next step is said as soon as this one is walked.
        """
        if self._walk_m is None:
            return False
        if self._walk_from is None:
            if self._now >= self._walk_start_s:
                self._walk_from = self.position_px.copy()
            return False
        mpp = self.planner.meters_per_pixel
        moved = float(np.linalg.norm(self.position_px - self._walk_from)) * mpp
        # and stands there: a pose of a traveller still walking is already behind them, and
        # one still turning (the turn of 'in 10 feet, turn left') has a heading about to
        # change ('walk straight ahead' said mid-turn walked a closed-loop traveller into
        # the wall it was turning away from)
        still = self._previous_px is not None and \
            float(np.linalg.norm(self.position_px - self._previous_px)) * mpp < STILL_M and \
            self._turned_deg() < STILL_DEG
        return still and moved >= max(self._walk_m - STEP_DONE_M, 0.5 * self._walk_m)

    def _say(self, prompts: List[Prompt], now: float) -> List[Prompt]:
        """Drop prompts said with the same kind and text within ``repeat_interval_s``."""
        out = []
        for p in prompts:
            last = self._last_said.get(p.kind)
            if last is not None and last[0] == p.text and \
                    now - last[1] < self.config.repeat_interval_s:
                continue
            self._last_said[p.kind] = (p.text, now)
            out.append(p)
        return out
