"""
``unav bench floorplan``: boundary extraction and the navigation graph against the known walls.

For each building seed, size and plan style (``clean``: today's synthetic plan;
``architect``: :mod:`unav_ros.sim.plan_architect`, with windows, swings, text and
fixtures), the plan is drawn, its boundaries extracted as ``unav map build`` does
(:func:`unav_ros.mapping.boundaries.extract_boundaries`) and the navigation graph
built over the mapping panoramas' positions and the door waypoints
(:func:`unav_ros.mapping.pipeline.graph_over_positions`, the map's rule). Reported:

* wall recall (share of the ground-truth walls' length within ``--tolerance``
  of an extracted segment) and precision (share of the extracted length within
  it of a true wall); door openings are not walls, windows are;
* components of the planner's graph (the map's graph plus the corner waypoints
  :class:`unav_ros.navigation.route.RoutePlanner` adds) that hold a panorama,
  and of the map's stored graph; destinations tied to no position (none sees them) and
  destination pairs with no route;
* edges of those components outside the building (a point of the edge outside
  every space) and through a wall (crossing a true wall);
* the extraction time.

No images are rendered: the layout, its plan and the panorama positions are
what ``unav sim`` draws for the same seed (default options).
"""

import argparse
import itertools
import math
from pathlib import Path
import time
from typing import Dict, List, Optional

import networkx as nx
import numpy as np

STYLES = ('clean', 'architect')
COLUMNS = ('style', 'size', 'seed', 'segments', 'recall', 'precision', 'components',
           'stored_components',
           'untied', 'no_route', 'outside', 'through_wall', 'extract_s')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``unav bench floorplan``."""
    parser.add_argument('--seeds', type=int, nargs='+', default=[0, 1, 2, 3, 4],
                        help='building seeds (default 0-4)')
    parser.add_argument('--sizes', nargs='+', choices=('small', 'medium'), default=['small'],
                        help='building sizes (default small)')
    parser.add_argument('--styles', nargs='+', choices=STYLES, default=list(STYLES),
                        help='plan styles (default both)')
    parser.add_argument('--tolerance', type=float, default=0.1, metavar='M',
                        help='distance within which a segment matches a wall (default 0.1 m)')
    parser.add_argument('--out', type=Path, default=None,
                        help='write each plan with its extracted boundaries and graph (PNG)')


def ground_truth_walls_px(layout, frame) -> np.ndarray:
    """Return the layout's solid walls (door lintels left out) in plan pixels, (N, 2, 2)."""
    walls = [(w.p0, w.p1) for w in layout.walls if w.door < 0]
    return frame.m_to_px(np.asarray(walls, np.float64).reshape(-1, 2)).reshape(-1, 2, 2)


def _inside(layout, pts_m: np.ndarray, tol_m: float = 0.05) -> np.ndarray:
    inside = np.zeros(len(pts_m), bool)
    for space in layout.spaces:
        for x0, y0, x1, y1 in space.rects:
            inside |= ((pts_m[:, 0] >= x0 - tol_m) & (pts_m[:, 0] <= x1 + tol_m)
                       & (pts_m[:, 1] >= y0 - tol_m) & (pts_m[:, 1] <= y1 + tol_m))
    return inside


def check_plan(layout, frame, segments_px: np.ndarray, positions_px: Dict[str, tuple],
               clearance_m: float = 0.25, max_edge_m: Optional[float] = 12.0,
               tolerance_m: float = 0.1) -> Dict:
    """Score extracted boundaries and the graph they give against the layout (see above)."""
    from unav_ros.mapping.boundaries import coverage
    from unav_ros.mapping.destinations import nearest_visible
    from unav_ros.mapping.pipeline import graph_over_positions
    from unav_ros.navigation.segments import segments_intersect
    from unav_ros.navigation.waypoints import add_corner_waypoints

    mpp = layout.spec.meters_per_pixel
    truth = ground_truth_walls_px(layout, frame)
    segs = np.asarray(segments_px, np.float64).reshape(-1, 2, 2)
    tol_px = tolerance_m / mpp
    stored = graph_over_positions(positions_px, segs, mpp, clearance_m, max_edge_m)
    graph = add_corner_waypoints(stored, segs, mpp)
    used = [c for c in nx.connected_components(graph) if any(n in positions_px for n in c)]
    graph = graph.subgraph(set().union(*used)) if used else graph
    names = list(positions_px)
    centres = np.array([positions_px[n] for n in names])
    tied = {}
    for d in layout.destinations:
        k = nearest_visible(frame.m_to_px(np.asarray(d.xy)), centres, segs)
        tied[d.name] = names[k] if k >= 0 else None
    component = {n: i for i, c in enumerate(nx.connected_components(graph)) for n in c}
    no_route = sum(1 for a, b in itertools.combinations(tied.values(), 2)
                   if a is None or b is None or component[a] != component[b])
    outside = through = 0
    for u, v in graph.edges:
        a = np.array([graph.nodes[u]['x_px'], graph.nodes[u]['y_px']])
        b = np.array([graph.nodes[v]['x_px'], graph.nodes[v]['y_px']])
        n = max(2, int(math.ceil(np.linalg.norm(b - a) * mpp / 0.1)) + 1)
        pts = frame.px_to_m(a + np.linspace(0, 1, n)[:, None] * (b - a))
        outside += int(not _inside(layout, pts).all())
        through += int(segments_intersect(np.repeat(a[None], len(truth), 0),
                                          np.repeat(b[None], len(truth), 0),
                                          truth[:, 0], truth[:, 1]).any())
    return {'segments': len(segs), 'recall': coverage(truth, segs, tol_px),
            'precision': coverage(segs, truth, tol_px),
            'components': len(used),
            'stored_components': nx.number_connected_components(stored),
            'untied': sum(1 for v in tied.values() if v is None), 'no_route': no_route,
            'outside': outside, 'through_wall': through, 'graph': graph}


def panorama_positions_px(layout, frame, seed: int, size: str) -> Dict[str, tuple]:
    """Return the mapping panoramas' floor-plan positions, as ``unav sim`` places them."""
    from unav_ros.sim.generate import mapping_walk
    from unav_ros.sim.options import SimOptions
    poses = mapping_walk(layout, seed, size, SimOptions())
    return {f'frame_{k:04d}': tuple(frame.m_to_px([p.x_m, p.y_m]).tolist())
            for k, p in enumerate(poses)}


def measure(seed: int, size: str, style: str, tolerance_m: float = 0.1) -> Dict:
    """Draw, extract and check one plan; the row of the table plus the plan and boundaries."""
    from unav_ros.mapping.boundaries import extract_boundaries
    from unav_ros.sim.floorplan import draw_floorplan, plan_frame
    from unav_ros.sim.layout import generate_layout
    layout = generate_layout(seed, size)
    frame = plan_frame(layout)
    plan = draw_floorplan(layout, style=style, seed=seed)
    t0 = time.perf_counter()
    segs = extract_boundaries(plan, meters_per_pixel=layout.spec.meters_per_pixel)
    elapsed = time.perf_counter() - t0
    row = check_plan(layout, frame, segs, panorama_positions_px(layout, frame, seed, size),
                     tolerance_m=tolerance_m)
    row.update(style=style, size=size, seed=seed, extract_s=elapsed, plan=plan,
               boundaries=segs)
    return row


def _picture(row: Dict) -> np.ndarray:
    import cv2
    img = cv2.cvtColor(row['plan'], cv2.COLOR_GRAY2BGR)
    img = (0.5 * img + 127).astype(np.uint8)
    g = row['graph']
    for u, v in g.edges:
        a = (int(g.nodes[u]['x_px']), int(g.nodes[u]['y_px']))
        b = (int(g.nodes[v]['x_px']), int(g.nodes[v]['y_px']))
        cv2.line(img, a, b, (60, 180, 60), 1, cv2.LINE_AA)
    for s in row['boundaries']:
        cv2.line(img, tuple(np.round(s[0]).astype(int)), tuple(np.round(s[1]).astype(int)),
                 (0, 0, 230), 2, cv2.LINE_AA)
    return img


def _fmt(row: Dict) -> List[str]:
    return [row['style'], row['size'], str(row['seed']), str(row['segments']),
            f"{row['recall']:.3f}", f"{row['precision']:.3f}", str(row['components']),
            str(row['stored_components']),
            str(row['untied']), str(row['no_route']), str(row['outside']),
            str(row['through_wall']), f"{row['extract_s']:.2f}"]


def run(args: argparse.Namespace) -> int:
    """Run ``unav bench floorplan``: one row per plan, then the worst per style and size."""
    rows = []
    print(' | '.join(COLUMNS))
    for style in args.styles:
        for size in args.sizes:
            for seed in args.seeds:
                row = measure(seed, size, style, args.tolerance)
                rows.append(row)
                print(' | '.join(_fmt(row)), flush=True)
                if args.out is not None:
                    import cv2
                    args.out.mkdir(parents=True, exist_ok=True)
                    cv2.imwrite(str(args.out / f'{style}-{size}-seed{seed}.png'), _picture(row))
    print('worst over seeds:')
    for style in args.styles:
        for size in args.sizes:
            group = [r for r in rows if r['style'] == style and r['size'] == size]
            times = np.array([r['extract_s'] for r in group])
            print(f"  {style} {size}: recall min {min(r['recall'] for r in group):.3f}, "
                  f"precision min {min(r['precision'] for r in group):.3f}, components max "
                  f"{max(r['components'] for r in group)}, destination pairs with no route "
                  f"{sum(r['no_route'] for r in group)}, edges outside "
                  f"{sum(r['outside'] for r in group)}, through a wall "
                  f"{sum(r['through_wall'] for r in group)}, extraction median "
                  f'{np.median(times):.2f} s p90 {np.percentile(times, 90):.2f} s')
    return 0
