"""
Camera models: pinhole and equirectangular, and camera rotations on the floor plan.

Shared by the simulator (rendering) and the mapping pipeline (slicing panoramas
into perspective views). All functions are plain numpy; images are remapped with
OpenCV.

Frames
------
* Camera frame (every camera here): OpenCV axes, ``x`` right, ``y`` down,
  ``z`` forward (the optical axis).
* Floor frame: the metric ROS ``map`` frame of :mod:`unav_ros.geometry`
  (``x`` right on the floor plan, ``y`` up the floor-plan image) extended by
  ``z`` vertical, pointing up (height above the floor). Right-handed.
* :func:`camera_rotation` gives ``R`` (camera to floor): a direction ``d_cam``
  in the camera frame is ``R @ d_cam`` in the floor frame. With pitch and roll
  zero the optical axis points along floor-plan heading ``heading_deg``
  (0 = +x_px, clockwise), camera ``x`` points to heading ``heading_deg + 90``
  and camera ``y`` straight down.

Pixel coordinates
-----------------
OpenCV convention: the centre of pixel (column ``u``, row ``v``) is at
``(u, v)``; the image spans ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``.

* Pinhole: square pixels, principal point at the image centre
  ``((W - 1) / 2, (H - 1) / 2)`` (that is ``(W / 2, H / 2)`` in COLMAP's
  convention, whose pixel centres sit at ``+0.5``), focal length
  ``f = W / (2 tan(fov / 2))`` for the horizontal field of view ``fov`` over
  the full image width.
* Equirectangular (DESIGN.md): the panorama camera frame is the OpenCV camera
  frame of the panorama's centre column at the horizon. Column ``u`` looks at
  azimuth ``a = (u / W - 0.5) * 360`` degrees to the right of the centre
  column (so floor-plan heading ``yaw_deg + a``) and row ``v`` at elevation
  ``e = (0.5 - v / H) * 180`` degrees (up positive). The direction is
  ``(cos e sin a, -sin e, cos e cos a)`` in the panorama camera frame. A
  perspective view turned ``yaw_offset_deg`` to the right and pitched
  ``pitch_deg`` up inside the panorama has rotation
  :func:`view_rotation` relative to it, and
  ``camera_rotation(yaw_deg + yaw_offset_deg, pitch_deg)`` on the floor.
"""

import math
from typing import Optional, Tuple

import cv2
import numpy as np


def pinhole_focal_px(width: int, fov_deg: float) -> float:
    """Focal length in pixels of a pinhole camera ``width`` pixels wide with horizontal FOV."""
    if not 0.0 < fov_deg < 180.0:
        raise ValueError(f'horizontal fov_deg must be in (0, 180), got {fov_deg}')
    return float(width) / (2.0 * math.tan(math.radians(fov_deg) / 2.0))


def pinhole_fov_deg(width: int, focal_px: float) -> float:
    """Horizontal field of view (deg) of a pinhole camera ``width`` pixels wide."""
    return math.degrees(2.0 * math.atan(float(width) / (2.0 * float(focal_px))))


def pinhole_intrinsics(width: int, height: int, fov_deg: float) -> np.ndarray:
    """Return the OpenCV intrinsics ``K`` (3x3) for a horizontal FOV, principal point centred."""
    return pinhole_matrix(pinhole_focal_px(width, fov_deg), width, height)


def pinhole_matrix(focal_px: float, width: int, height: int) -> np.ndarray:
    """Return the OpenCV intrinsics ``K`` (3x3) of a focal length, principal point centred."""
    return np.array([[focal_px, 0.0, (width - 1) / 2.0],
                     [0.0, focal_px, (height - 1) / 2.0],
                     [0.0, 0.0, 1.0]])


def pinhole_rays(width: int, height: int, fov_deg: Optional[float] = None,
                 K: Optional[np.ndarray] = None, normalize: bool = True) -> np.ndarray:
    """
    Ray directions (height, width, 3) of every pixel in the camera frame.

    Give either ``fov_deg`` (see :func:`pinhole_intrinsics`) or ``K``. With
    ``normalize=False`` the rays have ``z = 1``.
    """
    if K is None:
        if fov_deg is None:
            raise ValueError('pinhole_rays needs fov_deg or K')
        K = pinhole_intrinsics(width, height, fov_deg)
    K = np.asarray(K, dtype=np.float64)
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    x = (u - K[0, 2] - K[0, 1] * (v - K[1, 2]) / K[1, 1]) / K[0, 0]
    y = (v - K[1, 2]) / K[1, 1]
    rays = np.stack([x, y, np.ones_like(x)], axis=-1)
    if normalize:
        rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    return rays


def project_pinhole(points_cam: np.ndarray, K: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Project camera-frame points (N, 3) to pixels (N, 2); also a mask of points in front."""
    p = np.asarray(points_cam, dtype=np.float64).reshape(-1, 3)
    K = np.asarray(K, dtype=np.float64)
    in_front = p[:, 2] > 1e-9
    z = np.where(in_front, p[:, 2], 1.0)
    uvw = (K @ (p / z[:, None]).T).T
    return uvw[:, :2], in_front


def equirect_directions(width: int, height: int) -> np.ndarray:
    """Return unit directions (height, width, 3) of all panorama pixels, panorama camera frame."""
    u = np.arange(width, dtype=np.float64)
    v = np.arange(height, dtype=np.float64)
    az = (u / width - 0.5) * 2.0 * math.pi
    el = (0.5 - v / height) * math.pi
    cos_el = np.cos(el)[:, None]
    x = cos_el * np.sin(az)[None, :]
    y = np.broadcast_to(-np.sin(el)[:, None], (height, width))
    z = cos_el * np.cos(az)[None, :]
    return np.stack([x, y, z], axis=-1)


def direction_to_equirect(directions: np.ndarray, width: int, height: int) -> np.ndarray:
    """
    Panorama pixel coordinates ``(..., 2)`` = (u, v) of directions ``(..., 3)``.

    ``u`` is wrapped to ``[0, width)``; directions need not be unit length.
    """
    d = np.asarray(directions, dtype=np.float64)
    az = np.arctan2(d[..., 0], d[..., 2])
    el = np.arctan2(-d[..., 1], np.hypot(d[..., 0], d[..., 2]))
    u = np.mod((az / (2.0 * math.pi) + 0.5) * width, width)
    v = (0.5 - el / math.pi) * height
    return np.stack([u, v], axis=-1)


def equirect_pixel_heading_deg(u: float, width: int, yaw_deg: float) -> float:
    """Floor-plan heading (deg, [0, 360)) seen by column ``u`` of a panorama with ``yaw_deg``."""
    return (float(yaw_deg) + (float(u) / width - 0.5) * 360.0) % 360.0


def rotation_x(angle_rad: float) -> np.ndarray:
    """Rotation about +x by ``angle_rad`` (right-handed)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rotation_y(angle_rad: float) -> np.ndarray:
    """Rotation about +y by ``angle_rad`` (right-handed)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotation_z(angle_rad: float) -> np.ndarray:
    """Rotation about +z by ``angle_rad`` (right-handed)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def view_rotation(yaw_offset_deg: float, pitch_deg: float = 0.0,
                  roll_deg: float = 0.0) -> np.ndarray:
    """
    Rotation (camera to parent camera) of a view turned right, pitched up and rolled.

    ``yaw_offset_deg`` turns right (clockwise seen from above, about camera +y),
    ``pitch_deg`` tilts the optical axis up, ``roll_deg`` rolls the camera
    about its optical axis (+z), its x axis towards its y axis, i.e. clockwise
    seen from behind the camera (the scene then appears turned anticlockwise
    in the image). Rotations apply in that order: yaw, then pitch, then roll,
    each about the already rotated axes. Used to slice panoramas: the parent
    is the panorama camera frame.
    """
    return (rotation_y(math.radians(yaw_offset_deg)) @ rotation_x(math.radians(pitch_deg))
            @ rotation_z(math.radians(roll_deg)))


# Camera axes (x right, y down, z forward) of a camera looking along heading 0
# (+x_m, i.e. +x_px) with pitch 0, expressed in the floor frame (x_m, y_m, z up).
_R_HEADING_ZERO = np.array([[0.0, 0.0, 1.0],
                            [-1.0, 0.0, 0.0],
                            [0.0, -1.0, 0.0]])


def camera_rotation(heading_deg: float, pitch_deg: float = 0.0,
                    roll_deg: float = 0.0) -> np.ndarray:
    """
    Rotation ``R`` (camera to floor frame) of a camera at a floor-plan heading.

    ``heading_deg``: floor-plan heading of the optical axis (0 = +x_px,
    clockwise); ``pitch_deg`` up positive; ``roll_deg`` as in
    :func:`view_rotation`.
    """
    return _R_HEADING_ZERO @ view_rotation(heading_deg, pitch_deg, roll_deg)


def camera_heading_pitch_deg(R_cam_to_floor: np.ndarray) -> Tuple[float, float]:
    """Floor-plan heading and pitch (deg) of a camera's optical axis, ``R`` camera to floor."""
    f = np.asarray(R_cam_to_floor, dtype=np.float64).reshape(3, 3)[:, 2]
    heading = math.degrees(math.atan2(-f[1], f[0])) % 360.0
    pitch = math.degrees(math.atan2(f[2], math.hypot(f[0], f[1])))
    return heading, pitch


def slice_panorama(panorama: np.ndarray, yaw_offset_deg: float, fov_deg: float,
                   width: int, height: int, pitch_deg: float = 0.0,
                   interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
    """
    Exact pinhole view (``width`` x ``height``, horizontal ``fov_deg``) cut from a panorama.

    The view is turned ``yaw_offset_deg`` right of the panorama's centre column
    and pitched ``pitch_deg`` up (rotation :func:`view_rotation`).
    """
    pano_h, pano_w = panorama.shape[:2]
    rays = pinhole_rays(width, height, fov_deg) @ view_rotation(yaw_offset_deg, pitch_deg).T
    uv = direction_to_equirect(rays, pano_w, pano_h).astype(np.float32)
    return cv2.remap(panorama, uv[..., 0], uv[..., 1], interpolation, borderMode=cv2.BORDER_WRAP)
