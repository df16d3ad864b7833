"""
The floor plan's walls as a motion constraint for the tracker (ROS map frame, metres).

A walker cannot pass through a wall: a particle whose move from one moment to
the next touches or crosses a boundary segment of the map is blocked. The
segments are the map's navigation boundaries (``boundaries_px``, the ones the
route planner keeps routes clear of), converted to metres through the floor-plan
frame; the exact segment test is :class:`unav_ros.navigation.segments.SegmentIndex`.
"""

from typing import Optional

import numpy as np

from unav_ros.geometry import FloorPlanFrame
from unav_ros.navigation.graph import as_boundaries
from unav_ros.navigation.segments import SegmentIndex


class Walls:
    """Boundary segments (N, 2, 2) in map metres and a fast crossing test."""

    def __init__(self, segments_m: np.ndarray) -> None:
        """Index ``segments_m`` (N, 2, 2) metres; N may be 0 (nothing is blocked)."""
        self.segments_m = as_boundaries(segments_m)
        self._index = SegmentIndex(self.segments_m, max_clearance=0.05)

    @classmethod
    def from_map(cls, boundaries_px: np.ndarray, frame: FloorPlanFrame) -> 'Walls':
        """Build from a map's floor-plan boundaries (pixels) and its pixel/metre frame."""
        b = as_boundaries(boundaries_px)
        return cls(frame.px_to_m(b.reshape(-1, 2)).reshape(-1, 2, 2))

    def __len__(self) -> int:
        """Return the number of wall segments."""
        return len(self.segments_m)

    def blocked(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """Tell, per move (rows of ``starts`` -> ``ends``, metres), whether it meets a wall."""
        starts = np.asarray(starts, np.float64).reshape(-1, 2)
        ends = np.asarray(ends, np.float64).reshape(-1, 2)
        if not len(self.segments_m):
            return np.zeros(len(starts), bool)
        moved = np.any(starts != ends, axis=1)
        out = np.zeros(len(starts), bool)
        if moved.any():
            out[moved] = ~self._index.is_clear(starts[moved], ends[moved], 0.0)
        return out


def walls_of_map(map_data) -> Optional[Walls]:
    """Return the walls of a loaded :class:`unav_ros.mapfile.MapData`; None without a plan."""
    if not map_data.meters_per_pixel or map_data.floorplan_size is None:
        return None
    frame = FloorPlanFrame(float(map_data.meters_per_pixel), int(map_data.floorplan_size[1]))
    return Walls.from_map(map_data.boundaries_px, frame)
