"""
A model of the localizer for fast closed-loop trials: how often it answers and how far off.

The real trial (:mod:`unav_ros.trials.runner`) renders every frame and localizes it
through ``localizer_node``: about six minutes per trial on this CPU. Guidance is
developed faster against this model (``unav trial --localizer model``, seconds per
trial), which draws each frame's fix from what the real localizer did in the
closed-loop trials, by the depth of the wall straight ahead of the camera (the
centre ray). Measured on the 18 node trials of stop 37 (``unav trial --seed 0 --n 6
--map default``, three code versions of that stop, 3,338 frames; the fix of every
frame against the true pose; an outlier is more than 1 m off):

============  ========  ==========  ============  ===========  =================
depth ahead   answered  outliers    good: error   PnP inliers  outliers: how far
              (a fix)   (of fixes)  median        good / out   (10-90 %)
============  ========  ==========  ============  ===========  =================
< 0.5 m       49 %      24 %        0.13 m        278 / 66     1.2 - 11.6 m
0.5 - 1 m     89 %      46 %        0.015 m       184 / 42     2.2 - 10.0 m
1 - 1.5 m     99 %      22 %        0.010 m       210 / 74     2.9 - 9.4 m
1.5 - 2.5 m   100 %     1 %         0.013 m       394 / 63     3.3 - 15.4 m
>= 2.5 m      100 %     2 %         0.019 m       420 / 49     1.7 - 13.6 m
============  ========  ==========  ============  ===========  =================

A camera facing a wall or a door at arm's length mostly answers, and a third of those
answers are a look-alike place metres away, its heading anywhere (median 100-175 deg
off), with few inliers: the same wrong place frame after frame while the traveller
stands there. So an outlier is drawn per place (``cell_m``, ``cell_deg``), not per
frame: a traveller who stands, or turns slowly, keeps getting the same wrong fix; it
puts the camera near one of the map's panoramas at the measured distance (a wrong
candidate's pose lies near that candidate), so always inside the building, and its
PnP inliers are the place's too, give or take the frame's jitter.
(The model of stop 31, from three trials of an older localizer, had it the other way
round: 5 % of frames answered at a wall, 80 % of them outliers 1-3 m off.) The
model's fixes go through the real tracker with their inlier counts, so an outlier is
gated, and a weak fix weighed, as it would be. It is a model: the figures that count
come from the real nodes.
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
    outlier: float         # probability that a fix is an outlier (per place, see the doc)
    outlier_m: Tuple[float, float] = (1.0, 3.0)   # an outlier's distance, uniform
    inliers: float = 400.0           # median PnP inliers of a good fix
    outlier_inliers: float = 60.0    # ... of an outlier


#: The measured bands of the module docstring (last: any depth).
BANDS = (Band(0.5, 0.49, 0.11, 0.24, (1.2, 11.6), 278, 66),
         Band(1.0, 0.89, 0.013, 0.46, (2.2, 10.0), 184, 42),
         Band(1.5, 0.99, 0.009, 0.22, (2.9, 9.4), 210, 74),
         Band(2.5, 1.0, 0.011, 0.01, (3.3, 15.4), 394, 63),
         Band(math.inf, 1.0, 0.016, 0.02, (1.7, 13.6), 420, 49))
#: A localizer that answers every frame with the true pose: guidance alone is judged.
PERFECT = (Band(math.inf, 1.0, 0.0, 0.0),)
#: Spread of the inlier counts around a band's median (log-normal, natural log).
INLIER_SPREAD = 0.5
#: An outlier's inliers: its place's count (spread between places) and the frame's
#: jitter around it. Measured on the 30 node trials of stops 37 and 38 (46 runs of 3
#: or more PnP fixes in a row more than 1 m off): 0.46 between runs, 0.28 within one.
#: Drawn per frame at 0.5, a traveller standing before a look-alike got every few
#: frames a wrong fix strong enough to re-localize the tracker there, which the node
#: trials' fixes, replayed through the tracker, never did (4 re-localizations, all to
#: the right place).
OUTLIER_PLACE_SPREAD = 0.46
OUTLIER_FRAME_SPREAD = 0.28


@dataclass
class LocalizerModel:
    """Draws fixes for camera poses in a building of wall segments (map metres)."""

    walls_m: np.ndarray
    rng: np.random.Generator
    bands: Sequence[Band] = BANDS
    sigma_yaw_deg: float = 0.3
    outlier_yaw_deg: float = 180.0   # an outlier's heading error, uniform within +-
    reported_sigma_m: float = 0.1    # the covariance a PnP fix reports
    cell_m: float = 1.0              # an outlier is drawn once per place and heading
    cell_deg: float = 30.0
    seed: int = 0
    places_m: Optional[np.ndarray] = None   # where look-alikes are (the map's panoramas)

    def __post_init__(self) -> None:
        self.walls_m = np.asarray(self.walls_m, np.float64).reshape(-1, 2, 2)

    def band(self, depth_m: float) -> Band:
        """Return the band of a frame whose wall ahead is ``depth_m`` away."""
        return next(b for b in self.bands if depth_m < b.below_m)

    def localize(self, x_m: float, y_m: float, heading_deg: float
                 ) -> Optional[Tuple[float, float, float, int]]:
        """Return a fix ``(x_m, y_m, heading_deg, inliers)`` of the true pose, or None."""
        band = self.band(view_depth_m(self.walls_m, x_m, y_m, heading_deg))
        rng = self.rng
        if rng.random() >= band.answer:
            return None
        place = np.random.default_rng([self.seed, int(math.floor(x_m / self.cell_m)) % 100003,
                                       int(math.floor(y_m / self.cell_m)) % 100003,
                                       int(math.floor((heading_deg % 360.0) / self.cell_deg)),
                                       int(band.below_m * 10) if math.isfinite(band.below_m)
                                       else 999])
        if place.random() < band.outlier:
            turn = place.uniform(-self.outlier_yaw_deg, self.outlier_yaw_deg)
            x, y = self._look_alike(place, x_m, y_m, band.outlier_m)
            typical = band.outlier_inliers * math.exp(place.normal(0.0, OUTLIER_PLACE_SPREAD))
            return x, y, heading_deg + turn, self._inliers(typical, OUTLIER_FRAME_SPREAD)
        dx, dy = rng.normal(0.0, band.sigma_m, 2)
        return (x_m + dx, y_m + dy, heading_deg + rng.normal(0.0, self.sigma_yaw_deg),
                self._inliers(band.inliers))

    def _look_alike(self, place: np.random.Generator, x_m: float, y_m: float,
                    range_m: Tuple[float, float]) -> Tuple[float, float]:
        """
        Return where an outlier puts the camera: near a panorama ``range_m`` away.

        A wrong candidate's PnP pose lies near that candidate's panorama, inside the
        building; without ``places_m``, anywhere at that distance.
        """
        r = place.uniform(*range_m)
        a = place.uniform(0.0, 2.0 * math.pi)
        if self.places_m is not None and len(self.places_m):
            d = np.hypot(self.places_m[:, 0] - x_m, self.places_m[:, 1] - y_m)
            near = np.nonzero((d >= range_m[0]) & (d <= range_m[1]))[0]
            if len(near):
                x, y = self.places_m[int(place.choice(near))]
                return float(x + r * 0.05 * math.cos(a)), float(y + r * 0.05 * math.sin(a))
        return x_m + r * math.cos(a), y_m + r * math.sin(a)

    def _inliers(self, median: float, spread: float = INLIER_SPREAD) -> int:
        return max(1, int(round(median * math.exp(self.rng.normal(0.0, spread)))))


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
