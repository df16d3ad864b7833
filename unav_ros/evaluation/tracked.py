"""
The tracked poses of an evaluation, scored beside the raw fixes.

In process, :class:`TrackedSamples` runs the runtime's tracker
(:class:`unav_ros.tracking.Tracker`, with the map's walls and default options)
over the localizer's results in frame order, exactly as ``localizer_node`` does;
through the nodes, the node's own ``unav/pose`` is paired instead
(:mod:`unav_ros.evaluation.through_nodes`). A frame counts as localized in the
tracked series only when the tracker believed its pose.
"""

from pathlib import Path
from typing import List, Optional, Union

from unav_ros.evaluation.metrics import Sample
from unav_ros.geometry import yaw_to_heading
from unav_ros.localization import LocalizationResult
from unav_ros.mapfile import load_map
from unav_ros.tracking import fix_from_result, Tracker, TrackerConfig, walls_of_map


class TrackedSamples:
    """Feed results in frame order; collect one tracked sample per raw sample."""

    def __init__(self, map_dir: Union[str, Path],
                 config: Optional[TrackerConfig] = None) -> None:
        """Track on ``map_dir``'s walls."""
        self.tracker = Tracker(config, walls_of_map(load_map(map_dir, with_features=False)))
        self.samples: List[Sample] = []

    def add(self, raw: Sample, result: LocalizationResult, stamp_s: float) -> Sample:
        """Track ``result`` (the localization behind ``raw``) and return its tracked sample."""
        fix = fix_from_result(result, stamp_s)
        pose = self.tracker.update(fix) if fix is not None else self.tracker.predict(stamp_s)
        believed = pose is not None and pose.believed and fix is not None
        sample = Sample(key=raw.key, point=raw.point, gt_x_m=raw.gt_x_m, gt_y_m=raw.gt_y_m,
                        gt_heading_deg=raw.gt_heading_deg, ok=believed,
                        reason='' if believed else (raw.reason or 'track not believed yet'),
                        stamp_ns=raw.stamp_ns, timings_ms=dict(raw.timings_ms))
        if believed:
            sample.x_m, sample.y_m = pose.x_m, pose.y_m
            sample.heading_deg = yaw_to_heading(pose.yaw)
        self.samples.append(sample)
        return sample
