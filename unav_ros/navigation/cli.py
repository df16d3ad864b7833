"""
``unav route``: plan a route on a map and print it with its spoken instructions.

``unav route --map MAPDIR --from X_PX,Y_PX --heading DEG --to NAME [--json]``
prints the route (floor-plan pixels and map metres), its length and the
instructions; ``unav route --map MAPDIR --list`` lists the destinations.
"""

import argparse
import json
import math
import sys
from typing import Any, Dict, Tuple

from unav_ros import mapfile
from unav_ros.navigation import wording
from unav_ros.navigation.instructions import spoken_steps
from unav_ros.navigation.map_planner import load_map_planner, MapPlanner
from unav_ros.navigation.route import Route, RouteError


def _point(text: str) -> Tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(','))
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected X_PX,Y_PX, got {text!r}') from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f'coordinates must be finite, got {text!r}')
    return x, y


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``unav route`` options."""
    parser.add_argument('--map', required=True, help='map directory')
    parser.add_argument('--list', action='store_true', help='list the destinations and exit')
    parser.add_argument('--from', dest='start', type=_point, metavar='X_PX,Y_PX',
                        help='start position in floor-plan pixels')
    parser.add_argument('--heading', type=float, default=0.0,
                        help='traveller heading, degrees clockwise from image right (default 0)')
    parser.add_argument('--to', dest='destination', metavar='NAME', help='destination name')
    parser.add_argument('--units', choices=wording.UNITS, default='feet',
                        help='spoken distance units (default feet)')
    parser.add_argument('--json', action='store_true', help='print JSON')


def route_json(route: Route, mp: MapPlanner, heading_deg: float, steps) -> Dict[str, Any]:
    """Return the JSON form of a route: points in pixels and metres, length, instructions."""
    metres = mp.frame.px_to_m(route.points_px)
    return {
        'destination': route.place.name,
        'start': {'x_px': float(route.points_px[0][0]), 'y_px': float(route.points_px[0][1]),
                  'heading_deg': float(heading_deg)},
        'length_m': round(route.length_m, 3),
        'length_ft': round(route.length_m * wording.FEET_PER_METER, 1),
        'points': [{'node': node, 'x_px': round(float(p[0]), 2), 'y_px': round(float(p[1]), 2),
                    'x_m': round(float(m[0]), 3), 'y_m': round(float(m[1]), 3)}
                   for node, p, m in zip(route.nodes, route.points_px, metres)],
        'instructions': list(steps),
    }


def run(args: argparse.Namespace) -> int:
    """Run ``unav route``."""
    try:
        mp = load_map_planner(args.map)
    except mapfile.MapError as exc:
        print(f'unav route: {exc}', file=sys.stderr)
        return 2
    if args.list:
        rows = [{'name': p.name, 'x_px': p.x_px, 'y_px': p.y_px, 'node': p.node}
                for p in mp.places]
        if args.json:
            print(json.dumps(rows, indent=2))
        else:
            for r in rows:
                print(f"{r['name']}\t{r['x_px']:.1f},{r['y_px']:.1f}")
        return 0
    if args.start is None or args.destination is None:
        print('unav route: give --from X_PX,Y_PX and --to NAME (or --list)', file=sys.stderr)
        return 2
    try:
        route = mp.planner.plan(args.start, args.destination)
    except RouteError as exc:
        text = wording.unknown_destination(args.destination, exc.suggestions) \
            if exc.reason == 'unknown_destination' else wording.unreachable(args.destination)
        print(f'unav route: {text} ({exc})', file=sys.stderr)
        return 1
    steps = spoken_steps(route, args.heading, args.units, is_clear=mp.planner.is_clear)
    out = route_json(route, mp, args.heading, steps)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"Route to {out['destination']}: {out['length_m']:.1f} m ({out['length_ft']:.0f} ft), "
          f"{len(out['points'])} points")
    for i, p in enumerate(out['points']):
        print(f"  {p['x_px']:8.1f} {p['y_px']:8.1f} px  {p['x_m']:7.2f} {p['y_m']:7.2f} m"
              f"  {p['node'] or ('(start)' if i == 0 else '')}")
    print('Instructions:')
    for i, step in enumerate(steps, 1):
        print(f'  {i}. {step}')
    return 0
