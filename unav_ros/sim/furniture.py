"""
Furniture of the harder synthetic building: boxes standing against the walls of rooms.

A box is four short vertical segments from the floor to its height (the 2.5D
renderer has no horizontal surfaces): low cabinets (0.75-0.95 m) and tall
wardrobes or shelves (1.8-2.0 m, above every camera). Its top is drawn by
painting the inner sides of its segments and the floor under it in one flat
colour, so that whatever a ray sees through the open top is that colour: the
image is that of a closed box with a plain top. Boxes keep clear of the walking
graph, the doors and the destinations; the generator keeps the panoramas and
test points clear of them (:func:`box_distance`).
"""

from dataclasses import dataclass
import math
from typing import List, Sequence, Tuple

import numpy as np

from unav_ros.sim.layout import Layout

GRAPH_CLEARANCE_M = 0.6
DOOR_CLEARANCE_M = 1.3
WALL_GAP_M = 0.04
BOX_GAP_M = 0.3
_STREAM = 31  # new random stream: np.random.default_rng([seed, _STREAM])


@dataclass(frozen=True)
class Box:
    """An axis-aligned furniture box in floor-frame metres; ``kind`` picks its texture."""

    x0: float
    y0: float
    x1: float
    y1: float
    height_m: float
    space: int
    kind: str  # 'cabinet', 'wardrobe' or 'shelf'

    def segments(self) -> List[Tuple[Tuple[float, float], Tuple[float, float]]]:
        """Return the four sides counter-clockwise (p0, p1): the left of each is inside."""
        a, b = (self.x0, self.y0), (self.x1, self.y0)
        c, d = (self.x1, self.y1), (self.x0, self.y1)
        return [(a, b), (b, c), (c, d), (d, a)]


def point_box_distance(p: Sequence[float], box: Box) -> float:
    """Horizontal distance (m) from a floor point to a box (0 inside it)."""
    dx = max(box.x0 - p[0], 0.0, p[0] - box.x1)
    dy = max(box.y0 - p[1], 0.0, p[1] - box.y1)
    return math.hypot(dx, dy)


def sample_segments(segments: Sequence[Tuple[Sequence[float], Sequence[float]]],
                    step_m: float = 0.02) -> np.ndarray:
    """(N, 2) points along floor segments, at most ``step_m`` apart, end points included."""
    out = [np.zeros((0, 2))]
    for a, b in segments:
        n = max(2, int(math.ceil(math.dist(a, b) / step_m)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        out.append(np.asarray(a, np.float64) + t * (np.asarray(b, np.float64)
                                                    - np.asarray(a, np.float64)))
    return np.vstack(out)


def points_box_distance(points: np.ndarray, box: Box) -> float:
    """Least distance (m) from (N, 2) floor points to a box (inf for no points)."""
    if len(points) == 0:
        return math.inf
    dx = np.maximum(np.maximum(box.x0 - points[:, 0], points[:, 0] - box.x1), 0.0)
    dy = np.maximum(np.maximum(box.y0 - points[:, 1], points[:, 1] - box.y1), 0.0)
    return float(np.min(np.hypot(dx, dy)))


def box_distance(p: Sequence[float], boxes: Sequence[Box]) -> float:
    """Distance (m) from a floor point to the nearest box (inf without boxes)."""
    return min((point_box_distance(p, b) for b in boxes), default=math.inf)


def place_furniture(layout: Layout, seed: int, per_room: Tuple[int, int]) -> List[Box]:
    """
    Draw ``per_room`` (min, max) boxes in every room, deterministically from ``seed``.

    Each box stands ``WALL_GAP_M`` off one of the room's walls, at least
    ``GRAPH_CLEARANCE_M`` from every walking-graph edge (so from the
    destinations, the room's stand and far points and the door approach),
    ``DOOR_CLEARANCE_M`` from the door's centre and ``BOX_GAP_M`` from the
    other boxes. Where no place is found after some tries the room gets fewer.
    """
    lo, hi = per_room
    if hi <= 0:
        return []
    rng = np.random.default_rng([seed, _STREAM])
    graph_points = sample_segments([(layout.nodes[a], layout.nodes[b]) for a, b in layout.edges])
    boxes: List[Box] = []
    for space in layout.spaces:
        if space.kind != 'room':
            continue
        rx0, ry0, rx1, ry1 = space.rects[0]
        doors = [d.centre for d in layout.doors if d.room == space.index]
        want = int(rng.integers(lo, hi + 1))
        placed = 0
        for _ in range(60 * max(1, want)):
            if placed >= want:
                break
            tall = rng.random() < 0.4
            height = float(rng.uniform(1.8, 2.0) if tall else rng.uniform(0.75, 0.95))
            kind = ('shelf' if rng.random() < 0.5 else 'wardrobe') if tall else 'cabinet'
            length = float(rng.uniform(0.6, 1.4))
            depth = float(rng.uniform(0.35, 0.6))
            side = int(rng.integers(4))  # 0 south, 1 east, 2 north, 3 west wall
            horizontal = side in (0, 2)
            span = (rx1 - rx0) if horizontal else (ry1 - ry0)
            if span - 2 * WALL_GAP_M < length:
                continue
            s = float(rng.uniform(WALL_GAP_M, span - WALL_GAP_M - length))
            g = WALL_GAP_M
            if side == 0:
                rect = (rx0 + s, ry0 + g, rx0 + s + length, ry0 + g + depth)
            elif side == 2:
                rect = (rx0 + s, ry1 - g - depth, rx0 + s + length, ry1 - g)
            elif side == 1:
                rect = (rx1 - g - depth, ry0 + s, rx1 - g, ry0 + s + length)
            else:
                rect = (rx0 + g, ry0 + s, rx0 + g + depth, ry0 + s + length)
            box = Box(*(round(v, 4) for v in rect), round(height, 4), space.index, kind)
            if any(point_box_distance(d, box) < DOOR_CLEARANCE_M for d in doors):
                continue
            if points_box_distance(graph_points, box) < GRAPH_CLEARANCE_M:
                continue
            if any(_box_gap(box, o) < BOX_GAP_M for o in boxes if o.space == space.index):
                continue
            boxes.append(box)
            placed += 1
    return boxes


def _box_gap(a: Box, b: Box) -> float:
    dx = max(a.x0 - b.x1, 0.0, b.x0 - a.x1)
    dy = max(a.y0 - b.y1, 0.0, b.y0 - a.y1)
    return math.hypot(dx, dy)


def boxes_json(boxes: Sequence[Box]) -> List[dict]:
    """``site.json`` form of the boxes (metres)."""
    return [{'x0_m': b.x0, 'y0_m': b.y0, 'x1_m': b.x1, 'y1_m': b.y1, 'height_m': b.height_m,
             'space': b.space, 'kind': b.kind} for b in boxes]
