"""
A route planner over a map directory (through :mod:`unav_ros.mapfile`).

The destinations of the map become :class:`~unav_ros.navigation.route.Place`
objects: their graph node is the reference position of their view, and the
heading of that view (the direction the map-maker looked at the place) gives
the side announced on arrival.
"""

from dataclasses import dataclass
import logging
import math
from pathlib import Path
from typing import List, Union

from unav_ros import mapfile
from unav_ros.geometry import FloorPlanFrame
from unav_ros.navigation.route import COMFORT_M, Place, RoutePlanner

LOG = logging.getLogger(__name__)


@dataclass
class MapPlanner:
    """A loaded map's planner, its pixel/metre frame and every destination."""

    planner: RoutePlanner
    frame: FloorPlanFrame
    places: List[Place]
    map_dir: Path


def places_of(data: mapfile.MapData) -> List[Place]:
    """Return the map's destinations as places (those whose view is not a graph node skipped)."""
    places = []
    for d in data.destinations:
        node = data.graph_node(d.view)
        if node not in data.graph:
            LOG.warning('destination %r: reference position %r is not on the navigable graph; '
                        'it cannot be routed to', d.name, node)
            continue
        facing = float(data.views.headings_deg[data.views.index(d.view)])
        places.append(Place(d.name, node, float(d.x_px), float(d.y_px),
                            facing if math.isfinite(facing) else None))
    return places


def load_map_planner(map_dir: Union[str, Path], comfort_m: float = COMFORT_M) -> MapPlanner:
    """
    Load a map directory for navigation (no local features are read).

    ``comfort_m``: routes keep this far from walls where they can
    (:class:`RoutePlanner`; 0: routes pulled taut round corners).

    :raises mapfile.MapError: the map is missing or damaged, or has no floor
        plan, scale or navigable graph.
    """
    data = mapfile.load_map(map_dir, with_features=False)
    root = Path(map_dir)
    if data.meters_per_pixel is None or data.floorplan_size is None:
        raise mapfile.MapError(f'{root}: the map has no floor plan and scale; navigation needs '
                               'them (build it with --floorplan and --meters-per-pixel)')
    if data.graph.number_of_nodes() == 0:
        raise mapfile.MapError(f'{root}: the map has no navigable graph; rebuild navigation '
                               'with `unav map`')
    places = places_of(data)
    planner = RoutePlanner(data.graph, data.boundaries_px, data.meters_per_pixel, places,
                           comfort_m=comfort_m)
    frame = FloorPlanFrame(data.meters_per_pixel, int(data.floorplan_size[1]))
    LOG.info('navigation map %s: %d reference positions, %d edges, %d destinations', root,
             data.graph.number_of_nodes(), data.graph.number_of_edges(), len(places))
    return MapPlanner(planner, frame, places, root)
