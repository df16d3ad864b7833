"""
Frames, headings and the floor-plan transform (UNav Eq. 1).

Conventions (see README, "Frames and units"):

* Floor-plan pixels: ``x_px`` to the right of the image, ``y_px`` down.
  ``heading_deg``: 0 = image right (+x_px), clockwise positive (towards +y_px),
  in [0, 360).
* ROS frame ``map`` (REP-103): metres, ``x`` to the right of the floor plan,
  ``y`` up (towards the image top), origin at the bottom-left corner of the
  floor-plan image; ``yaw`` in radians counter-clockwise from ``x``.
  So ``x_m = x_px * s`` and ``y_m = (height_px - y_px) * s`` with
  ``s = meters_per_pixel``, and ``yaw = -radians(heading_deg)``.
* SLAM / 3D map frame: any right-handed frame whose ``y`` axis is vertical
  (OpenVSLAM / stella_vslam style). Eq. 1 maps its ``(x, z, 1)`` onto
  floor-plan pixels with a 2x3 matrix ``T``.
* Cameras follow OpenCV: ``x`` right, ``y`` down, ``z`` forward.
"""

from dataclasses import dataclass
import math
from typing import Sequence, Tuple

import numpy as np


def wrap_deg(angle_deg: float) -> float:
    """Wrap an angle in degrees to [-180, 180)."""
    return (float(angle_deg) + 180.0) % 360.0 - 180.0


def normalize_heading_deg(heading_deg: float) -> float:
    """Wrap a heading in degrees to [0, 360)."""
    return float(heading_deg) % 360.0


def heading_to_yaw(heading_deg: float) -> float:
    """Floor-plan heading (deg, clockwise from +x_px) to map yaw (rad, CCW from +x)."""
    return math.atan2(-math.sin(math.radians(heading_deg)),
                      math.cos(math.radians(heading_deg)))


def yaw_to_heading(yaw: float) -> float:
    """Map yaw (rad, CCW from +x) to floor-plan heading (deg, clockwise, [0, 360))."""
    return normalize_heading_deg(-math.degrees(yaw))


def heading_unit_px(heading_deg: float) -> np.ndarray:
    """Return the unit vector ``(x_px, y_px)`` of a floor-plan heading (y down, clockwise)."""
    h = math.radians(heading_deg)
    return np.array([math.cos(h), math.sin(h)])


def heading_difference_deg(a_deg: float, b_deg: float) -> float:
    """Absolute smallest angle between two headings, in degrees [0, 180]."""
    return abs(wrap_deg(a_deg - b_deg))


def yaw_to_quaternion(yaw: float) -> Tuple[float, float, float, float]:
    """Quaternion ``(x, y, z, w)`` of a rotation by ``yaw`` about +z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about +z, rad) of a quaternion ``(x, y, z, w)``."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@dataclass(frozen=True)
class FloorPlanFrame:
    """Conversion between floor-plan pixels and the metric ROS ``map`` frame."""

    meters_per_pixel: float
    height_px: int

    def px_to_m(self, xy_px: Sequence[float]) -> np.ndarray:
        """Pixels ``(..., 2)`` to map metres ``(..., 2)``."""
        p = np.asarray(xy_px, dtype=np.float64)
        s = self.meters_per_pixel
        return np.stack([p[..., 0] * s, (self.height_px - p[..., 1]) * s], axis=-1)

    def m_to_px(self, xy_m: Sequence[float]) -> np.ndarray:
        """Map metres ``(..., 2)`` to pixels ``(..., 2)``."""
        p = np.asarray(xy_m, dtype=np.float64)
        s = self.meters_per_pixel
        return np.stack([p[..., 0] / s, self.height_px - p[..., 1] / s], axis=-1)

    def px_distance_to_m(self, d_px: float) -> float:
        """Length in pixels to metres."""
        return float(d_px) * self.meters_per_pixel


def _homogeneous_xz(points_3d: np.ndarray) -> np.ndarray:
    """Rows ``(x, z, 1)`` of 3D points, vertical axis ``y`` dropped: shape (3, N)."""
    p = np.asarray(points_3d, dtype=np.float64).reshape(-1, 3)
    return np.stack([p[:, 0], p[:, 2], np.ones(len(p))], axis=0)


def fit_floorplan_transform(points_3d: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """
    Least-squares floor-plan transform of UNav Eq. 1.

    ``T = x X^T (X X^T)^-1`` with ``x`` the 2xN floor-plan pixels and ``X``
    the 3xN rows ``(x_i, z_i, 1)`` of the 3D points (y vertical, dropped).
    Solved with ``lstsq``, which gives the same minimiser stably.

    :raises ValueError: fewer than 3 pairs, or the points are collinear on the floor.
    """
    X = _homogeneous_xz(points_3d)
    x = np.asarray(pixels, dtype=np.float64).reshape(-1, 2).T
    if X.shape[1] != x.shape[1]:
        raise ValueError('points_3d and pixels must have the same number of rows')
    if X.shape[1] < 3:
        raise ValueError(f'need at least 3 point pairs, got {X.shape[1]}')
    if np.linalg.matrix_rank(X, tol=1e-9 * max(1.0, np.abs(X).max())) < 3:
        raise ValueError('the 3D points are collinear on the floor; T is undetermined')
    T_t, *_ = np.linalg.lstsq(X.T, x.T, rcond=None)
    return T_t.T


def apply_floorplan_transform(T: np.ndarray, points_3d: np.ndarray) -> np.ndarray:
    """Project 3D points (N, 3) onto floor-plan pixels (N, 2) with T (2x3)."""
    return (np.asarray(T, dtype=np.float64) @ _homogeneous_xz(points_3d)).T


def transform_residuals_px(T: np.ndarray, points_3d: np.ndarray,
                           pixels: np.ndarray) -> np.ndarray:
    """Per-pair distance in pixels between T(points_3d) and the given pixels."""
    diff = apply_floorplan_transform(T, points_3d) - np.asarray(pixels, np.float64).reshape(-1, 2)
    return np.linalg.norm(diff, axis=1)


def direction_to_heading_deg(T: np.ndarray, direction_3d: Sequence[float]) -> float:
    """
    Floor-plan heading (deg) of a 3D direction in the SLAM/map 3D frame.

    The direction's floor components ``(dx, dz)`` are mapped through the linear
    part of T; the heading is that pixel direction's angle, clockwise from +x_px.
    """
    d = np.asarray(direction_3d, dtype=np.float64).reshape(3)
    v = np.asarray(T, dtype=np.float64)[:, :2] @ np.array([d[0], d[2]])
    return normalize_heading_deg(math.degrees(math.atan2(v[1], v[0])))


def camera_heading_deg(T: np.ndarray, R_cam_to_world: np.ndarray) -> float:
    """Floor-plan heading of an OpenCV camera's optical axis (+z) given its rotation."""
    R = np.asarray(R_cam_to_world, dtype=np.float64).reshape(3, 3)
    return direction_to_heading_deg(T, R[:, 2])


def transform_scale(T: np.ndarray) -> float:
    """Mean scale (pixels per 3D unit) of the linear part of T."""
    return float(math.sqrt(abs(np.linalg.det(np.asarray(T, dtype=np.float64)[:, :2]))))
