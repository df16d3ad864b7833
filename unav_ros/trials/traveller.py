"""
The simulated traveller: a person who walks the building acting on what they hear.

Positions are map metres (REP-103: x east, y north); headings are floor-plan
headings in degrees (0 = +x, clockwise), as everywhere in unav_ros
(:mod:`unav_ros.geometry`), so a heading ``h`` walks along ``(cos h, -sin h)``.

What it does with each understood sentence (:mod:`unav_ros.trials.grammar`):

* a turn ("Turn left to 9 o'clock, ...") turns in place at ``turn_rate_dps`` by the
  spoken angle plus a human error: ``over_rotation_deg`` more on average
  (``slight_over_rotation_deg`` for 30-degree turns), spread ``turn_spread_deg``;
* a walk ("... then walk 24 feet") walks at ``pace_mps`` for the spoken distance
  times a length error (log-normal, ``distance_spread``), the heading drifting by
  ``drift_deg_per_sqrt_m``;
* a look-ahead ("In 10 feet, turn left") walks that far from where it is heard, then
  makes the turn and waits: the newest sentence wins, so a walk still under way from
  the step before ends there too (told "walk 41 feet" and then, 29 feet on, "in 12
  feet, turn left", a person turns 12 feet on, not after the 41);
* "I cannot see where you are" stops and turns slowly (``slow_turn_dps``) until the
  next sentence starts (a person stops turning to listen);
* arrival, a stopped camera and the failing sentences stop it.

It cannot walk through walls. Touching a wall at a glancing angle (within
``shoreline_deg`` of it) it follows the wall, as a cane user trails a corridor;
walking into one more squarely stops it, and the collision is counted. Standing
with nothing to do for ``ask_after_s`` it asks what to do next (the voice
command "next"), as a person would.
"""

from dataclasses import dataclass, field
import math
from typing import List, Optional, Tuple

import numpy as np

from unav_ros.geometry import normalize_heading_deg
from unav_ros.trials.grammar import FAILING_KINDS, Heard

WAIT, TURN, WALK, TURN_SLOWLY, STOPPED, DONE = ('wait', 'turn', 'walk', 'turn_slowly',
                                                'stopped', 'done')
#: Scripted deviations: make the turn the other way, or walk on past it.
DEVIATIONS = ('wrong_turn', 'walk_past')


@dataclass
class TravellerConfig:
    """How the traveller moves and errs (metres, seconds, degrees)."""

    pace_mps: float = 1.0
    turn_rate_dps: float = 90.0
    slow_turn_dps: float = 20.0
    over_rotation_deg: float = 17.0
    slight_over_rotation_deg: float = 25.0
    turn_spread_deg: float = 10.0
    drift_deg_per_sqrt_m: float = 2.0
    distance_spread: float = 0.1
    radius_m: float = 0.25
    shoreline_deg: float = 60.0
    ask_after_s: float = 5.0
    ask_every_s: float = 10.0

    def check(self) -> 'TravellerConfig':
        """Return self if every value is sensible; raise ValueError naming the bad one."""
        for name in ('pace_mps', 'turn_rate_dps', 'slow_turn_dps', 'radius_m', 'ask_after_s',
                     'ask_every_s'):
            if not getattr(self, name) > 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
        for name in ('turn_spread_deg', 'drift_deg_per_sqrt_m', 'distance_spread'):
            if not getattr(self, name) >= 0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')
        if not 0 <= self.shoreline_deg <= 90:
            raise ValueError(f'shoreline_deg must be in [0, 90], got {self.shoreline_deg}')
        return self


@dataclass
class Collision:
    """
    A wall walked into squarely: where, when, and during which sentence's step.

    ``caused_by_prompt``: the step, made exactly as spoken (no turn or length error, no
    drift) from where the traveller began it, walks into a wall too; otherwise the
    traveller's own error (or a scripted deviation) took them there.
    """

    t_s: float
    x_m: float
    y_m: float
    during: str
    deviating: bool
    caused_by_prompt: bool = False


@dataclass
class Deviation:
    """A scripted mistake: ``kind`` on the ``turn_index``-th turn heard (0-based)."""

    kind: str
    turn_index: int = 1
    started_s: Optional[float] = None

    def __post_init__(self) -> None:
        if self.kind not in DEVIATIONS:
            raise ValueError(f'deviation must be one of {DEVIATIONS}, got {self.kind!r}')


@dataclass
class Traveller:
    """A walking person in a building of wall segments ``walls_m`` (N, 2, 2)."""

    walls_m: np.ndarray
    x_m: float
    y_m: float
    heading_deg: float
    config: TravellerConfig = field(default_factory=TravellerConfig)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    deviation: Optional[Deviation] = None

    def __post_init__(self) -> None:
        self.config.check()
        self.walls_m = np.asarray(self.walls_m, np.float64).reshape(-1, 2, 2)
        self.mode = WAIT
        self.failed = False
        self.walked_m = 0.0
        self.collisions: List[Collision] = []
        self.path: List[Tuple[float, float, float, float]] = []  # t, x, y, heading
        self._target_heading = self.heading_deg
        self._remaining_m = 0.0
        self._walk_after_turn: Optional[float] = None
        self._pending_turn: Optional[Tuple[float, float]] = None  # (turn deg, at walked_m)
        self._slow_turned = 0.0
        self._during = ''
        self._step_origin: Optional[Tuple[float, float, float, float, float]] = None
        self._deviating = False
        self._turns_heard = 0
        self._idle_since = 0.0
        self._last_ask = -math.inf

    # --- hearing ---------------------------------------------------------------------

    def hear(self, heard: Heard, now: float) -> None:
        """Act on an understood sentence whose utterance just ended."""
        if self.mode == DONE:
            return
        if self.mode == WAIT:
            self._idle_since = now   # a sentence just ended: idle from now on
        if heard.kind == 'arrived':
            self._set(DONE, now)
            return
        if heard.kind in FAILING_KINDS:
            self.failed = True
            self._set(DONE, now)
            return
        if heard.kind in ('lost',):
            self._slow_turned = 0.0
            self._set(TURN_SLOWLY, now)
            return
        if heard.kind == 'camera':
            self._set(STOPPED, now)
            return
        if heard.kind == 'look_ahead':
            ahead = heard.ahead_m * self._length_factor()
            self._pending_turn = (heard.turn_deg, self.walked_m + ahead)
            if self.mode == TURN:
                self._walk_after_turn = ahead
            else:
                self._remaining_m = ahead
                self._set(WALK, now)
            return
        if not heard.has_step:   # waiting for a position: stand still
            if self.mode in (TURN_SLOWLY, STOPPED):
                self._set(WAIT, now)
            return
        self._during = heard.text
        self._step_origin = (self.x_m, self.y_m, self.heading_deg, heard.turn_deg, heard.walk_m)
        self._pending_turn = None
        turn, walk = heard.turn_deg, heard.walk_m * self._length_factor()
        self._deviating = False
        if abs(turn) >= 30.0:
            index = self._turns_heard
            self._turns_heard += 1
            dev = self.deviation
            if dev is not None and dev.started_s is None and index == dev.turn_index:
                dev.started_s = now
                self._deviating = True
                if dev.kind == 'walk_past':
                    turn = 0.0
                    walk = max(walk, 6.0)
                else:
                    turn = -turn if abs(turn) < 180.0 else 90.0
        self._start_turn(self._human_turn(turn), walk, now)

    def notice_speech(self, now: float) -> None:
        """Stop turning slowly to listen: a sentence starts."""
        if self.mode == TURN_SLOWLY:
            self._set(WAIT, now)

    def wants_to_ask(self, now: float, listening: bool = False) -> bool:
        """
        Tell whether the traveller, standing with nothing to do, asks what is next.

        Never while ``listening`` (a sentence is being spoken): a person lets it end.
        """
        cfg = self.config
        if listening:
            return False
        if self.mode != WAIT or now - self._idle_since < cfg.ask_after_s or \
                now - self._last_ask < cfg.ask_every_s:
            return False
        self._last_ask = now
        return True

    # --- moving ----------------------------------------------------------------------

    def step(self, dt: float, now: float) -> None:
        """Move for ``dt`` seconds."""
        cfg = self.config
        if self.mode == TURN:
            diff = (self._target_heading - self.heading_deg + 180.0) % 360.0 - 180.0
            turn = max(-cfg.turn_rate_dps * dt, min(cfg.turn_rate_dps * dt, diff))
            self.heading_deg = normalize_heading_deg(self.heading_deg + turn)
            if abs(diff - turn) < 1e-9:
                walk, self._walk_after_turn = self._walk_after_turn, None
                if walk:
                    self._remaining_m = walk
                    self._set(WALK, now)
                else:
                    self._set(WAIT, now)
        elif self.mode == TURN_SLOWLY:
            self.heading_deg = normalize_heading_deg(self.heading_deg + cfg.slow_turn_dps * dt)
            self._slow_turned += cfg.slow_turn_dps * dt
            if self._slow_turned >= 360.0:
                self._set(WAIT, now)
        elif self.mode == WALK:
            self._walk(min(cfg.pace_mps * dt, self._remaining_m), now)
        self.path.append((now, self.x_m, self.y_m, self.heading_deg))

    def _walk(self, step_m: float, now: float) -> None:
        cfg = self.config
        if step_m > 0:
            self.heading_deg = normalize_heading_deg(
                self.heading_deg + float(self.rng.normal(0.0, cfg.drift_deg_per_sqrt_m))
                * math.sqrt(step_m))
            moved = self._move(step_m, now)
            self.walked_m += moved
            self._remaining_m -= step_m if moved > 0 else self._remaining_m
        if self.mode == WALK and self._remaining_m <= 1e-9:
            pending, self._pending_turn = self._pending_turn, None
            if pending is not None and abs(pending[0]) > 0:
                self._start_turn(self._human_turn(pending[0]), None, now)
            else:
                self._set(WAIT, now)

    def _move(self, step_m: float, now: float) -> float:
        """Step forward, following a wall touched at a glancing angle; return metres moved."""
        cfg = self.config
        p = np.array([self.x_m, self.y_m])
        h = math.radians(self.heading_deg)
        u = np.array([math.cos(h), -math.sin(h)])
        q = p + step_m * u
        near, normal = self._contact(q)
        if near is not None:
            tangent = np.array([-normal[1], normal[0]])
            if tangent @ u < 0:
                tangent = -tangent
            angle = math.degrees(math.acos(min(1.0, float(tangent @ u))))
            if angle > cfg.shoreline_deg:
                return self._collide(now)
            q = p + step_m * tangent
            self.heading_deg = normalize_heading_deg(math.degrees(math.atan2(-tangent[1],
                                                                             tangent[0])))
            near, normal = self._contact(q)
            if near is not None:
                q = near + normal * cfg.radius_m  # back to touching distance
                if self._contact(q, slack=1e-6)[0] is not None:
                    return self._collide(now)
        self.x_m, self.y_m = float(q[0]), float(q[1])
        return float(np.linalg.norm(q - p))

    def _collide(self, now: float) -> float:
        self.collisions.append(Collision(now, self.x_m, self.y_m, self._during,
                                         self._deviating, self._exact_step_collides()))
        self._pending_turn = None
        self._set(WAIT, now)
        return 0.0

    def _nearest_wall(self, q: np.ndarray):
        """Return (distance, nearest point, direction) of the wall nearest to point q."""
        a, b = self.walls_m[:, 0], self.walls_m[:, 1]
        ab = b - a
        t = np.clip(np.einsum('ij,ij->i', q - a, ab) / np.maximum(
            np.einsum('ij,ij->i', ab, ab), 1e-18), 0.0, 1.0)
        nearest = a + t[:, None] * ab
        d = np.linalg.norm(q - nearest, axis=1)
        i = int(np.argmin(d))
        return float(d[i]), nearest[i], ab[i]

    def _contact(self, q: np.ndarray, slack: float = 0.0):
        """Return (nearest wall point, unit normal towards q) if q is within the radius."""
        if not len(self.walls_m):
            return None, None
        d, nearest, ab = self._nearest_wall(q)
        if d >= self.config.radius_m - slack:
            return None, None
        if d < 1e-9:
            n = np.array([-ab[1], ab[0]]) / max(np.linalg.norm(ab), 1e-12)
        else:
            n = (q - nearest) / d
        return nearest, n

    def _exact_step_collides(self) -> bool:
        """Tell whether the current step, made exactly as spoken, walks into a wall."""
        if self._step_origin is None:
            return False
        x, y, heading, turn, walk = self._step_origin
        exact = TravellerConfig(pace_mps=self.config.pace_mps, radius_m=self.config.radius_m,
                                shoreline_deg=self.config.shoreline_deg,
                                over_rotation_deg=0.0, slight_over_rotation_deg=0.0,
                                turn_spread_deg=0.0, drift_deg_per_sqrt_m=0.0,
                                distance_spread=0.0)
        ghost = Traveller(self.walls_m, x, y, heading, exact)
        ghost._start_turn(turn, walk, 0.0)
        t, dt = 0.0, 0.05
        while ghost.mode in (TURN, WALK) and t < 600.0:
            ghost.step(dt, t)
            t += dt
        return bool(ghost.collisions)

    # --- helpers ---------------------------------------------------------------------

    def wall_clearance_m(self) -> float:
        """Distance from the traveller's centre to the nearest wall."""
        return self._nearest_wall(np.array([self.x_m, self.y_m]))[0]

    def _start_turn(self, turn_deg: float, walk_m: Optional[float], now: float) -> None:
        self._target_heading = normalize_heading_deg(self.heading_deg + turn_deg)
        self._walk_after_turn = walk_m
        if abs(turn_deg) < 1e-9:
            if walk_m:
                self._remaining_m = walk_m
                self._set(WALK, now)
            else:
                self._set(WAIT, now)
            return
        self._set(TURN, now)

    def _human_turn(self, turn_deg: float) -> float:
        """Return the turn a person makes when told to turn by ``turn_deg``."""
        cfg = self.config
        size = abs(turn_deg)
        if size < 1e-9:
            return 0.0
        over = cfg.slight_over_rotation_deg if size <= 30.0 else cfg.over_rotation_deg
        made = max(0.0, size + over + float(self.rng.normal(0.0, cfg.turn_spread_deg)))
        return math.copysign(made, turn_deg)

    def _length_factor(self) -> float:
        return float(math.exp(self.rng.normal(0.0, self.config.distance_spread)))

    def _set(self, mode: str, now: float) -> None:
        if mode == WAIT and self.mode != WAIT:
            self._idle_since = now
        if mode != WAIT:
            self._idle_since = math.inf
        self.mode = mode
