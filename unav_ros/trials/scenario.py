"""
Seeded trials: where the traveller starts, where they go, and what mistake they make.

A trial starts at a free point of the synthetic building (away from walls, as the
query photos are), facing a direction that sees at least 2.5 m, and goes to a
destination whose route from there is at least ``min_route_m`` long. A share of
the trials (``deviation_share``) scripts a mistake on the second turn heard: the
turn made the other way, or walked past (:data:`unav_ros.trials.traveller.DEVIATIONS`).
"""

from dataclasses import asdict, dataclass
import math
from typing import Any, Dict, List, Optional

import numpy as np

from unav_ros.navigation.route import RouteError, RoutePlanner
from unav_ros.sim import trajectories
from unav_ros.sim.generate import QUERY_FOV_DEG
from unav_ros.trials.traveller import DEVIATIONS


@dataclass
class TrialSpec:
    """One trial: start pose (map metres, floor-plan heading), destination, camera, mistake."""

    index: int
    seed: int
    size: str
    start_x_m: float
    start_y_m: float
    start_heading_deg: float
    destination: str
    route_m: float
    fov_deg: float
    camera_height_m: float
    deviation: Optional[str] = None
    deviation_turn: int = 1

    @property
    def name(self) -> str:
        """Short name for files and tables ('small-s0-t03')."""
        return f'{self.size}-s{self.seed}-t{self.index:02d}'

    def to_dict(self) -> Dict[str, Any]:
        """Plain-JSON form."""
        return asdict(self)


def make_trials(site, planner: RoutePlanner, seed: int, n: int, deviation_share: float = 0.25,
                min_route_m: float = 8.0) -> List[TrialSpec]:
    """Draw ``n`` trials in ``site`` (a loaded sim site) for ``planner``'s map, reproducibly."""
    rng = np.random.default_rng([seed, 17])
    layout = site.layout
    names = sorted(planner.places)
    n_dev = int(round(deviation_share * n))
    deviating = set(rng.choice(n, size=n_dev, replace=False).tolist()) if n_dev else set()
    trials: List[TrialSpec] = []
    for i in range(n):
        for _ in range(200):
            xy = trajectories.query_points(layout, rng, 1, avoid=[], clearance_m=0.6)[0]
            name = names[int(rng.integers(len(names)))]
            px = site.frame.m_to_px(xy)
            try:
                route = planner.plan(px, name)
            except RouteError:
                continue
            if route.length_m >= min_route_m:
                break
        else:
            raise RuntimeError(f'no trial start found in {site.root} (seed {seed})')
        heading = trajectories.query_headings(layout, rng, xy, 1)[0]
        dev = DEVIATIONS[len([k for k in deviating if k < i]) % len(DEVIATIONS)] \
            if i in deviating else None
        trials.append(TrialSpec(
            index=i, seed=seed, size=site.size, start_x_m=round(float(xy[0]), 3),
            start_y_m=round(float(xy[1]), 3), start_heading_deg=round(float(heading), 1),
            destination=name, route_m=round(route.length_m, 2),
            fov_deg=round(float(rng.uniform(60.0, min(80.0, QUERY_FOV_DEG[1]))), 1),
            camera_height_m=round(float(rng.uniform(1.35, 1.55)), 3), deviation=dev))
    return trials


def time_limit_s(spec: TrialSpec, pace_mps: float) -> float:
    """Return the time limit: three times the shortest walking time plus a minute."""
    return 3.0 * spec.route_m / pace_mps + 60.0


def walk_heading(a_xy, b_xy) -> float:
    """Return the floor-plan heading (deg) of the walk from map point a to b."""
    return math.degrees(math.atan2(-(b_xy[1] - a_xy[1]), b_xy[0] - a_xy[0])) % 360.0
