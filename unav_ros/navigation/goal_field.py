"""
The walking cost to a goal over the floor, and the comfortable path to it.

A grid (``CELL_M``) over a corridor around a route: cells nearer than the body's
radius to a wall cannot be walked, cells nearer than ``comfort_m`` cost up to
three times as much to cross, so the cheapest path keeps to the middle of a
corridor and goes through the middle of a door, as a blind traveller should be
led (a route pulled taut round corners and jambs is walked into by a person
whose turns are off by 15-25 degrees). Dijkstra from the goal gives every cell
its cost (:meth:`GoalField.at`) and the next cell towards the goal
(:meth:`GoalField.path_from`).
"""

import math
from typing import Optional

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from unav_ros.navigation.segments import point_segment_distance

CELL_M = 0.1
_NEIGHBOURS = ((0, 1), (1, 0), (1, 1), (1, -1))


def wall_distance_px(points_px: np.ndarray, walls_px: np.ndarray,
                     chunk: int = 4096) -> np.ndarray:
    """Return the distance (px) from each point (N, 2) to the nearest wall segment."""
    p = np.asarray(points_px, np.float64).reshape(-1, 2)
    w = np.asarray(walls_px, np.float64).reshape(-1, 2, 2)
    out = np.full(len(p), np.inf)
    if not len(w):
        return out
    for i in range(0, len(p), chunk):
        q = p[i:i + chunk]
        k = len(q)
        d = point_segment_distance(np.repeat(q, len(w), 0), np.tile(w[:, 0], (k, 1)),
                                   np.tile(w[:, 1], (k, 1)))
        out[i:i + k] = d.reshape(k, len(w)).min(axis=1)
    return out


class GoalField:
    """Walking cost (m) to a goal point, on a grid kept to a corridor around a route."""

    def __init__(self, walls_px: np.ndarray, route_px: np.ndarray, meters_per_pixel: float,
                 body_radius_m: float = 0.25, comfort_m: float = 0.6,
                 corridor_m: float = 3.5) -> None:
        """
        Compute the field to the last of ``route_px`` (K, 2).

        Cells nearer than ``body_radius_m`` to a wall are not walkable; a walkable
        cell nearer than ``comfort_m`` costs up to three times as much to cross.
        """
        self.mpp = float(meters_per_pixel)
        self.walls = np.asarray(walls_px, np.float64).reshape(-1, 2, 2)
        route = np.asarray(route_px, np.float64).reshape(-1, 2)
        cell = CELL_M / self.mpp
        lo = route.min(axis=0) - corridor_m / self.mpp
        hi = route.max(axis=0) + corridor_m / self.mpp
        self.origin, self.cell = lo, cell
        nx_, ny_ = (np.ceil((hi - lo) / cell).astype(int) + 1)
        self.shape = (int(ny_), int(nx_))
        gx, gy = np.meshgrid(np.arange(nx_), np.arange(ny_))
        centres = lo + np.stack([gx.ravel(), gy.ravel()], axis=1) * cell
        wall_m = wall_distance_px(centres, self.walls) * self.mpp
        near_route = _polyline_distance(centres, route) * self.mpp <= corridor_m
        free = (wall_m >= body_radius_m) & near_route
        factor = 1.0 + 2.0 * np.clip((comfort_m - wall_m) / max(comfort_m, 1e-9), 0.0, 1.0)
        self.centres = centres
        self.cost = np.full(len(centres), np.inf)
        self.next = np.full(len(centres), -9999)
        goal = _nearest_free(centres, free, route[-1])
        if goal is None:
            return
        rows, cols, weights = [], [], []
        idx = np.arange(len(centres)).reshape(self.shape)
        fr = free.reshape(self.shape)
        fa = factor.reshape(self.shape)
        for dy, dx in _NEIGHBOURS:
            a = idx[max(0, -dy):self.shape[0] - max(0, dy), max(0, -dx):self.shape[1] - max(0, dx)]
            b = idx[max(0, dy):, max(0, dx):][:a.shape[0], :a.shape[1]]
            ok = fr.ravel()[a.ravel()] & fr.ravel()[b.ravel()]
            step = CELL_M * math.hypot(dx, dy)
            w = step * 0.5 * (fa.ravel()[a.ravel()] + fa.ravel()[b.ravel()])
            rows += [a.ravel()[ok], b.ravel()[ok]]
            cols += [b.ravel()[ok], a.ravel()[ok]]
            weights += [w[ok], w[ok]]
        edges = (np.concatenate(rows), np.concatenate(cols))
        graph = coo_matrix((np.concatenate(weights), edges),
                           shape=(len(centres), len(centres))).tocsr()
        self.cost, self.next = dijkstra(graph, indices=goal, return_predecessors=True)
        self.cost[goal] = 0.0

    @property
    def ok(self) -> bool:
        """Tell whether the goal could be reached from anywhere on the grid."""
        return bool(np.isfinite(self.cost).sum() > 1)

    def at(self, points_px: np.ndarray) -> np.ndarray:
        """Return the cost (m) at points (N, 2): the best of the 3x3 cells around each."""
        p = (np.asarray(points_px, np.float64).reshape(-1, 2) - self.origin) / self.cell
        c = np.rint(p).astype(int)
        grid = self.cost.reshape(self.shape)
        best = np.full(len(p), np.inf)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                x, y = c[:, 0] + dx, c[:, 1] + dy
                inside = (x >= 0) & (y >= 0) & (x < self.shape[1]) & (y < self.shape[0])
                v = np.full(len(p), np.inf)
                v[inside] = grid[y[inside], x[inside]] + CELL_M * math.hypot(dx, dy)
                best = np.minimum(best, v)
        return best

    def path_from(self, start_px: np.ndarray, tolerance_m: float = 0.1) -> Optional[np.ndarray]:
        """
        Return the cheapest path (K, 2) from the cell best placed next to ``start_px``.

        The cell path is simplified (Douglas-Peucker, ``tolerance_m``); it starts at the
        start's best neighbouring cell and ends at the goal's cell. None: unreachable.
        """
        p = (np.asarray(start_px, np.float64).reshape(2) - self.origin) / self.cell
        c = np.rint(p).astype(int)
        best, cell = math.inf, None
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                x, y = c[0] + dx, c[1] + dy
                if 0 <= x < self.shape[1] and 0 <= y < self.shape[0]:
                    i = y * self.shape[1] + x
                    v = self.cost[i] + CELL_M * math.hypot(dx, dy)
                    if v < best:
                        best, cell = v, i
        if cell is None or not math.isfinite(best):
            return None
        cells = [cell]
        while self.next[cells[-1]] >= 0 and len(cells) <= len(self.cost):
            cells.append(int(self.next[cells[-1]]))
        return simplify(self.centres[cells], tolerance_m / self.mpp)


def simplify(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Return the Douglas-Peucker simplification of a polyline (K, 2), its ends kept."""
    p = np.asarray(points, np.float64).reshape(-1, 2)
    if len(p) < 3:
        return p
    keep = np.zeros(len(p), bool)
    keep[[0, -1]] = True
    stack = [(0, len(p) - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        d = point_segment_distance(p[i + 1:j], np.repeat(p[i:i + 1], j - i - 1, 0),
                                   np.repeat(p[j:j + 1], j - i - 1, 0))
        k = int(np.argmax(d))
        if d[k] > tolerance:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return p[keep]


def _polyline_distance(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    if len(line) < 2:
        return np.linalg.norm(points - line[0], axis=1)
    return wall_distance_px(points, np.stack([line[:-1], line[1:]], axis=1))


def _nearest_free(centres: np.ndarray, free: np.ndarray, goal: np.ndarray) -> Optional[int]:
    idx = np.flatnonzero(free)
    if not len(idx):
        return None
    return int(idx[np.argmin(np.linalg.norm(centres[idx] - goal, axis=1))])
