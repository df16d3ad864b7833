"""
Where the cameras go: the mapping walk, the query test points and the traveller's walk.

All positions are floor-frame metres; headings are floor-plan headings in
degrees (0 = +x_px, clockwise), see :mod:`unav_ros.geometry`.
"""

from dataclasses import dataclass
import math
from typing import List, Optional, Sequence, Set, Tuple

import networkx as nx
import numpy as np

from unav_ros.sim.furniture import Box, box_distance
from unav_ros.sim.layout import Layout


@dataclass
class CameraPose:
    """A camera position and orientation on the floor."""

    x_m: float
    y_m: float
    height_m: float
    heading_deg: float
    pitch_deg: float = 0.0
    stamp_s: float = 0.0


def walking_graph(layout: Layout) -> nx.Graph:
    """Build the layout's walking graph with edge weights in metres."""
    graph = nx.Graph()
    for name, p in layout.nodes.items():
        graph.add_node(name, xy=p)
    for a, b in layout.edges:
        graph.add_edge(a, b, weight=math.dist(layout.nodes[a], layout.nodes[b]))
    return graph


def wall_distance(layout: Layout, xy: Sequence[float]) -> float:
    """Distance (m) from a floor point to the nearest wall segment (any height)."""
    p = np.asarray(xy, np.float64)
    a = np.array([w.p0 for w in layout.walls])
    b = np.array([w.p1 for w in layout.walls])
    ab = b - a
    t = np.clip(np.einsum('ij,ij->i', p - a, ab) / np.einsum('ij,ij->i', ab, ab), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))


def free_distance(layout: Layout, xy: Sequence[float], heading_deg: float) -> float:
    """Horizontal distance from ``xy`` to the first full-height wall along ``heading_deg``."""
    h = math.radians(heading_deg)
    d = np.array([math.cos(h), -math.sin(h)])
    best = math.inf
    for w in layout.walls:
        if w.z0 > 0.0:
            continue
        a, b = np.asarray(w.p0), np.asarray(w.p1)
        e = b - a
        denom = d[0] * e[1] - d[1] * e[0]
        if abs(denom) < 1e-12:
            continue
        rel = a - np.asarray(xy)
        t = (rel[0] * e[1] - rel[1] * e[0]) / denom
        s = (rel[0] * d[1] - rel[1] * d[0]) / denom
        if t > 0 and -1e-9 <= s <= 1 + 1e-9:
            best = min(best, t)
    return best


def _polyline_heading(a: Sequence[float], b: Sequence[float]) -> float:
    return math.degrees(math.atan2(-(b[1] - a[1]), b[0] - a[0])) % 360.0


def _is_room_node(name: str) -> bool:
    return name.startswith(('door', 'room'))


def mapping_tour_nodes(layout: Layout) -> List[str]:
    """
    Plan a closed walk (node names) over every edge of the walking graph.

    An Euler circuit of the graph with duplicated edges where needed
    (networkx ``eulerize``): it walks every corridor, into every room and the
    dead end and back, starting in the south-west of the corridors.
    """
    graph = walking_graph(layout)
    euler = nx.eulerize(graph)
    corridor = [n for n in graph.nodes if not _is_room_node(n)]
    start = min(corridor, key=lambda n: (layout.nodes[n][1], layout.nodes[n][0]))
    circuit = list(nx.eulerian_circuit(euler, source=start))
    return [start] + [v for _, v in circuit]


def mapping_tour(layout: Layout) -> List[Tuple[Tuple[float, float], bool]]:
    """Polyline of :func:`mapping_tour_nodes`: (xy, True where the node is in a room)."""
    return [(layout.nodes[n], n.startswith('room')) for n in mapping_tour_nodes(layout)]


def _room_of(node: str) -> int:
    """Space id of a room node name ('room7', 'room7_far')."""
    return int(node[4:].split('_')[0])


def _room_choices(layout: Layout, rng: np.random.Generator, counts: Tuple[int, int],
                  obstacles: Sequence[Box]):
    """
    Per room: which of its stand / far nodes get a panorama, and an optional third point.

    One panorama: the stand or the far point; two: both; three: both and a
    free point in the room at least 1.2 m from them, 0.8 m from the walls and
    0.5 m from ``obstacles``.
    """
    chosen: Set[str] = set()
    extra = {}
    for space in layout.spaces:
        if space.kind != 'room' or f'room{space.index}' not in layout.nodes:
            continue
        stand, far = f'room{space.index}', f'room{space.index}_far'
        n = int(rng.integers(counts[0], counts[1] + 1))
        if n == 1:
            chosen.add(stand if rng.random() < 0.5 else far)
            continue
        chosen.update((stand, far))
        if n < 3:
            continue
        x0, y0, x1, y1 = space.rects[0]
        for _ in range(300):
            p = (float(rng.uniform(x0 + 0.8, x1 - 0.8)), float(rng.uniform(y0 + 0.8, y1 - 0.8)))
            if (min(math.dist(p, layout.nodes[stand]), math.dist(p, layout.nodes[far])) >= 1.2
                    and wall_distance(layout, p) >= 0.8 and box_distance(p, obstacles) >= 0.5):
                extra[far] = np.asarray(p)
                break
    return chosen, extra


def mapping_poses(layout: Layout, rng: np.random.Generator, spacing_m: float,
                  zigzag_m: float = 0.35, height_m: float = 1.6,
                  speed_m_s: float = 1.0, min_separation_m: float = 1.0,
                  room_panoramas: Optional[Tuple[int, int]] = None,
                  room_rng: Optional[np.random.Generator] = None,
                  obstacles: Sequence[Box] = ()) -> List[CameraPose]:
    """
    Panorama poses along :func:`mapping_tour_nodes`, in the order they are walked.

    Corridors (and the dead end) get a panorama every ``spacing_m`` on their
    first traversal, zig-zagging ``zigzag_m`` across the centre line; every
    room gets two (where a person stands and a point across the room), or,
    with ``room_panoramas`` (min, max), a number drawn from that range
    (``room_rng``; see :func:`_room_choices`; the third keeps 0.5 m from the
    ``obstacles``); the dead end one at its end. A pose closer than
    ``min_separation_m`` to an earlier one is dropped. The panorama looks
    along the walking direction (yaw) with a few degrees of wobble; stamps are
    the walking time at ``speed_m_s``.
    """
    chosen, extra = None, {}
    if room_panoramas is not None:
        chosen, extra = _room_choices(layout, room_rng if room_rng is not None else rng,
                                      room_panoramas, obstacles)
    nodes = mapping_tour_nodes(layout)
    samples: List[Tuple[np.ndarray, float, float, bool]] = []  # xy, heading, arc, zigzag
    walked = set()
    visited = {nodes[0]}
    arc = 0.0
    carry = spacing_m / 2.0  # corridor distance since the last corridor panorama
    for a, b in zip(nodes[:-1], nodes[1:]):
        pa, pb = np.asarray(layout.nodes[a]), np.asarray(layout.nodes[b])
        length = float(np.linalg.norm(pb - pa))
        heading = _polyline_heading(pa, pb)
        edge = frozenset((a, b))
        first = edge not in walked
        walked.add(edge)
        if _is_room_node(a) or _is_room_node(b):
            if b.startswith('room') and b not in visited and (chosen is None or b in chosen):
                samples.append((pb, heading, arc + length, False))
            if b in extra and b not in visited:
                samples.append((extra[b], heading, arc + length, False))
            carry = spacing_m / 2.0
        elif first:
            d = spacing_m - carry
            while d <= length + 1e-9:
                samples.append((pa + (pb - pa) * d / length, heading, arc + d, True))
                d += spacing_m
            carry = length - (d - spacing_m)
            if b == 'elevator' and b not in visited:
                samples.append((pb, heading, arc + length, False))
        else:
            carry = spacing_m / 2.0
        visited.add(b)
        arc += length
    poses: List[CameraPose] = []
    k = 0
    for p, heading, s, zigzag in samples:
        q = p
        if zigzag:
            normal = np.array([math.sin(math.radians(heading)), math.cos(math.radians(heading))])
            offset = zigzag_m * (1 if k % 2 == 0 else -1)
            k += 1
            for scale in (1.0, 0.5, 0.0):
                q = p + offset * scale * normal
                if wall_distance(layout, q) >= 0.45 or scale == 0.0:
                    break
        if any(math.dist(q, (o.x_m, o.y_m)) < min_separation_m for o in poses):
            continue
        poses.append(CameraPose(float(q[0]), float(q[1]),
                                height_m + float(rng.uniform(-0.03, 0.03)),
                                (heading + float(rng.uniform(-6.0, 6.0))) % 360.0,
                                stamp_s=round(s / speed_m_s, 3)))
    return poses


def query_points(layout: Layout, rng: np.random.Generator, count: int,
                 avoid: Sequence[Tuple[float, float]], clearance_m: float = 0.6,
                 min_separation_m: float = 2.0, min_avoid_m: float = 0.5,
                 max_avoid_m: Optional[float] = None,
                 obstacles: Sequence[Box] = ()) -> List[Tuple[float, float]]:
    """
    Draw test points in free space, away from walls, ``avoid`` points and each other.

    A point is at least ``clearance_m`` from walls and ``obstacles``, at
    least ``min_avoid_m`` from every ``avoid`` point and, with
    ``max_avoid_m``, at most that far from the nearest one.
    """
    rects = [(r, s.kind) for s in layout.spaces for r in s.rects]
    areas = np.array([(r[2] - r[0]) * (r[3] - r[1]) for r, _ in rects])
    points: List[Tuple[float, float]] = []
    for _ in range(20000):
        if len(points) == count:
            break
        x0, y0, x1, y1 = rects[int(rng.choice(len(rects), p=areas / areas.sum()))][0]
        p = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)))
        if wall_distance(layout, p) < clearance_m:
            continue
        if any(math.dist(p, a) < min_avoid_m for a in avoid):
            continue
        if any(math.dist(p, q) < min_separation_m for q in points):
            continue
        if not _inside_any(layout, p):
            continue
        if max_avoid_m is not None and min(math.dist(p, a) for a in avoid) > max_avoid_m:
            continue
        if obstacles and box_distance(p, obstacles) < clearance_m:
            continue
        points.append(p)
    return points


def _inside_any(layout: Layout, p: Tuple[float, float]) -> bool:
    return any(r[0] < p[0] < r[2] and r[1] < p[1] < r[3] for s in layout.spaces for r in s.rects)


def query_headings(layout: Layout, rng: np.random.Generator, xy: Tuple[float, float],
                   count: int, min_view_m: float = 2.5) -> List[float]:
    """``count`` headings spread round the circle, each looking at least ``min_view_m`` far."""
    start = float(rng.uniform(0.0, 360.0))
    headings = []
    for k in range(count):
        h0 = start + 360.0 * k / count + float(rng.uniform(-20.0, 20.0))
        best = h0
        for step in range(12):
            h = h0 + (30.0 * ((step + 1) // 2) * (1 if step % 2 else -1) if step else 0.0)
            if free_distance(layout, xy, h) >= min_view_m:
                best = h
                break
        headings.append(round(best % 360.0, 3))
    return headings


def choose_walk_route(layout: Layout, target_length_m: float) -> Tuple[str, str, List[str]]:
    """Two destinations whose shortest walking route is closest to ``target_length_m``."""
    graph = walking_graph(layout)
    best = None
    names = list(layout.destinations)
    for i, a in enumerate(names):
        lengths, paths = nx.single_source_dijkstra(graph, a.node, weight='weight')
        for b in names[i + 1:]:
            score = abs(lengths[b.node] - target_length_m)
            if best is None or score < best[0]:
                best = (score, a.name, b.name, paths[b.node])
    return best[1], best[2], best[3]


def walk_poses(layout: Layout, rng: np.random.Generator, node_path: Sequence[str],
               rate_hz: float, speed_m_s: float = 1.2, height_m: float = 1.45,
               turn_rate_deg_s: float = 120.0) -> List[CameraPose]:
    """
    Camera poses at ``rate_hz`` along a node path at walking speed.

    The heading turns towards the direction of travel at most
    ``turn_rate_deg_s``, with a little head sway; the camera bobs by 1 cm.
    """
    pts = np.array([layout.nodes[n] for n in node_path])
    seg = np.diff(pts, axis=0)
    keep = np.linalg.norm(seg, axis=1) > 1e-9
    pts = np.vstack([pts[:1], pts[1:][keep]])
    seg_len = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    n = int(math.floor(cum[-1] / speed_m_s * rate_hz)) + 1
    heading = _polyline_heading(pts[0], pts[1])
    sway_phase = float(rng.uniform(0, 2 * math.pi))
    poses = []
    for k in range(n):
        t = k / rate_hz
        s = min(t * speed_m_s, cum[-1])
        i = int(np.clip(np.searchsorted(cum, s, side='right') - 1, 0, len(seg_len) - 1))
        f = (s - cum[i]) / max(seg_len[i], 1e-12)
        p = pts[i] + f * (pts[i + 1] - pts[i])
        target = _polyline_heading(pts[i], pts[i + 1])
        diff = (target - heading + 180.0) % 360.0 - 180.0
        max_step = turn_rate_deg_s / rate_hz
        heading = (heading + max(-max_step, min(max_step, diff))) % 360.0
        sway = 2.0 * math.sin(2 * math.pi * 0.9 * t + sway_phase)
        bob = 0.01 * math.sin(2 * math.pi * 1.8 * t)
        poses.append(CameraPose(float(p[0]), float(p[1]), height_m + bob,
                                round((heading + sway) % 360.0, 4), stamp_s=round(t, 6)))
    return poses
