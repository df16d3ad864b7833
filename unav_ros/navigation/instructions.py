"""
Turn-by-turn steps of a route: clock directions, merged legs and the spoken list.

A route's polyline is reduced to legs: points that bend it by less than
``merge_deg`` (and short zig-zags within ``simplify_m``) are merged away, so a
slightly crooked corridor is one leg. Each leg starts with a turn, given as a
clock hour relative to the previous leg (or, for the first leg, to the
traveller's heading).
"""

from dataclasses import dataclass
import math
from typing import Callable, List, Optional, Sequence

import numpy as np

from unav_ros.geometry import normalize_heading_deg, wrap_deg
from unav_ros.navigation import wording
from unav_ros.navigation.route import Route


def clock_hour(relative_deg: float) -> int:
    """
    Return the clock hour (1..12) of a direction relative to the heading (clockwise, deg).

    Each hour covers a 30-degree sector centred on it, closed at its
    counter-clockwise edge: [-15, 15) is 12, [15, 45) is 1, [165, 195) is 6.
    """
    hour = int(math.floor((normalize_heading_deg(relative_deg) + 15.0) / 30.0)) % 12
    return 12 if hour == 0 else hour


def heading_between_deg(a_px: Sequence[float], b_px: Sequence[float]) -> float:
    """Floor-plan heading (deg, clockwise from +x_px) of the direction from a to b."""
    return normalize_heading_deg(math.degrees(math.atan2(b_px[1] - a_px[1], b_px[0] - a_px[0])))


def relative_hour(traveller_heading_deg: float, target_heading_deg: float) -> int:
    """Return the clock hour of a heading seen by a traveller facing ``traveller_heading_deg``."""
    return clock_hour(wrap_deg(target_heading_deg - traveller_heading_deg))


@dataclass(frozen=True)
class Leg:
    """A straight stretch of a route: route distances (m) at its ends, and its heading."""

    start_m: float
    end_m: float
    heading_deg: float
    start_px: tuple
    end_px: tuple

    @property
    def length_m(self) -> float:
        """Return the walking distance along the route."""
        return self.end_m - self.start_m


def _douglas_peucker(points: np.ndarray, tolerance: float) -> List[int]:
    """Return the indices of the points kept by Douglas-Peucker simplification."""
    keep = {0, len(points) - 1}
    stack = [(0, len(points) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = points[i], points[j]
        ab = b - a
        denom = float(ab @ ab)
        inner = points[i + 1:j]
        if denom <= 1e-18:
            d = np.linalg.norm(inner - a, axis=1)
        else:
            t = np.clip((inner - a) @ ab / denom, 0.0, 1.0)
            d = np.linalg.norm(inner - (a + t[:, None] * ab), axis=1)
        k = int(np.argmax(d))
        if d[k] > tolerance:
            keep.add(i + 1 + k)
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return sorted(keep)


def route_legs(route: Route, merge_deg: float = 15.0, simplify_m: float = 0.5,
               min_leg_m: float = 3.0,
               is_clear: Optional[Callable[[Sequence[float], Sequence[float]], bool]] = None
               ) -> List[Leg]:
    """
    Reduce a route to legs.

    :param merge_deg: consecutive legs whose headings differ by less than this merge.
    :param simplify_m: bends that stray less than this from a straight line vanish.
    :param min_leg_m: a shorter leg between two turns to the same side becomes one turn.
    :param is_clear: ``is_clear(a_px, b_px)`` tells whether a straight walk crosses no
        wall (:meth:`RoutePlanner.is_clear`); when given, a short leg is absorbed only
        where both new legs are clear, so one turn never cuts through a wall (out of
        one door, a few steps along a corridor and in at the next door stays three legs).
    """
    pts = np.asarray(route.points_px, dtype=np.float64)
    cum = route.cumulative_m
    if len(pts) < 2 or cum[-1] <= 0:
        return []
    kept = _douglas_peucker(pts, simplify_m / route.meters_per_pixel)
    kept = [k for i, k in enumerate(kept) if i == 0 or cum[k] > cum[kept[i - 1]]]
    # Merge while the bend at a vertex, measured against the merged leg so far, is small.
    merged = [kept[0]]
    for k_next, k in zip(kept[2:], kept[1:-1]):
        h_in = heading_between_deg(pts[merged[-1]], pts[k])
        h_out = heading_between_deg(pts[k], pts[k_next])
        if abs(wrap_deg(h_out - h_in)) >= merge_deg:
            merged.append(k)
    merged.append(kept[-1])
    verts = [(float(cum[k]), pts[k]) for k in merged]
    verts = _absorb_short_legs(verts, min_leg_m, route.meters_per_pixel, is_clear)
    return [Leg(a_m, b_m, heading_between_deg(a, b), tuple(a), tuple(b))
            for (a_m, a), (b_m, b) in zip(verts[:-1], verts[1:])]


def _absorb_short_legs(verts: List[tuple], min_leg_m: float, mpp: float,
                       is_clear=None) -> List[tuple]:
    """
    Replace an inner leg shorter than ``min_leg_m`` between two turns to the same side.

    The two turns become one at the corner the leg cut (where the legs before
    and after it meet): a corner cut by a short diagonal reads as one turn, not
    two half turns. A short jog (a turn one
    way, then the other) stays, and so does a leg whose replacement would cross a wall
    (``is_clear``, when given). ``verts`` are ``(route distance m, point px)``.
    """
    verts = list(verts)
    blocked = set()
    while True:
        short = []
        for i in range(1, len(verts) - 2):
            length = verts[i + 1][0] - verts[i][0]
            h0, h1, h2 = (heading_between_deg(verts[j][1], verts[j + 1][1])
                          for j in (i - 1, i, i + 1))
            key = (tuple(verts[i][1]), tuple(verts[i + 1][1]))
            if length < min_leg_m and wrap_deg(h1 - h0) * wrap_deg(h2 - h1) > 0 and \
                    key not in blocked:
                short.append((length, i, key))
        if not short:
            return verts
        _, i, key = min(short)
        corner = _corner(verts[i - 1][1], verts[i][1], verts[i + 1][1], verts[i + 2][1],
                         min_leg_m / 2.0 / mpp)
        if is_clear is not None and not (is_clear(verts[i - 1][1], corner) and
                                         is_clear(corner, verts[i + 2][1])):
            blocked.add(key)
            continue
        verts[i:i + 2] = [(0.5 * (verts[i][0] + verts[i + 1][0]), corner)]


def _corner(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray,
            max_shift: float) -> np.ndarray:
    """
    Return where lines a-b and c-d meet (the corner a short leg b-c cut).

    Falls back to the middle of b-c when the lines are near parallel or meet
    farther than ``max_shift`` from it.
    """
    mid = 0.5 * (b + c)
    r, s = b - a, d - c
    den = r[0] * s[1] - r[1] * s[0]
    if abs(den) < 1e-12 * max(float(r @ r) * float(s @ s), 1e-300) ** 0.5:
        return mid
    t = ((c - a)[0] * s[1] - (c - a)[1] * s[0]) / den
    p = a + t * r
    return p if float(np.linalg.norm(p - mid)) <= max_shift else mid


def spoken_steps(route: Route, traveller_heading_deg: float, units: str = 'feet',
                 merge_deg: float = 15.0, simplify_m: float = 0.5, min_leg_m: float = 3.0,
                 with_arrival: bool = True, is_clear=None) -> List[str]:
    """
    Return the route's instructions as spoken, first step from the traveller's heading.

    The arrival sentence assumes the traveller faces along the last leg; ``is_clear``
    as in :func:`route_legs`.
    """
    legs = route_legs(route, merge_deg, simplify_m, min_leg_m, is_clear)
    steps: List[str] = []
    heading = traveller_heading_deg
    for leg in legs:
        steps.append(wording.turn_then_walk(relative_hour(heading, leg.heading_deg),
                                            leg.length_m, units))
        heading = leg.heading_deg
    if with_arrival:
        steps.append(arrival_sentence(route, heading))
    return steps


def arrival_sentence(route: Route, traveller_heading_deg: float) -> str:
    """Arrival at the route's destination, its side from the traveller's heading."""
    facing = route.place.facing_deg
    hour = None if facing is None or not math.isfinite(facing) else relative_hour(
        traveller_heading_deg, facing)
    return wording.arrived(route.place.name, hour)
