"""
Routes on the synthetic building (``unav_ros.sim``) against its true wall geometry.

The reference positions are the sim's mapping-walk panoramas and the boundaries
are its full-height walls. The true shortest walkable path is computed
independently on a fine occupancy grid (5 cm cells, free where at least
``INFLATE_M`` from every wall) with 16-connected Dijkstra (scipy csgraph), which
overestimates Euclidean lengths by at most ~2.7%.
"""

import itertools

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from unav_ros.navigation.graph import build_navigable_graph
from unav_ros.navigation.route import COMFORT_M, Place, RoutePlanner
from unav_ros.navigation.segments import segment_segment_distance

CLEARANCE_M = 0.25
INFLATE_M = 0.2
CELL_M = 0.05
MOVES = [(1, 0), (0, 1), (1, 1), (1, -1), (1, 2), (2, 1), (1, -2), (2, -1)]


def _wall_distance_grid(walls_m, shape):
    """Exact distance (m) from each cell centre to the nearest wall, by brute force."""
    ys, xs = np.mgrid[0:shape[0], 0:shape[1]]
    p = np.stack([(xs.ravel() + 0.5) * CELL_M, (ys.ravel() + 0.5) * CELL_M], axis=1)
    best = np.full(len(p), np.inf)
    for a, b in walls_m:
        ab = b - a
        t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(p - (a + t[:, None] * ab), axis=1))
    return best.reshape(shape)


def _grid_graph(free):
    """Return the 16-connected grid graph over free cells, edge lengths in metres."""
    h, w = free.shape
    idx = np.arange(h * w).reshape(h, w)
    rows, cols, vals = [], [], []
    for dy, dx in MOVES:
        y0, y1 = max(0, -dy), min(h, h - dy)
        x0, x1 = max(0, -dx), min(w, w - dx)
        a = idx[y0:y1, x0:x1]
        b = idx[y0 + dy:y1 + dy, x0 + dx:x1 + dx]
        ok = free[y0:y1, x0:x1] & free[y0 + dy:y1 + dy, x0 + dx:x1 + dx]
        rows.append(a[ok])
        cols.append(b[ok])
        vals.append(np.full(ok.sum(), np.hypot(dx, dy) * CELL_M))
    r, c, v = (np.concatenate(x) for x in (rows, cols, vals))
    n = h * w
    return coo_matrix((np.concatenate([v, v]), (np.concatenate([r, c]), np.concatenate([c, r]))),
                      shape=(n, n)).tocsr()


def small_building():
    """Return the small sim layout (seed 0) as walls, reference positions and destinations."""
    from unav_ros.sim.floorplan import plan_frame
    from unav_ros.sim.layout import generate_layout
    from unav_ros.sim.trajectories import mapping_poses
    layout = generate_layout(0, 'small')
    frame = plan_frame(layout)
    walls_m = np.array([[w.p0, w.p1] for w in layout.walls if w.z0 <= 0.0])  # lintels: no
    poses = mapping_poses(layout, np.random.default_rng(0), spacing_m=3.5)  # as 'small'
    refs_m = np.array([[p.x_m, p.y_m] for p in poses])
    dests = [(d.name, int(np.argmin(np.linalg.norm(refs_m - d.xy, axis=1))))
             for d in layout.destinations]
    return {'layout': layout, 'frame': frame, 'walls_m': walls_m, 'refs_m': refs_m,
            'dests': dests}


@pytest.fixture(scope='module')
def building():
    """Return :func:`small_building`, made once for this module."""
    return small_building()


@pytest.mark.parametrize('comfort_m, worst, median', [(0.0, 1.1, 1.05), (COMFORT_M, 1.15, 1.08)])
def test_routes_between_all_destinations_are_wall_free_and_near_shortest(building, comfort_m,
                                                                         worst, median):
    """
    Every destination pair has a route; it never crosses a wall; near the true shortest.

    Taut routes are within 1.1x of it; comfortable ones, which keep 0.6 m from the walls
    where they can, within 1.15x.
    """
    frame, walls_m, refs_m = building['frame'], building['walls_m'], building['refs_m']
    refs_px = frame.m_to_px(refs_m)
    walls_px = frame.m_to_px(walls_m)
    ids = [f'pano{i:03d}' for i in range(len(refs_px))]
    graph = build_navigable_graph(dict(zip(ids, map(tuple, refs_px))), walls_px,
                                  frame.meters_per_pixel, clearance_m=CLEARANCE_M)
    places = [Place(name, ids[i], *refs_px[i]) for name, i in building['dests']]
    planner = RoutePlanner(graph, walls_px, frame.meters_per_pixel, places, comfort_m=comfort_m)

    # The independent ground truth: grid shortest paths in metres (floor frame, y up).
    layout = building['layout']
    shape = (int(np.ceil(layout.depth_m / CELL_M)), int(np.ceil(layout.width_m / CELL_M)))
    free = _wall_distance_grid(walls_m, shape) >= INFLATE_M
    cell_of = [int(np.floor(refs_m[i, 1] / CELL_M)) * shape[1] +
               int(np.floor(refs_m[i, 0] / CELL_M)) for _, i in building['dests']]
    assert all(free.ravel()[c] for c in cell_of)
    truth = dijkstra(_grid_graph(free), indices=cell_of)[:, cell_of]

    ratios = []
    for (a, (name_a, ia)), (b, (name_b, ib)) in itertools.permutations(
            enumerate(building['dests']), 2):
        route = planner.plan(refs_px[ia], name_b)
        p = frame.px_to_m(route.points_px)
        n = len(walls_m)
        gap = segment_segment_distance(
            np.repeat(p[:-1], n, 0), np.repeat(p[1:], n, 0),
            np.tile(walls_m[:, 0], (len(p) - 1, 1)), np.tile(walls_m[:, 1], (len(p) - 1, 1)))
        assert gap.min() >= CLEARANCE_M - 1e-6, f'{name_a} -> {name_b} comes within ' \
            f'{gap.min():.3f} m of a wall'
        assert np.isfinite(truth[a, b])
        # The grid path snaps both ends to cell centres: allow half a cell diagonal each.
        ratios.append(route.length_m / (truth[a, b] + np.sqrt(2) * CELL_M))
        assert ratios[-1] <= worst, f'{name_a} -> {name_b}: {route.length_m:.2f} m vs ' \
            f'true {truth[a, b]:.2f} m'
    assert len(ratios) == len(places) * (len(places) - 1) >= 90
    assert np.median(ratios) < median
