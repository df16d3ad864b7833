"""
The tracker: one believed pose of the traveller over time, from the localizer's fixes.

A particle filter on the floor, in the ROS ``map`` frame (metres, yaw in radians
counter-clockwise, REP-103). Each particle is a position, a walking velocity and a
camera heading. Between fixes the particles walk: their velocity takes random
accelerations (``accel_sigma_mps2``) and is capped at ``max_speed_mps``, their
heading turns at random (``turn_sigma_dps``, degrees per square-root second), and a
particle whose step meets a wall of the floor plan stays where it was and stops
(:class:`unav_ros.tracking.walls.Walls`): the track cannot pass through a wall.

Each fix (position, yaw, the localizer's covariance) is first gated: its squared
Mahalanobis distance to the predicted cloud (position and heading, 3 degrees of
freedom) must be at most ``gate_chi2``. A fix inside the gate reweights the
particles by its likelihood; one outside it is an outlier and changes nothing.
The covariances are floored (``min_fix_sigma_m``, ``min_fix_sigma_yaw_deg``):
PnP reports centimetres, but its errors on a walk are a few decimetres.

Fixes can be confidently wrong: facing a plain wall or a door that looks like
another, the localizer reports 100 PnP inliers and 0.1 m for a place metres away
(a closed-loop trial through the nodes: 27 of 133 fixes more than 1 m off, their
reported sigma 0.13 m in the median), and a traveller standing there gets the same
wrong answer frame after frame. Hence two safeguards beyond the gate:

* the likelihood is a Gaussian with a floor, the mixture of a right fix and a wrong
  one anywhere in the building: beyond ``likelihood_floor_chi2`` (16, 4 sigma: a
  one-in-five outlier spread over a few hundred square metres is as likely there)
  a particle's weight falls no further, so one wrong fix cannot prune the particles
  where the traveller is and hand the track to the cloud's tail near the fix;
* a precise fix moves particles to itself (``inject_share``) only from where they
  could have walked since the last fix (``max_speed_mps``), so a track cannot jump
  further than a person can walk, however precise the fix claims to be.

A precise fix the gate passes although no particle lies within
``likelihood_floor_chi2`` of it (a cloud broadened by seconds without a fix, or
split by a look-alike answer) is an outlier too: weighing and injecting would move
nothing, and the right fixes that follow would change nothing for seconds.

A PnP fix on few inliers is weak: fewer than ``weak_inlier_share`` of the median
inliers of the last accepted fixes (relative, so that a sparse map with few
landmarks per view is judged by its own typical fix). On closed-loop trials
(a traveller stopped nose to a wall, at a door) 86 of 95 fixes more than 1 m off
had fewer than 100 inliers, the right ones a median of about 480. A weak fix is
used only within the tighter gate ``weak_gate_chi2`` (97 %), where it is a fix like
any other; farther it is an outlier that never adds to a re-localization. It cannot
confirm a tentative track, nor restart one that a strong fix started. Consistent
wrong answers of a traveller stopped before a wall then leave the track where it
was (it grows, and is dropped after ``lost_after_s``) instead of pulling it there.

States: ``none`` (no track), ``tentative`` (started from a fix, not yet believed)
and ``tracking``. A track is believed once ``confirm_fixes`` fixes in a row agree
with it; a fix that disagrees with a tentative track starts a new one from that fix,
so fixes that alternate between two look-alike places never confirm either. A
believed track that keeps receiving outliers re-localizes when
``relocalize_fixes`` of them in a row, over at least ``relocalize_min_s``, agree
with each other (a kidnapped traveller, or a track that was wrong): each within a
walk of the one before (``max_speed_mps`` times the time between them, plus three
standard deviations of the two fixes), so that look-alike answers scattered over
the building do not add up to one place. With no accepted fix for ``lost_after_s`` seconds, or a
cloud broader than ``max_sigma_m``, the track is dropped. A fix older than the
track by more than a second (a replayed bag looping) resets it.

Times are seconds on any clock shared by the fixes (image stamps).
"""

from collections import deque
from dataclasses import asdict, dataclass, field, replace
import math
from typing import Any, Dict, List, Optional

import numpy as np

from unav_ros.tracking.walls import Walls

NONE, TENTATIVE, TRACKING = 'none', 'tentative', 'tracking'
MAX_STEP_S = 0.5        # prediction sub-step: walls constrain the path, not just its end
ROUGHEN_M = 0.02        # position jitter after resampling (keeps the cloud from collapsing)
ROUGHEN_YAW = math.radians(0.5)
START_SPEED_SIGMA = 0.6  # m/s per axis: the walking velocity at a new track is unknown
CLOCK_RESET_S = 1.0     # a fix this much older than the track resets it
INLIER_HISTORY = 50     # accepted fixes whose median inliers say what is typical
MIN_INLIER_HISTORY = 5


@dataclass
class TrackerConfig:
    """Tracker options; :meth:`check` raises ValueError naming a bad one."""

    particles: int = 500
    max_speed_mps: float = 2.0
    accel_sigma_mps2: float = 0.5
    turn_sigma_dps: float = 60.0
    min_fix_sigma_m: float = 0.2
    min_fix_sigma_yaw_deg: float = 3.0
    gate_chi2: float = 16.27   # chi-square, 3 degrees of freedom, 99.9 %
    confirm_fixes: int = 2
    relocalize_fixes: int = 3
    relocalize_min_s: float = 2.0
    lost_after_s: float = 6.0
    max_sigma_m: float = 5.0
    inject_share: float = 0.1
    inject_max_sigma_m: float = 0.3
    likelihood_floor_chi2: float = 16.0
    weak_inlier_share: float = 0.25
    weak_gate_chi2: float = 9.0    # chi-square, 3 degrees of freedom, 97 %
    seed: int = 0

    def check(self) -> 'TrackerConfig':
        """Validate and return self."""
        for name in ('max_speed_mps', 'accel_sigma_mps2', 'turn_sigma_dps', 'min_fix_sigma_m',
                     'min_fix_sigma_yaw_deg', 'gate_chi2', 'lost_after_s', 'max_sigma_m',
                     'inject_max_sigma_m', 'likelihood_floor_chi2', 'weak_gate_chi2'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
        if not (isinstance(self.relocalize_min_s, (int, float)) and
                math.isfinite(self.relocalize_min_s) and self.relocalize_min_s >= 0):
            raise ValueError(f'relocalize_min_s must be a finite number >= 0, '
                             f'got {self.relocalize_min_s!r}')
        for name in ('inject_share', 'weak_inlier_share'):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f'{name} must be in [0, 1), got {getattr(self, name)!r}')
        for name, least in (('particles', 10), ('confirm_fixes', 1), ('relocalize_fixes', 1)):
            if int(getattr(self, name)) < least:
                raise ValueError(f'{name} must be >= {least}, got {getattr(self, name)!r}')
            setattr(self, name, int(getattr(self, name)))
        return self


@dataclass
class Fix:
    """
    One localization: map-frame position (m), yaw (rad), covariance (m^2), time (s).

    ``inliers``: the PnP inliers behind it (None: not a PnP pose, or not known).
    """

    stamp_s: float
    x_m: float
    y_m: float
    yaw: float
    cov_xy: np.ndarray = field(default_factory=lambda: np.eye(2))
    sigma_yaw: float = math.radians(3.0)
    inliers: Optional[int] = None

    @property
    def xy(self) -> np.ndarray:
        """Return the position as an array (2,)."""
        return np.array([self.x_m, self.y_m], np.float64)


@dataclass
class TrackedPose:
    """
    The believed pose after a fix or a prediction.

    ``event``: 'start' (a new tentative track), 'fix' (the fix was used), 'outlier'
    (outside the gate: this is the prediction), 'relocalized' (agreeing outliers
    restarted the track there) or 'predicted' (no fix). ``believed`` is False while the
    track is tentative: such a pose must not guide anyone. ``mahalanobis2`` is the
    fix's gate distance (None without one).
    """

    stamp_s: float
    x_m: float
    y_m: float
    yaw: float
    cov_xy: np.ndarray
    sigma_yaw: float
    velocity: np.ndarray
    state: str
    event: str
    believed: bool
    mahalanobis2: Optional[float] = None

    @property
    def sigma_m(self) -> float:
        """Return the position standard deviation along the cloud's broadest axis."""
        return float(math.sqrt(max(np.linalg.eigvalsh(self.cov_xy)[-1], 0.0)))

    def to_json(self) -> Dict[str, Any]:
        """Return plain JSON values (for the localizer's status)."""
        out = asdict(self)
        out['cov_xy'] = [[round(float(v), 5) for v in row] for row in self.cov_xy]
        out['velocity'] = [round(float(v), 3) for v in self.velocity]
        for key in ('stamp_s', 'x_m', 'y_m', 'yaw', 'sigma_yaw'):
            out[key] = round(float(out[key]), 4)
        if self.mahalanobis2 is not None:
            out['mahalanobis2'] = round(float(self.mahalanobis2), 2)
        out['sigma_m'] = round(self.sigma_m, 3)
        return out


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


class Tracker:
    """A particle filter over the localizer's fixes, constrained by the floor plan's walls."""

    def __init__(self, config: Optional[TrackerConfig] = None,
                 walls: Optional[Walls] = None) -> None:
        """Start with no track; ``walls`` None means an open floor."""
        self.config = (config or TrackerConfig()).check()
        self.walls = walls
        self.rng = np.random.default_rng(self.config.seed)
        self.inlier_history: deque = deque(maxlen=INLIER_HISTORY)   # kept across tracks
        self.reset()

    def reconfigure(self, config: TrackerConfig) -> None:
        """
        Track with ``config``'s thresholds from the next fix or prediction on.

        Raises ValueError (keeping the old config) when a value is bad or when
        ``particles`` or ``seed`` differ: they fix the particle cloud made at start-up.
        """
        config = replace(config).check()
        for name in ('particles', 'seed'):
            if getattr(config, name) != getattr(self.config, name):
                raise ValueError(f'{name} needs a restart (the particle filter is made with '
                                 f'it at start-up)')
        self.config = config

    def reset(self) -> None:
        """Forget the track."""
        self.state = NONE
        self.stamp_s: Optional[float] = None
        self.last_accepted_s: Optional[float] = None
        self.agreeing = 0
        self.pending: List[Fix] = []
        n = self.config.particles
        self.xy = np.zeros((n, 2))
        self.v = np.zeros((n, 2))
        self.yaw = np.zeros(n)
        self.log_w = np.zeros(n)
        self.start_weak = False
        self.counts = {'fixes': 0, 'accepted': 0, 'outliers': 0, 'weak_outliers': 0,
                       'unexplained': 0, 'starts': 0, 'relocalized': 0, 'dropped': 0,
                       'blocked_moves': 0}

    # --- public ----------------------------------------------------------------------------

    def update(self, fix: Fix) -> TrackedPose:
        """Take one fix and return the believed pose (check ``believed`` before using it)."""
        cfg = self.config
        self.counts['fixes'] += 1
        if self.state != NONE and fix.stamp_s < self.stamp_s - CLOCK_RESET_S:
            self._drop()
        walked_s, before = 0.0, self.xy.copy()
        if self.state != NONE:
            walked_s = max(float(fix.stamp_s) - self.stamp_s, 0.0)
            self._predict_to(fix.stamp_s)
            self._drop_if_lost(fix.stamp_s)
        if self.state == NONE:
            return self._start(fix, TENTATIVE if cfg.confirm_fixes > 1 else TRACKING, 'start')
        d2 = self._gate_distance(fix)
        weak = self._weak(fix)
        inside = d2 <= (cfg.weak_gate_chi2 if weak else cfg.gate_chi2)
        if inside and not weak and self._unexplained(fix):
            inside = False   # the gate passed a broad cloud, but no particle is near the fix
            self.counts['unexplained'] += 1
        if inside:
            self._inject(fix, before, walked_s)
            self._weigh(fix)
            if not weak:
                if fix.inliers is not None:
                    self.inlier_history.append(fix.inliers)
                self.pending = []
                self.agreeing += 1
            self.last_accepted_s = fix.stamp_s
            self.counts['accepted'] += 1
            if self.state == TENTATIVE and self.agreeing >= cfg.confirm_fixes:
                self.state = TRACKING
            return self._estimate('fix', d2)
        self.counts['outliers'] += 1
        if self.state == TENTATIVE and (self.start_weak or not weak):
            return self._start(fix, TENTATIVE, 'start', d2)   # unconfirmed: start again here
        if weak:   # a weak outlier neither moves the track nor adds to a re-localization
            self.counts['weak_outliers'] += 1
            return self._estimate('outlier', d2)
        self._add_pending(fix)
        if len(self.pending) >= cfg.relocalize_fixes and \
                self.pending[-1].stamp_s - self.pending[0].stamp_s >= cfg.relocalize_min_s:
            self.counts['relocalized'] += 1
            return self._start(fix, TRACKING, 'relocalized', d2)
        return self._estimate('outlier', d2)

    def predict(self, stamp_s: float) -> Optional[TrackedPose]:
        """Move the track to ``stamp_s`` without a fix; None when there is no track (any more)."""
        if self.state == NONE:
            return None
        if stamp_s < self.stamp_s - CLOCK_RESET_S:
            self._drop()
            return None
        self._predict_to(stamp_s)
        self._drop_if_lost(stamp_s)
        if self.state == NONE:
            return None
        return self._estimate('predicted')

    # --- filter ----------------------------------------------------------------------------

    def _floored(self, fix: Fix):
        cfg = self.config
        cov = np.asarray(fix.cov_xy, np.float64).reshape(2, 2)
        if not np.all(np.isfinite(cov)):
            cov = np.eye(2)
        cov = 0.5 * (cov + cov.T) + np.eye(2) * cfg.min_fix_sigma_m ** 2
        sigma_yaw = math.hypot(float(fix.sigma_yaw) if math.isfinite(fix.sigma_yaw) else 1.0,
                               math.radians(cfg.min_fix_sigma_yaw_deg))
        return cov, sigma_yaw

    def _start(self, fix: Fix, state: str, event: str,
               d2: Optional[float] = None) -> TrackedPose:
        n = self.config.particles
        cov, sigma_yaw = self._floored(fix)
        self.xy = self.rng.multivariate_normal(fix.xy, cov, n)
        self.v = self.rng.normal(0.0, START_SPEED_SIGMA, (n, 2))
        self._cap_speed()
        self.yaw = _wrap(fix.yaw + self.rng.normal(0.0, sigma_yaw, n))
        self.log_w = np.zeros(n)
        self.state = state
        self.stamp_s = float(fix.stamp_s)
        self.last_accepted_s = float(fix.stamp_s)
        self.start_weak = self._weak(fix)
        self.agreeing = 0 if self.start_weak else 1   # a weak start needs strong fixes
        self.pending = []
        if event == 'start':
            self.counts['starts'] += 1
        return self._estimate(event, d2)

    def _drop(self) -> None:
        counts = self.counts
        self.reset()
        self.counts = counts
        self.counts['dropped'] += 1

    def _drop_if_lost(self, now: float) -> None:
        cfg = self.config
        if now - self.last_accepted_s > cfg.lost_after_s or \
                self._estimate('predicted').sigma_m > cfg.max_sigma_m:
            self._drop()

    def _cap_speed(self) -> None:
        speed = np.linalg.norm(self.v, axis=1)
        fast = speed > self.config.max_speed_mps
        self.v[fast] *= (self.config.max_speed_mps / speed[fast])[:, None]

    def _predict_to(self, stamp_s: float) -> None:
        cfg = self.config
        total = float(stamp_s) - self.stamp_s
        if total <= 0:
            return
        steps = int(math.ceil(total / MAX_STEP_S))
        dt = total / steps
        n = len(self.xy)
        for _ in range(steps):
            self.v += self.rng.normal(0.0, cfg.accel_sigma_mps2 * math.sqrt(dt), (n, 2))
            self._cap_speed()
            new = self.xy + self.v * dt
            if self.walls is not None and len(self.walls):
                hit = self.walls.blocked(self.xy, new)
                new[hit] = self.xy[hit]
                self.v[hit] = 0.0
                self.counts['blocked_moves'] += int(hit.sum())
            self.xy = new
            self.yaw = _wrap(self.yaw + self.rng.normal(
                0.0, math.radians(cfg.turn_sigma_dps) * math.sqrt(dt), n))
        self.stamp_s = float(stamp_s)

    def _weights(self) -> np.ndarray:
        w = np.exp(self.log_w - self.log_w.max())
        return w / w.sum()

    def _moments(self):
        w = self._weights()
        mean = w @ self.xy
        d = self.xy - mean
        cov = (w[:, None] * d).T @ d
        c, s = float(w @ np.cos(self.yaw)), float(w @ np.sin(self.yaw))
        yaw = math.atan2(s, c)
        var_yaw = float(w @ _wrap(self.yaw - yaw) ** 2)
        return mean, cov, yaw, var_yaw

    def _gate_distance(self, fix: Fix) -> float:
        mean, cov, yaw, var_yaw = self._moments()
        fix_cov, fix_sigma_yaw = self._floored(fix)
        nu = fix.xy - mean
        d2 = float(nu @ np.linalg.solve(cov + fix_cov, nu))
        dyaw = float(_wrap(np.array(fix.yaw - yaw)))
        return d2 + dyaw ** 2 / (var_yaw + fix_sigma_yaw ** 2)

    def _inject(self, fix: Fix, before: np.ndarray, walked_s: float) -> None:
        """
        Move ``inject_share`` of the particles to where a precise accepted fix says.

        Only fixes within ``inject_max_sigma_m`` (after the floor) do it, and only
        particles that could have walked there from where they were at the last fix
        (``before``) in the ``walked_s`` seconds since (``max_speed_mps``, plus one
        floored standard deviation), wall permitting.

        A narrow cloud that a good fix finds a metre off (a lag after a turn, a stop)
        would otherwise only creep towards it through its own tail. The moved particles
        keep their velocity; a move that would cross a wall is not made, so a fix beyond
        a wall still cannot pull the track through it, nor a look-alike place metres
        away pull it there in one frame.
        """
        cfg = self.config
        k = int(cfg.inject_share * len(self.xy))
        if k <= 0 or self._vague(fix):
            return   # a vague fix (the weighted average) cannot say where exactly
        cov, sigma_yaw = self._floored(fix)
        reach = cfg.max_speed_mps * walked_s + cfg.min_fix_sigma_m
        near = np.flatnonzero(np.linalg.norm(before - fix.xy, axis=1) <= reach)
        k = min(k, len(near))
        if k <= 0:
            return
        idx = self.rng.choice(near, k, replace=False)
        new = self.rng.multivariate_normal(fix.xy, cov, k)
        if self.walls is not None and len(self.walls):
            keep = ~self.walls.blocked(self.xy[idx], new)
            idx, new = idx[keep], new[keep]
        self.xy[idx] = new
        self.yaw[idx] = _wrap(fix.yaw + self.rng.normal(0.0, sigma_yaw, len(idx)))
        self.log_w[idx] = self.log_w.max()

    def _weak(self, fix: Fix) -> bool:
        """
        Tell whether a PnP fix rests on few inliers for this map and camera.

        Fewer than ``weak_inlier_share`` of the median inliers of the last
        ``INLIER_HISTORY`` accepted fixes (once there are ``MIN_INLIER_HISTORY``).
        """
        share = self.config.weak_inlier_share
        if not share or fix.inliers is None or len(self.inlier_history) < MIN_INLIER_HISTORY:
            return False
        return fix.inliers < share * float(np.median(self.inlier_history))

    def _unexplained(self, fix: Fix) -> bool:
        """
        Tell whether a precise fix lies beyond ``likelihood_floor_chi2`` of every particle.

        A broad or split cloud (seconds without a fix, then a look-alike answer) passes
        the gate for a fix metres from every particle; weighing at the likelihood floor
        and injecting within walking reach then move nothing, and the right fixes that
        follow change nothing for seconds (a hard-building walk: four fixes 0.2-0.7 m
        from the truth, the track 4-5 m off). Such a fix is an outlier: agreeing ones
        re-localize the track as any outliers do.
        """
        if self._vague(fix):
            return False
        return bool(self._position_m2(fix).min() >= self.config.likelihood_floor_chi2)

    def _position_m2(self, fix: Fix) -> np.ndarray:
        """Return each particle's squared Mahalanobis distance to the fix's position."""
        cov, _ = self._floored(fix)
        d = self.xy - fix.xy
        return np.einsum('ni,ij,nj->n', d, np.linalg.inv(cov), d)

    def _vague(self, fix: Fix) -> bool:
        """Tell whether a fix is broader than ``inject_max_sigma_m`` (after the floor)."""
        cov, _ = self._floored(fix)
        return bool(np.linalg.eigvalsh(cov)[-1] > self.config.inject_max_sigma_m ** 2)

    def _weigh(self, fix: Fix) -> None:
        _, sigma_yaw = self._floored(fix)
        m2 = self._position_m2(fix) + _wrap(self.yaw - fix.yaw) ** 2 / sigma_yaw ** 2
        self.log_w = self.log_w - 0.5 * np.minimum(m2, self.config.likelihood_floor_chi2)
        self.log_w -= self.log_w.max()
        w = self._weights()
        if 1.0 / float(w @ w) < 0.5 * len(w):
            self._resample(w)

    def _resample(self, w: np.ndarray) -> None:
        n = len(w)
        positions = (self.rng.random() + np.arange(n)) / n
        idx = np.minimum(np.searchsorted(np.cumsum(w), positions), n - 1)
        self.xy = self.xy[idx] + self.rng.normal(0.0, ROUGHEN_M, (n, 2))
        self.v = self.v[idx]
        self.yaw = _wrap(self.yaw[idx] + self.rng.normal(0.0, ROUGHEN_YAW, n))
        self.log_w = np.zeros(n)

    def _add_pending(self, fix: Fix) -> None:
        """Keep the outliers in a row that agree with each other, ending with ``fix``."""
        if self.pending and not self._fixes_agree(self.pending[-1], fix):
            self.pending = []
        self.pending.append(fix)

    def _fixes_agree(self, a: Fix, b: Fix) -> bool:
        """
        Tell whether ``b`` is where a walker seen at ``a`` could be.

        Within ``max_speed_mps`` times the time between them plus three standard
        deviations of the two (floored) fixes along their broadest axes.
        """
        ca, _ = self._floored(a)
        cb, _ = self._floored(b)
        reach = self.config.max_speed_mps * max(b.stamp_s - a.stamp_s, 0.0)
        spread = math.sqrt(float(np.linalg.eigvalsh(ca)[-1] + np.linalg.eigvalsh(cb)[-1]))
        return float(np.linalg.norm(b.xy - a.xy)) <= reach + 3.0 * spread

    def _estimate(self, event: str, d2: Optional[float] = None) -> TrackedPose:
        mean, cov, yaw, var_yaw = self._moments()
        v = self._weights() @ self.v
        return TrackedPose(self.stamp_s, float(mean[0]), float(mean[1]), float(yaw), cov,
                           math.sqrt(var_yaw), v, self.state, event,
                           self.state == TRACKING, d2)
