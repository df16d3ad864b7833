"""The outcome of one localization, and its JSON line (``unav localize``)."""

from dataclasses import dataclass, field
import math
from typing import Any, Dict, List, Optional, Tuple

import numpy as np


@dataclass
class LocalizationResult:
    """
    Where the query was taken, or why that is unknown.

    Positions: ``x_px, y_px`` floor-plan pixels; ``x_m, y_m`` the ROS ``map`` frame
    (REP-103, metres); ``heading_deg`` floor-plan heading (clockwise from +x pixels);
    ``yaw`` map-frame yaw (rad, counter-clockwise). They are None for a map without a
    floor plan, where ``cam_to_world`` (3x4 ``[R | c]`` in the 3D map frame) is the
    answer. ``position_source`` is 'pnp' or 'weighted' (the paper's weighted average);
    ``weighted_px`` and ``pnp_px`` give both positions, ``disagreement_m`` their
    distance; ``pnp_reason`` says why PnP failed when it did. ``focal_px`` is at the input
    image's resolution. ``candidates`` lists (view name, m_j) in retrieval order.
    ``covariance_xy`` (2x2, m^2, map frame) and ``confidence`` (0..1) rate the answer.
    ``timings_ms`` has one entry per stage and ``total``.

    Focal length: ``image_size`` is the input image's (width, height); ``focal_source``
    'estimated', 'fallback' (the initial guess after an implausible estimate) or 'known'
    (calibrated PnP with the localizer's known focal length); ``focal_checked`` says a
    free-focal check ran beside the calibrated PnP, ``focal_check_px`` /
    ``focal_check_inliers`` its focal length (input resolution) and inliers;
    ``focal_event`` is 'learned' or 'reset' when this result changed the localizer's
    known focal length. Prior: ``guided`` is '' (no prior given), 'guided' (the
    answer came from the prior's candidates) or 'fallback: <why>' (the prior was given
    but the unguided search answered); ``prior_used`` is ``guided == 'guided'``.
    Matcher cascade: ``matchers`` names, per entry of ``candidates``, the matcher whose
    verified matches count; ``learned_calls`` is how many times the learned matcher ran
    for this photo (guided attempt included). Pose support
    (:mod:`unav_ros.localization.pose_support`): ``support_share`` is the share of the
    accepted candidates' verified matches held by candidates that agree with the pose
    (None: not checked); ``hypotheses`` how many other poses were tried because the first
    one's share fell short (0: it did not).
    """

    ok: bool
    reason: str = ''
    x_px: Optional[float] = None
    y_px: Optional[float] = None
    x_m: Optional[float] = None
    y_m: Optional[float] = None
    heading_deg: Optional[float] = None
    yaw: Optional[float] = None
    focal_px: Optional[float] = None
    num_inliers: int = 0
    num_correspondences: int = 0
    candidates: List[Tuple[str, int]] = field(default_factory=list)
    accepted: List[str] = field(default_factory=list)
    rule: Optional[str] = None
    k_used: int = 0
    position_source: Optional[str] = None
    weighted_px: Optional[Tuple[float, float]] = None
    pnp_px: Optional[Tuple[float, float]] = None
    disagreement_m: Optional[float] = None
    pnp_reason: str = ''
    cam_to_world: Optional[np.ndarray] = None
    covariance_xy: Optional[np.ndarray] = None
    confidence: float = 0.0
    added_view: Optional[str] = None
    timings_ms: Dict[str, float] = field(default_factory=dict)
    image_size: Optional[Tuple[int, int]] = None
    focal_source: str = ''
    focal_checked: bool = False
    focal_check_px: Optional[float] = None
    focal_check_inliers: int = 0
    focal_event: str = ''
    guided: str = ''
    matchers: List[str] = field(default_factory=list)
    learned_calls: int = 0
    support_share: Optional[float] = None
    hypotheses: int = 0

    @property
    def prior_used(self) -> bool:
        """Tell whether the answer came from the prior-guided candidates."""
        return self.guided == 'guided'

    @classmethod
    def failure(cls, reason: str, **kwargs: Any) -> 'LocalizationResult':
        """Make a failed result with a reason."""
        return cls(False, reason, **kwargs)

    def to_json(self) -> Dict[str, Any]:
        """Return the ``unav localize`` line: plain JSON values, NaN as null."""
        out = {
            'ok': self.ok, 'x_px': _num(self.x_px), 'y_px': _num(self.y_px),
            'x_m': _num(self.x_m), 'y_m': _num(self.y_m),
            'heading_deg': _num(self.heading_deg), 'yaw': _num(self.yaw),
            'focal_px': _num(self.focal_px), 'num_inliers': int(self.num_inliers),
            'candidates': [[name, int(m)] for name, m in self.candidates],
            'reason': self.reason, 'rule': self.rule, 'k_used': int(self.k_used),
            'position_source': self.position_source,
            'weighted_px': _pair(self.weighted_px), 'pnp_px': _pair(self.pnp_px),
            'disagreement_m': _num(self.disagreement_m), 'pnp_reason': self.pnp_reason,
            'cam_to_world': None if self.cam_to_world is None else [
                [_num(v) for v in row] for row in np.asarray(self.cam_to_world)],
            'covariance_xy': None if self.covariance_xy is None else [
                [_num(v) for v in row] for row in np.asarray(self.covariance_xy)],
            'confidence': _num(self.confidence), 'added_view': self.added_view,
            'timing_ms': {k: round(float(v), 2) for k, v in self.timings_ms.items()},
            'focal_source': self.focal_source, 'focal_event': self.focal_event,
            'guided': self.guided, 'prior_used': self.prior_used,
            'matchers': list(self.matchers), 'learned_calls': int(self.learned_calls),
            'support_share': _num(self.support_share), 'hypotheses': int(self.hypotheses),
        }
        return out


def _num(value: Optional[float]) -> Optional[float]:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _pair(value: Optional[Tuple[float, float]]) -> Optional[List[Optional[float]]]:
    return None if value is None else [_num(value[0]), _num(value[1])]
