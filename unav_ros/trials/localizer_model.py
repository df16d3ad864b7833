"""
A model of the localizer for fast closed-loop trials: how often it answers and how far off.

The real trial (:mod:`unav_ros.trials.runner`) renders every frame and localizes it
through ``localizer_node``: about six minutes per trial on this CPU. Guidance is
developed faster against this model (``unav trial --localizer model``, seconds per
trial), which draws each frame's fix from what the real localizer did in the
closed-loop trials, by the depth of the wall straight ahead of the camera (the
centre ray). Measured on the three trials of ``unav trial --seed 0 --n 3 --map full``
(560 frames; pose released to the planner / its error):

==============  ========  ===============  ==================
depth ahead     released  error median     error p90
==============  ========  ===============  ==================
< 0.5 m         5 %       2.0 m            2.2 m
0.5 - 1 m       20 %      0.41 m           0.62 m
1 - 1.5 m       76 %      0.60 m           2.7 m
1.5 - 2.5 m     98 %      0.35 m           1.5 m
>= 2.5 m        99 %      0.04 - 0.05 m    0.3 m
==============  ========  ===============  ==================

A camera facing a plain wall at arm's length sees too little to localize; a third
of those trials' frames were such views, after the traveller walked into a wall.
The model's fixes go through the real tracker, so an outlier is gated as it would
be. It is a model: the figures that count come from the real nodes.
"""

from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

import numpy as np


@dataclass(frozen=True)
class Band:
    """Fixes of frames whose wall ahead is nearer than ``below_m``."""

    below_m: float
    answer: float          # probability that the frame localizes
    sigma_m: float         # position error per axis of a good fix
    outlier: float         # probability that a fix is an outlier
    outlier_m: Tuple[float, float] = (1.0, 3.0)   # an outlier's distance, uniform


#: The measured bands of the module docstring (last: any depth).
BANDS = (Band(0.5, 0.05, 0.4, 0.8), Band(1.0, 0.2, 0.3, 0.1), Band(1.5, 0.76, 0.3, 0.3),
         Band(2.5, 0.98, 0.25, 0.15), Band(math.inf, 0.99, 0.04, 0.04))
#: A localizer that answers every frame with the true pose: guidance alone is judged.
PERFECT = (Band(math.inf, 1.0, 0.0, 0.0),)


@dataclass
class LocalizerModel:
    """Draws fixes for camera poses in a building of wall segments (map metres)."""

    walls_m: np.ndarray
    rng: np.random.Generator
    bands: Sequence[Band] = BANDS
    sigma_yaw_deg: float = 1.0
    outlier_yaw_deg: float = 15.0
    reported_sigma_m: float = 0.1   # the covariance a PnP fix reports

    def __post_init__(self) -> None:
        self.walls_m = np.asarray(self.walls_m, np.float64).reshape(-1, 2, 2)

    def band(self, depth_m: float) -> Band:
        """Return the band of a frame whose wall ahead is ``depth_m`` away."""
        return next(b for b in self.bands if depth_m < b.below_m)

    def localize(self, x_m: float, y_m: float, heading_deg: float
                 ) -> Optional[Tuple[float, float, float]]:
        """Return a fix ``(x_m, y_m, heading_deg)`` of the true pose, or None (no answer)."""
        band = self.band(view_depth_m(self.walls_m, x_m, y_m, heading_deg))
        rng = self.rng
        if rng.random() >= band.answer:
            return None
        if rng.random() < band.outlier:
            r = rng.uniform(*band.outlier_m)
            a = rng.uniform(0.0, 2.0 * math.pi)
            return (x_m + r * math.cos(a), y_m + r * math.sin(a),
                    heading_deg + rng.normal(0.0, self.outlier_yaw_deg))
        dx, dy = rng.normal(0.0, band.sigma_m, 2)
        return x_m + dx, y_m + dy, heading_deg + rng.normal(0.0, self.sigma_yaw_deg)


def view_depth_m(walls_m: np.ndarray, x_m: float, y_m: float, heading_deg: float) -> float:
    """
    Return the distance to the first wall along a floor-plan heading (inf: none).

    Headings are the floor plan's (0 = +x, clockwise): the ray is ``(cos h, -sin h)``.
    """
    h = math.radians(heading_deg)
    u = np.array([math.cos(h), -math.sin(h)])
    a, d = walls_m[:, 0], walls_m[:, 1] - walls_m[:, 0]
    w = a - np.array([x_m, y_m])
    den = u[0] * d[:, 1] - u[1] * d[:, 0]
    ok = np.abs(den) > 1e-12
    den = np.where(ok, den, 1.0)
    t = (w[:, 0] * d[:, 1] - w[:, 1] * d[:, 0]) / den
    s = (w[:, 0] * u[1] - w[:, 1] * u[0]) / den
    hit = ok & (t > 0) & (s >= 0) & (s <= 1)
    return float(t[hit].min()) if hit.any() else math.inf
