"""
Routes on the navigable graph, from the traveller's position to a named destination.

As in the paper, the traveller is first led to the nearest reference position
that can be reached in a straight line without crossing a boundary (among the
positions connected to the destination), then along the Dijkstra shortest
path of the graph to the destination's reference position. Two refinements
never lengthen the route: string pulling (each point goes straight to the
farthest later one it can reach keeping the clearance, so a nearest position
behind the traveller is not walked back to), then pulling the corners taut
within the clearance (:mod:`unav_ros.navigation.tighten`).
"""

from dataclasses import dataclass
import difflib
import logging
import math
from typing import Dict, List, Optional, Sequence, Tuple

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree

from unav_ros.geometry import heading_unit_px
from unav_ros.navigation.goal_field import GoalField
from unav_ros.navigation.graph import as_boundaries
from unav_ros.navigation.segments import SegmentIndex
from unav_ros.navigation.tighten import shortcut_path, tighten_path
from unav_ros.navigation.waypoints import add_corner_waypoints

LOG = logging.getLogger(__name__)
JAMB_M = 0.1   # square_hit_m: hits this close to a wall's end do not count
BODY_SIDE_M = 0.15   # body_hit_m: the side lines' offset from the walk's centre line
SIDE_JAMB_M = 0.02   # body_hit_m: a side line's hits this close to a wall's end do not count
#: Routes keep this far from walls where they can. In the closed-loop trials (perfect
#: localizer, small building seed 0) taut routes arrived in 48 % of trials, these 100 %.
COMFORT_M = 0.6


@dataclass(frozen=True)
class Place:
    """
    A destination: its name, graph node and position, and where the place itself is.

    ``facing_deg`` is the floor-plan heading from the reference position towards
    the place (e.g. the heading of the reference view that shows its door), or
    None when unknown; it gives the side announced on arrival.
    """

    name: str
    node: str
    x_px: float
    y_px: float
    facing_deg: Optional[float] = None


class RouteError(ValueError):
    """No route: ``reason`` is 'unknown_destination', 'no_start' or 'unreachable'."""

    def __init__(self, reason: str, message: str, suggestions: Sequence[str] = ()) -> None:
        super().__init__(message)
        self.reason = reason
        self.suggestions = list(suggestions)


@dataclass(frozen=True)
class Route:
    """
    A route: floor-plan points from the start to the destination's reference position.

    ``nodes[i]`` is the graph node that ``points_px[i]`` comes from (pulled
    taut towards the straight line unless the planner was told not to); the
    first entry is None when the route starts at the traveller's own position.
    """

    place: Place
    points_px: np.ndarray
    nodes: Tuple[Optional[str], ...]
    meters_per_pixel: float

    @property
    def cumulative_m(self) -> np.ndarray:
        """Return the walking distance (m) from the start to each point."""
        steps = np.linalg.norm(np.diff(self.points_px, axis=0), axis=1) * self.meters_per_pixel
        return np.concatenate([[0.0], np.cumsum(steps)])

    @property
    def length_m(self) -> float:
        """Return the total walking distance in metres."""
        return float(self.cumulative_m[-1])


class RoutePlanner:
    """Plans routes over a navigable graph, checking straight walks against the boundaries."""

    def __init__(self, graph: nx.Graph, boundaries_px: np.ndarray, meters_per_pixel: float,
                 places: Sequence[Place], tighten: bool = True,
                 corner_waypoints: bool = True, comfort_m: float = COMFORT_M) -> None:
        """
        Prepare a planner.

        :param graph: nodes with ``x_px``, ``y_px``; edge ``weight`` in metres.
        :param boundaries_px: wall segments (N, 2, 2) in floor-plan pixels.
        :param meters_per_pixel: floor-plan scale.
        :param places: the destinations; each ``node`` must be in the graph.
        :param tighten: pull routes taut within the graph's ``clearance_m``
            (:mod:`unav_ros.navigation.tighten`) instead of visiting each
            reference position exactly.
        :param corner_waypoints: also route through waypoints around wall corners
            (:mod:`unav_ros.navigation.waypoints`), so the way round a corner is
            found even where no two reference positions see each other round it.
        :param comfort_m: > 0: the route is the comfortable path near the graph's
            (:mod:`unav_ros.navigation.goal_field`): it keeps this far from walls where
            it can and goes through the middle of doors (0: the route pulled taut).
        :raises ValueError: a destination names a node that is not in the graph.
        """
        self.graph = graph
        self.tighten = tighten
        self.comfort_m = float(comfort_m)
        self.meters_per_pixel = float(meters_per_pixel)
        self.places: Dict[str, Place] = {}
        for p in places:
            if p.node not in graph:
                raise ValueError(f'destination {p.name!r}: reference position {p.node!r} is not '
                                 'a node of the navigable graph')
            self.places[p.name] = p
        boundaries = as_boundaries(boundaries_px)
        self.index = SegmentIndex(boundaries, 0.0)
        self._clearance_index: Optional[SegmentIndex] = None
        # Starts are reference positions only (as the paper); waypoints join them.
        self._ids = list(graph.nodes)
        self._xy = np.array([[graph.nodes[n]['x_px'], graph.nodes[n]['y_px']]
                             for n in self._ids], dtype=np.float64).reshape(-1, 2)
        self._tree = cKDTree(self._xy) if len(self._ids) else None
        if corner_waypoints and graph.graph.get('clearance_m', 0.0) > 0:
            self.graph = add_corner_waypoints(graph, boundaries, self.meters_per_pixel)
        self._component = {n: i for i, comp in enumerate(nx.connected_components(self.graph))
                           for n in comp}
        clearance_px = graph.graph.get('clearance_m', 0.0) / self.meters_per_pixel
        if clearance_px <= 0 and (tighten or corner_waypoints):
            LOG.warning('the navigable graph has no clearance_m: routes follow its edges '
                        'exactly (no corner waypoints, no tightening)')
        if len(boundaries):   # build the rasters now rather than during the first route
            self.index.field()
            if clearance_px > 0:
                self.clearance_index(clearance_px).field()

    def place(self, name: str) -> Place:
        """Return the destination called ``name``; RouteError with close matches if unknown."""
        if name in self.places:
            return self.places[name]
        folded = {n.casefold(): n for n in self.places}
        if name.strip().casefold() in folded:
            return self.places[folded[name.strip().casefold()]]
        matches = difflib.get_close_matches(name.casefold(), list(folded), n=3, cutoff=0.5)
        suggestions = [folded[m] for m in matches]
        raise RouteError('unknown_destination', f'unknown destination {name!r}', suggestions)

    def is_clear(self, a_px: Sequence[float], b_px: Sequence[float]) -> bool:
        """Tell whether the straight walk from ``a_px`` to ``b_px`` crosses no boundary."""
        return bool(self.index.is_clear(np.reshape(a_px, (1, 2)), np.reshape(b_px, (1, 2)),
                                        clearance=0.0)[0])

    def walk_is_clear(self, a_px: Sequence[float], b_px: Sequence[float],
                      clearance_m: float = BODY_SIDE_M) -> bool:
        """
        Tell whether a person can walk straight from ``a_px`` to ``b_px``.

        The walk keeps ``clearance_m`` from every wall (or, from a start nearer than that
        to one, nearly the start's own distance): :meth:`is_clear` passes a line that
        grazes a door jamb, which the traveller's body does not.
        """
        return bool(self.walks_clear(a_px, np.reshape(b_px, (1, 2)), clearance_m)[0])

    def walks_clear(self, a_px: Sequence[float], points_px: np.ndarray,
                    clearance_m: float = BODY_SIDE_M) -> np.ndarray:
        """Tell, for each of ``points_px`` (N, 2), whether :meth:`walk_is_clear` from a_px."""
        c = clearance_m / self.meters_per_pixel
        index = self.clearance_index(c)
        b = np.asarray(points_px, np.float64).reshape(-1, 2)
        a = np.repeat(np.reshape(np.asarray(a_px, np.float64), (1, 2)), len(b), axis=0)
        if not len(b):
            return np.zeros(0, bool)
        gap = min(c, 0.99 * float(index.min_distance(a[:1], a[:1])[0]))
        return index.is_clear(a, b, clearance=max(gap, 0.0))

    def body_hit_m(self, a_px: Sequence[float], heading_deg: float, length_m: float,
                   min_angle_deg: float = 30.0) -> Optional[float]:
        """
        Return how far (m) a walk along a floor-plan heading goes before the body hits a wall.

        None: no wall met squarely within ``length_m``. The walk's centre line (a wall's
        last ``JAMB_M`` excepted) and two lines ``BODY_SIDE_M`` to either side (a wall's
        last ``SIDE_JAMB_M`` excepted) are followed: a door jamb passed closer than about
        13 cm to the body's centre is walked into, as the closed-loop traveller (radius
        25 cm) walks into it.
        """
        u = heading_unit_px(heading_deg)
        side = np.array([-u[1], u[0]]) * (BODY_SIDE_M / self.meters_per_pixel)
        a = np.asarray(a_px, np.float64)
        b = a + u * (length_m / self.meters_per_pixel)
        hits = [self.square_hit_m(a, b, min_angle_deg)]
        hits += [self.square_hit_m(a + k * side, b + k * side, min_angle_deg, SIDE_JAMB_M)
                 for k in (-1.0, 1.0)]
        # a wall's end met head-on (walking along the wall's own line, into its end face)
        ends = self.index.segments.reshape(-1, 2) - a
        along = ends @ u * self.meters_per_pixel
        across = np.abs(ends @ np.array([-u[1], u[0]])) * self.meters_per_pixel
        ahead = (along > 0) & (along <= length_m) & (across < BODY_SIDE_M - SIDE_JAMB_M)
        if ahead.any():
            hits.append(float(along[ahead].min()))
        hits = [h for h in hits if h is not None]
        return min(hits) if hits else None

    def square_hit_m(self, a_px: Sequence[float], b_px: Sequence[float],
                     min_angle_deg: float = 30.0, jamb_m: float = JAMB_M) -> Optional[float]:
        """
        Return how far (m) the walk ``a_px`` -> ``b_px`` goes before it meets a wall squarely.

        Only walls met at more than ``min_angle_deg`` count: one met at a glancing angle
        is trailed (a cane user follows it), not walked into; nor does a wall's last
        ``jamb_m``. None: no such wall.
        """
        seg = self.index.segments
        if not len(seg):
            return None
        a, b = np.asarray(a_px, np.float64), np.asarray(b_px, np.float64)
        r, q0 = b - a, seg[:, 0]
        s = seg[:, 1] - q0
        denom = r[0] * s[:, 1] - r[1] * s[:, 0]
        ok = np.abs(denom) > 1e-12
        safe = np.where(ok, denom, 1.0)
        t = ((q0[:, 0] - a[0]) * s[:, 1] - (q0[:, 1] - a[1]) * s[:, 0]) / safe
        u = ((q0[:, 0] - a[0]) * r[1] - (q0[:, 1] - a[1]) * r[0]) / safe
        length = float(np.linalg.norm(r))
        sin_angle = np.abs(denom) / np.maximum(length * np.linalg.norm(s, axis=1), 1e-12)
        # a wall's very end (a door jamb passed within 10 cm) is not walked into
        end = jamb_m / self.meters_per_pixel / np.maximum(np.linalg.norm(s, axis=1), 1e-12)
        hit = ok & (t >= 0) & (t <= 1) & (u > end) & (u < 1 - end) & \
            (sin_angle >= math.sin(math.radians(min_angle_deg)))
        if not hit.any():
            return None
        return float(t[hit].min() * length * self.meters_per_pixel)

    def start_node(self, start_px: Sequence[float], place: Optional[Place],
                   batch: int = 32) -> Optional[str]:
        """
        Return the nearest reference position reachable in a straight line from ``start_px``.

        Only positions connected to ``place`` count (any position when None).
        """
        if self._tree is None:
            return None
        start = np.asarray(start_px, dtype=np.float64).reshape(2)
        target = None if place is None else self._component[place.node]
        k = min(batch, len(self._ids))
        while True:
            _, idx = self._tree.query(start, k=k)
            idx = np.atleast_1d(idx)
            if target is not None:
                idx = idx[[self._component[self._ids[i]] == target for i in idx]]
            if len(idx):
                clear = self.index.is_clear(np.repeat(start[None], len(idx), 0), self._xy[idx],
                                            clearance=0.0)
                if clear.any():
                    return self._ids[idx[np.argmax(clear)]]
            if k >= len(self._ids):
                return None
            k = min(4 * k, len(self._ids))

    def plan(self, start_px: Sequence[float], destination: str) -> Route:
        """
        Plan a route from a floor-plan position to a destination.

        :raises RouteError: unknown destination, no reachable reference position,
            or no path on the graph.
        """
        place = self.place(destination)
        start = np.asarray(start_px, dtype=np.float64).reshape(2)
        if not np.all(np.isfinite(start)):
            raise RouteError('no_start', f'start position {start.tolist()} is not finite')
        first = self.start_node(start, place)
        if first is None:
            where = start.round(1).tolist()
            if self.start_node(start, None) is not None:
                raise RouteError('unreachable', f'{place.name!r} is not connected to the '
                                 f'reference positions reachable from {where}')
            raise RouteError('no_start', f'no reference position is reachable from {where} '
                             'without crossing a boundary')
        try:
            path: List[str] = nx.dijkstra_path(self.graph, first, place.node, weight='weight')
        except nx.NetworkXNoPath:
            raise RouteError('unreachable', f'no path to {place.name!r}') from None
        points = np.array([start] + [self._node_xy(n) for n in path])
        nodes: List[Optional[str]] = [None] + path
        # Drop the off-graph start when the traveller stands on the first node.
        if math.dist(points[0], points[1]) * self.meters_per_pixel < 0.05:
            points, nodes = points[1:], nodes[1:]
        if self.tighten:
            points, nodes = self._tighten(points, nodes)
        if self.comfort_m > 0 and len(points) > 1 and self.graph.graph.get('clearance_m', 0) > 0:
            points, nodes = self._comfortable(points, nodes)
        route = Route(place, points, tuple(nodes), self.meters_per_pixel)
        LOG.debug('route to %s: %d points, %.1f m', place.name, len(points), route.length_m)
        return route

    def _tighten(self, points: np.ndarray,
                 nodes: List[Optional[str]]) -> Tuple[np.ndarray, List[Optional[str]]]:
        """String-pull, then pull taut within the graph's clearance (the start may be closer)."""
        c = self.graph.graph.get('clearance_m', 0.0) / self.meters_per_pixel
        if c <= 0:   # a graph built without a clearance: keep its own edges
            return points, nodes
        points, keep = self._pull_taut(points, c)
        return points, [nodes[k] for k in keep]

    def _pull_taut(self, points: np.ndarray, c: float) -> Tuple[np.ndarray, List[int]]:
        """String-pull, then pull taut keeping ``c`` px (the start may be closer); kept indices."""
        index = self.clearance_index(c)
        start_gap = min(c, 0.99 * float(index.min_distance(points[:1], points[:1])[0]))
        keep = shortcut_path(points, index, c, start_clearance=start_gap)
        return tighten_path(points[keep], index, c, start_clearance=start_gap), keep

    def _comfortable(self, points: np.ndarray,
                     nodes: List[Optional[str]]) -> Tuple[np.ndarray, List[Optional[str]]]:
        """Return the comfortable path between the route's ends, or the route if none."""
        field = GoalField(self.index.segments, points, self.meters_per_pixel,
                          comfort_m=self.comfort_m)
        path = field.path_from(points[0]) if field.ok else None
        if path is None:
            return points, nodes
        inner = path[1:-1] if len(path) > 2 else path[:0]
        out = np.concatenate([points[:1], inner, points[-1:]])
        # the grid's path, string-pulled and pulled taut wherever that keeps comfort_m
        out, _ = self._pull_taut(out, self.comfort_m / self.meters_per_pixel)
        return out, [nodes[0]] + [None] * (len(out) - 2) + [nodes[-1]]

    def clearance_index(self, clearance_px: float) -> SegmentIndex:
        """Return a boundary index for clearance checks up to ``clearance_px`` (cached)."""
        if self._clearance_index is None or self._clearance_index.max_clearance < clearance_px:
            self._clearance_index = SegmentIndex(self.index.segments, clearance_px)
        return self._clearance_index

    def _node_xy(self, node: str) -> np.ndarray:
        d = self.graph.nodes[node]
        return np.array([d['x_px'], d['y_px']], dtype=np.float64)
