"""
Prior-guided retrieval: where a tracker expects the camera, as a gate on the map's views.

With a :class:`Prior` (predicted position and heading, with their standard
deviations), :func:`gate_views` keeps only the reference views whose floor position
lies within ``sigmas * sigma_m + margin_m`` of the predicted position and whose
heading lies within ``max_yaw_deg + sigmas * sigma_yaw`` of the predicted heading;
:func:`rank_candidates` orders those by global-descriptor distance (UNav Eq. 2, the
same distance as unguided retrieval). So the ranking uses both: the prior decides
which views can be candidates, the descriptor which of them come first. Within a
few metres the descriptor, not the distance, predicts how many matches a view gives
(a view 2 m back that sees the same wall matches as well as one 10 cm away), which
is why the distance is a gate rather than a weight.
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np


@dataclass(frozen=True)
class Prior:
    """
    A predicted camera pose in the ROS ``map`` frame (REP-103).

    ``x_m, y_m``: metres, the frame of ``LocalizationResult.x_m / y_m``; ``yaw``: rad,
    counter-clockwise from +x, as ``LocalizationResult.yaw`` (None: heading unknown, no
    heading gate); ``sigma_m``: position standard deviation (m); ``sigma_yaw``: heading
    standard deviation (rad).
    """

    x_m: float
    y_m: float
    yaw: Optional[float] = None
    sigma_m: float = 0.5
    sigma_yaw: float = math.radians(15.0)

    def __post_init__(self) -> None:
        """Check the values; raise ValueError naming the bad one."""
        for name in ('x_m', 'y_m'):
            if not math.isfinite(float(getattr(self, name))):
                raise ValueError(f'prior {name} must be finite, got {getattr(self, name)}')
        if self.yaw is not None and not math.isfinite(float(self.yaw)):
            raise ValueError(f'prior yaw must be finite or None, got {self.yaw}')
        for name in ('sigma_m', 'sigma_yaw'):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'prior {name} must be > 0, got {getattr(self, name)}')

    @classmethod
    def from_result(cls, result, sigma_m: float = 0.5,
                    sigma_yaw: float = math.radians(15.0)) -> Optional['Prior']:
        """Return the prior a localization result gives (None when it has no map position)."""
        if result is None or not result.ok or result.x_m is None or result.y_m is None:
            return None
        return cls(float(result.x_m), float(result.y_m),
                   None if result.yaw is None else float(result.yaw), sigma_m, sigma_yaw)


def yaw_difference(a: np.ndarray, b: float) -> np.ndarray:
    """Absolute angle between yaws ``a`` (array) and ``b``, in [0, pi]."""
    d = np.asarray(a, np.float64) - float(b)
    return np.abs((d + math.pi) % (2.0 * math.pi) - math.pi)


def gate_views(prior: Prior, positions_m: np.ndarray, yaws: np.ndarray, sigmas: float,
               margin_m: float, max_yaw_deg: float) -> np.ndarray:
    """
    Return the rows of the views the prior allows, in row order.

    :param positions_m: (N, 2) views' floor positions, map frame metres.
    :param yaws: (N,) views' map-frame yaws (rad).
    """
    xy = np.asarray(positions_m, np.float64).reshape(-1, 2)
    radius = float(sigmas) * prior.sigma_m + float(margin_m)
    keep = np.hypot(xy[:, 0] - prior.x_m, xy[:, 1] - prior.y_m) <= radius
    if prior.yaw is not None:
        limit = math.radians(float(max_yaw_deg)) + float(sigmas) * prior.sigma_yaw
        if limit < math.pi:
            keep &= yaw_difference(yaws, prior.yaw) <= limit
    return np.flatnonzero(keep).astype(np.int64)


def rank_candidates(rows: np.ndarray, sq_distances: np.ndarray, k: int) -> np.ndarray:
    """Return the ``k`` rows of smallest descriptor distance, nearest first (ties: row order)."""
    rows = np.asarray(rows, np.int64)
    order = np.argsort(np.asarray(sq_distances, np.float64), kind='stable')
    return rows[order[:max(0, int(k))]]
