"""
Errors of localizations against ground truth, and their statistics (ROS-free).

A :class:`Sample` is one evaluated frame: where the camera really was (map frame,
metres; floor-plan heading in degrees), what the localizer answered, and the stage
timings. Location error is the floor distance in metres (and feet), direction error
the smallest angle between the headings (:func:`unav_ros.geometry.heading_difference_deg`).

Shares ``within_*`` are taken over *all* samples: a failed localization counts as a
miss. Means, medians and p90 are over the localized samples only.
"""

from dataclasses import dataclass, field
import math
from typing import Dict, Iterable, List, Optional, Sequence

import numpy as np

from unav_ros.geometry import heading_difference_deg

M_PER_FT = 0.3048
WITHIN_M = 1.0
WITHIN_DEG = 10.0
# the localization benchmarks' (position m, heading deg) bins, e.g. Aachen / InLoc
POSE_BINS = ((0.25, 2.0), (0.5, 5.0), (1.0, 10.0))


def m_to_ft(value_m: Optional[float]) -> Optional[float]:
    """Metres to feet (None stays None)."""
    return None if value_m is None else float(value_m) / M_PER_FT


@dataclass
class Sample:
    """One evaluated frame: ground truth, the localizer's answer and its stage timings."""

    key: str
    point: str
    gt_x_m: float
    gt_y_m: float
    gt_heading_deg: float
    ok: bool
    reason: str = ''
    x_m: Optional[float] = None
    y_m: Optional[float] = None
    heading_deg: Optional[float] = None
    stamp_ns: Optional[int] = None
    timings_ms: Dict[str, float] = field(default_factory=dict)

    @property
    def localized(self) -> bool:
        """Tell whether the localizer gave a floor-plan position and heading."""
        return bool(self.ok and self.x_m is not None and self.y_m is not None
                    and self.heading_deg is not None)

    @property
    def location_error_m(self) -> Optional[float]:
        """Floor distance between estimate and truth (m), None when not localized."""
        if not self.localized:
            return None
        return math.hypot(self.x_m - self.gt_x_m, self.y_m - self.gt_y_m)

    @property
    def location_error_ft(self) -> Optional[float]:
        """Location error in feet."""
        return m_to_ft(self.location_error_m)

    @property
    def direction_error_deg(self) -> Optional[float]:
        """Smallest angle between estimated and true heading (deg), None when not localized."""
        if not self.localized:
            return None
        return heading_difference_deg(self.heading_deg, self.gt_heading_deg)


def distribution(values: Iterable[float]) -> Dict[str, Optional[float]]:
    """Mean, median, p90 and max of some values (all None when there are none)."""
    a = np.asarray([v for v in values if v is not None], dtype=np.float64)
    if not len(a):
        return {'mean': None, 'median': None, 'p90': None, 'max': None}
    return {'mean': float(a.mean()), 'median': float(np.median(a)),
            'p90': float(np.percentile(a, 90)), 'max': float(a.max())}


def _in_feet(stats: Dict[str, Optional[float]]) -> Dict[str, Optional[float]]:
    return {k: m_to_ft(v) for k, v in stats.items()}


def summarize(samples: Sequence[Sample], within_m: float = WITHIN_M,
              within_deg: float = WITHIN_DEG) -> Dict[str, object]:
    """
    Overall figures of a set of samples.

    :returns: ``count``, ``localized``, ``success_rate``, ``location_error_m`` and
        ``location_error_ft`` (mean, median, p90, max), ``direction_error_deg`` (same),
        ``within_m`` (share of all samples within ``within_m``), ``within_m_deg``
        (within ``within_m`` and ``within_deg``) and the thresholds used.
    """
    n = len(samples)
    loc = [s.location_error_m for s in samples if s.localized]
    ang = [s.direction_error_deg for s in samples if s.localized]
    near = sum(1 for s in samples if s.localized and s.location_error_m <= within_m)
    near_aligned = sum(1 for s in samples if s.localized and s.location_error_m <= within_m
                       and s.direction_error_deg <= within_deg)
    loc_stats = distribution(loc)
    return {
        'count': n, 'localized': len(loc), 'success_rate': len(loc) / n if n else None,
        'location_error_m': loc_stats, 'location_error_ft': _in_feet(loc_stats),
        'direction_error_deg': distribution(ang),
        'within_m': near / n if n else None, 'within_m_deg': near_aligned / n if n else None,
        'thresholds': {'within_m': within_m, 'within_deg': within_deg},
    }


def pose_shares(samples: Sequence[Sample],
                bins: Sequence[Sequence[float]] = POSE_BINS) -> Dict[str, Optional[float]]:
    """
    Share of all samples within each (metres, degrees) bin, position and heading both.

    :returns: e.g. ``{'0.25m_2deg': 0.8, '0.5m_5deg': 0.9, '1m_10deg': 0.93}`` (keys
        drop trailing zeros); None when there are no samples.
    """
    n = len(samples)
    out: Dict[str, Optional[float]] = {}
    for metres, degrees in bins:
        hits = sum(1 for s in samples if s.localized and s.location_error_m <= metres
                   and s.direction_error_deg <= degrees)
        out[f'{metres:g}m_{degrees:g}deg'] = hits / n if n else None
    return out


def points_in_order(samples: Sequence[Sample]) -> List[str]:
    """Test point ids in order of first appearance."""
    return list(dict.fromkeys(s.point for s in samples))


def per_point(samples: Sequence[Sample]) -> List[Dict[str, object]]:
    """
    One row per test point: its position and the mean errors of its localized frames.

    ``location_error_m`` / ``_ft`` / ``direction_error_deg`` are None when none of the
    point's frames was localized.
    """
    rows = []
    for point in points_in_order(samples):
        group = [s for s in samples if s.point == point]
        done = [s for s in group if s.localized]
        loc = distribution(s.location_error_m for s in done)['mean']
        rows.append({
            'point': point, 'gt_x_m': float(np.mean([s.gt_x_m for s in group])),
            'gt_y_m': float(np.mean([s.gt_y_m for s in group])), 'frames': len(group),
            'localized': len(done), 'location_error_m': loc, 'location_error_ft': m_to_ft(loc),
            'direction_error_deg': distribution(s.direction_error_deg for s in done)['mean'],
        })
    return rows


def stage_latency(samples: Sequence[Sample]) -> Dict[str, Dict[str, float]]:
    """Per stage (in order of first appearance): median, p90 and mean time in ms, and count."""
    stages: Dict[str, List[float]] = {}
    for s in samples:
        for name, ms in s.timings_ms.items():
            stages.setdefault(name, []).append(float(ms))
    out = {}
    for name, values in stages.items():
        a = np.asarray(values)
        out[name] = {'median_ms': float(np.median(a)), 'p90_ms': float(np.percentile(a, 90)),
                     'mean_ms': float(a.mean()), 'n': int(len(a))}
    return out


def group_points_by_position(positions_m: Sequence[Sequence[float]],
                             tolerance_m: float = 0.05) -> List[str]:
    """
    Name test points by ground-truth position: frames within ``tolerance_m`` share one.

    A frame joins the first earlier point within the tolerance; ids are ``p000``,
    ``p001``... in order of first appearance.
    """
    centres: List[np.ndarray] = []
    ids = []
    for p in positions_m:
        p = np.asarray(p, dtype=np.float64)
        match = next((i for i, c in enumerate(centres)
                      if np.linalg.norm(c - p) <= tolerance_m), None)
        if match is None:
            centres.append(p)
            match = len(centres) - 1
        ids.append(f'p{match:03d}')
    return ids
