"""
Choosing the step to say so that a person who turns imprecisely still gets there.

A blind traveller told "turn right to 3 o'clock" turns about 17 degrees too far
on average (more for slight turns) with a spread of about 10 degrees, and then
walks the spoken distance give or take a tenth. A step that is right only when
made exactly walks the person into a door jamb or along a wall into its corner.
So each of the twelve clock hours, and each walk length up to the one wanted, is
tried as the person would make it (:class:`TurnError`: the turn too short, as
expected and too long), the body (a disc of ``body_radius_m``) walked along it
until it touches a wall, and scored by what is left to walk from where it ends
(:class:`GoalField`) plus a penalty for touching a wall on the way. The step with
the least expected cost is said.

The cost left is :class:`unav_ros.navigation.goal_field.GoalField`: the walking
distance to the route's end, kept to a corridor around the route.
"""

from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

import numpy as np

from unav_ros.geometry import heading_unit_px
from unav_ros.navigation.goal_field import GoalField, wall_distance_px

SAMPLE_M = 0.05       # a walk is followed this finely for wall contact


@dataclass(frozen=True)
class TurnError:
    """How a person makes a spoken turn (degrees): the mean over-rotation and its spread."""

    over_rotation_deg: float = 17.0
    slight_over_rotation_deg: float = 25.0
    spread_deg: float = 10.0
    length_spread: float = 0.1

    def made(self, turn_deg: float) -> Tuple[np.ndarray, np.ndarray]:
        """Return the turns a person makes when told ``turn_deg``, and their weights."""
        size = abs(turn_deg)
        if size < 1e-9:
            return np.zeros(1), np.ones(1)
        over = self.slight_over_rotation_deg if size <= 30.0 else self.over_rotation_deg
        # as expected, a spread either side, and exactly as told (a traveller who does
        # not over-rotate must not be walked into a wall either)
        made = np.maximum(size + np.array([over - self.spread_deg, over,
                                           over + self.spread_deg, 0.0]), 0.0)
        return np.copysign(made, turn_deg), np.array([0.2, 0.4, 0.2, 0.2])


def choose_step(field: GoalField, origin_px: Sequence[float], heading_deg: float,
                max_walk_m: float, error: TurnError, body_radius_m: float = 0.25,
                contact_cost_m: float = 4.0, min_walk_m: float = 0.5,
                hours: Optional[Sequence[int]] = None, view_clear_m: float = 0.0,
                view_cost_m: float = 0.0, arrive_m: float = 0.0
                ) -> Optional[Tuple[int, float, float]]:
    """
    Return ``(hour, walk_m, expected_cost_m)`` of the best step from a pose, or None.

    ``hours``: the clock hours that may be said (default all twelve). None: no step
    gets nearer to the goal than standing still (or the field is empty).

    ``view_cost_m``: what a step costs (metres of walk) that leaves the traveller
    facing a wall nearer than ``view_clear_m - 0.5`` (less, linearly, up to
    ``view_clear_m``): the traveller stands there, and the camera then sees a wall at
    arm's length. In the closed-loop trials through the nodes such frames answered
    with a look-alike place metres away a quarter to a half of the time (1-2 % from
    1.5 m on, :mod:`unav_ros.trials.localizer_model`), frame after frame while the
    traveller stood, and most "I cannot see where you are" were said there. Not where
    the walk left to the goal is under ``arrive_m``: arrival is said there.
    """
    origin = np.asarray(origin_px, np.float64)
    mpp = field.mpp
    here = float(field.at(origin[None])[0])
    longest = max(max_walk_m, min_walk_m)
    lengths = np.unique(np.concatenate([np.arange(min_walk_m, longest, 0.25), [longest]]))
    reach = longest * (1.0 + 2.0 * error.length_spread) + 0.2
    view = view_clear_m if view_cost_m > 0 else 0.0
    s = np.arange(0.0, reach + view + SAMPLE_M, SAMPLE_M)
    start_gap = float(wall_distance_px(origin[None], field.walls)[0]) * mpp
    touch = min(body_radius_m, start_gap - 0.01)
    best = None
    allowed = None if hours is None else {h % 12 for h in hours}
    for k in range(-5, 7):
        if allowed is not None and k % 12 not in allowed:
            continue
        turns, weights = error.made(30.0 * k)
        cost, left = np.zeros(len(lengths)), np.zeros(len(lengths))
        for turn, weight in zip(turns, weights):
            u = heading_unit_px(heading_deg + turn)
            pts = origin + np.outer(s / mpp, u)
            gap = wall_distance_px(pts, field.walls) * mpp
            hit = np.flatnonzero((gap < touch) & (s <= reach))
            free = s[hit[0] - 1] if len(hit) and hit[0] > 0 else (0.0 if len(hit) else math.inf)
            ends = np.minimum(lengths, free)
            g = field.at(origin + np.outer(ends / mpp, u))
            g = np.where(np.isfinite(g), g, here + 10.0 if math.isfinite(here) else 1e3)
            over = lengths * (1.0 + 2.0 * error.length_spread) + 0.2
            left += weight * g
            cost += weight * (g + contact_cost_m * (free < over) +
                              _view_cost(s, gap, ends, view, view_cost_m) * (g > arrive_m))
        i = int(np.argmin(cost))
        if best is None or cost[i] < best[2] - 1e-9:
            best = (k % 12 or 12, float(lengths[i]), float(cost[i]), float(left[i]))
    # no step: none gets nearer the goal than standing here (the view cost aside)
    if best is None or not math.isfinite(here) or best[3] >= here - 0.05:
        return None
    return best[:3]


def _view_cost(s: np.ndarray, gap: np.ndarray, ends: np.ndarray, view_clear_m: float,
               view_cost_m: float) -> np.ndarray:
    """Return the cost of standing at each walk's end facing the wall along the ray."""
    if view_cost_m <= 0 or view_clear_m <= 0:
        return np.zeros(len(ends))
    wall = s[gap < SAMPLE_M]   # where the ray meets a wall (samples SAMPLE_M apart)
    if not len(wall):
        return np.zeros(len(ends))
    k = np.searchsorted(wall, ends, side='right')
    depth = np.where(k < len(wall), wall[np.minimum(k, len(wall) - 1)] - ends, np.inf)
    return view_cost_m * np.clip((view_clear_m - depth) / 0.5, 0.0, 1.0)
