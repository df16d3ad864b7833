"""Tracking: one believed pose of the traveller over time (ROS-free)."""

from unav_ros.tracking.fixes import fix_from_result, make_fix, prior_of
from unav_ros.tracking.tracker import Fix, TrackedPose, Tracker, TrackerConfig
from unav_ros.tracking.walls import Walls, walls_of_map

__all__ = ['Fix', 'fix_from_result', 'make_fix', 'prior_of', 'TrackedPose', 'Tracker',
           'TrackerConfig', 'Walls', 'walls_of_map']
