"""
Landmarks from the floor plan: where a keypoint's ray meets a wall, for those without one.

Triangulation gives 3D points only to keypoints matched between views; with
panoramas metres apart and plain walls most keypoints have none (2.7 % on a
real furnished house). Yet the map knows where the walls are: the floor plan's
boundaries, placed in the map's 3D frame by the inverse of T (Eq. 1), are
vertical planes. A view's keypoint whose viewing ray meets the nearest wall
between ``band_m`` (metres below and above the camera) is given that point,
if the triangulated landmarks of the same view near it in the image (within
``radius_px``) lie on the walls too: at least ``min_agreement`` of them within
``depth_tol`` (relative, at least ``depth_tol_m``) of the wall along their own
ray, where there are ``min_neighbours`` or more. A keypoint on furniture in
front of a wall, or one seen through a door the plan leaves open, has
neighbours that disagree and gets nothing. A keypoint with no triangulated
landmark near it gets the point if its view's landmarks agree with the plan as
a whole, or, in a view with fewer than ``min_checked`` of them (a room mapped
from one panorama has none), if the whole map's do.

The vertical direction is the map frame's axis T ignores (``y``); metres per
map unit come from T's scale and the plan's ``meters_per_pixel``.
"""

from dataclasses import dataclass
from typing import List, Sequence, Tuple

import numpy as np
from scipy.spatial import cKDTree

from unav_ros.geometry import transform_scale


@dataclass
class PlanLandmarks:
    """New landmarks (M, 3) and, per view, the keypoint ids they belong to; counts."""

    xyz: np.ndarray
    keypoint_ids: List[np.ndarray]   # per view: keypoint index of each new landmark
    landmark_rows: List[np.ndarray]  # per view: row in ``xyz`` of each of those keypoints
    keypoints: int                   # keypoints in all views
    triangulated: int                # keypoints with a triangulated landmark
    triangulated_on_walls: int       # of those, lying on the plan's walls (agreement)
    triangulated_checked: int        # of those, whose ray meets a wall within the band

    def summary(self) -> dict:
        """Return the counts for the build summary: keypoints with 3D before, after; agreement."""
        n = max(self.keypoints, 1)
        return {'added': int(len(self.xyz)), 'keypoints': self.keypoints,
                'with_3d_before': round(self.triangulated / n, 4),
                'with_3d_after': round((self.triangulated + len(self.xyz)) / n, 4),
                'triangulated_on_walls': round(self.triangulated_on_walls
                                               / max(self.triangulated_checked, 1), 4)}


def walls_in_map_frame(boundaries_px: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Return boundary segments (B, 2, 2) moved from plan pixels to the map frame's (x, z)."""
    A, t = np.asarray(T, np.float64)[:, :2], np.asarray(T, np.float64)[:, 2]
    segs = np.asarray(boundaries_px, np.float64).reshape(-1, 2)
    return (np.linalg.solve(A, (segs - t).T).T).reshape(-1, 2, 2)


def metres_per_unit(T: np.ndarray, meters_per_pixel: float) -> float:
    """Return metres per map-frame unit: T's scale (pixels per unit) times metres per pixel."""
    return transform_scale(T) * meters_per_pixel


def cast_to_walls(centre: np.ndarray, rays: np.ndarray, walls_xz: np.ndarray) -> np.ndarray:
    """
    Return the ray parameter of the nearest wall each ray meets (inf if none).

    ``rays`` (N, 3) are directions from ``centre`` (3,); walls are infinite
    vertical planes over the segments ``walls_xz`` (B, 2, 2) in (x, z).
    """
    o = np.asarray(centre, np.float64)[[0, 2]]
    d = np.asarray(rays, np.float64)[:, [0, 2]]
    out = np.full(len(d), np.inf)
    if not len(walls_xz) or not len(d):
        return out
    p0 = walls_xz[:, 0]
    e = walls_xz[:, 1] - p0                                  # (B, 2)
    w = p0 - o                                               # (B, 2)
    denom = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]   # d x e
    with np.errstate(divide='ignore', invalid='ignore'):
        t = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / denom
        s = (w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]) / denom
    hit = (np.abs(denom) > 1e-12) & (t > 1e-9) & (s >= 0.0) & (s <= 1.0)
    t = np.where(hit, t, np.inf)
    return t.min(axis=1)


def _view_rays(keypoints: np.ndarray, intrinsics: np.ndarray, R: np.ndarray) -> np.ndarray:
    _, _, fx, fy, cx, cy = intrinsics
    k = np.asarray(keypoints, np.float64).reshape(-1, 2)
    cam = np.stack([(k[:, 0] - cx) / fx, (k[:, 1] - cy) / fy, np.ones(len(k))], axis=1)
    return cam @ R.T


def _view_evidence(kps, ids, pose, intrinsics, walls, unit_m, xyz_all, band_m, depth_tol,
                   depth_tol_m):
    """Wall points of a view's keypoints, which are in the band, and which landmarks agree."""
    R, c = pose[:, :3], pose[:, 3]
    rays = _view_rays(kps, intrinsics, R)
    t = cast_to_walls(c, rays, walls)
    points = c + t[:, None] * rays
    # height of the hit relative to the camera, in metres; 'down' is the camera's y axis
    down = R[:, 1] / np.linalg.norm(R[:, 1])
    rise_m = -((points - c) @ down) * unit_m
    in_band = np.isfinite(t) & (rise_m >= band_m[0]) & (rise_m <= band_m[1])
    tri = ids >= 0
    depth_tri = np.linalg.norm(xyz_all[ids[tri]] - c, axis=1)
    depth_wall = t[tri] * np.linalg.norm(rays[tri], axis=1)
    tol = np.maximum(depth_tol * depth_tri, depth_tol_m / unit_m)
    checked = in_band[tri]
    agrees = checked & (np.abs(depth_wall - depth_tri) <= tol)
    return points, in_band, tri, checked, agrees


def plan_landmarks(keypoints: Sequence[np.ndarray], landmark_ids: Sequence[np.ndarray],
                   landmarks_xyz: np.ndarray, cam_to_world: np.ndarray,
                   intrinsics: np.ndarray, boundaries_px: np.ndarray, T: np.ndarray,
                   meters_per_pixel: float, band_m: Tuple[float, float] = (-1.2, 0.5),
                   radius_px: float = 40.0, min_neighbours: int = 2,
                   min_agreement: float = 0.75, depth_tol: float = 0.05,
                   depth_tol_m: float = 0.1, min_checked: int = 5) -> PlanLandmarks:
    """Find landmarks for the keypoints without one, from the floor plan (see the module doc)."""
    walls = walls_in_map_frame(boundaries_px, T)
    unit_m = metres_per_unit(T, meters_per_pixel)
    poses = np.asarray(cam_to_world, np.float64).reshape(-1, 3, 4)
    xyz_all = np.asarray(landmarks_xyz, np.float64).reshape(-1, 3)
    ids_all = [np.asarray(ids).reshape(-1) for ids in landmark_ids]
    evidence = [_view_evidence(kps, ids, poses[v], intrinsics[v], walls, unit_m, xyz_all,
                               band_m, depth_tol, depth_tol_m)
                for v, (kps, ids) in enumerate(zip(keypoints, ids_all))]
    checked_n = sum(int(e[3].sum()) for e in evidence)
    agree_n = sum(int(e[4].sum()) for e in evidence)
    map_ok = checked_n >= min_checked and agree_n >= min_agreement * checked_n
    new_xyz, kp_out, rows_out = [], [], []
    count = 0
    for kps, (points, in_band, tri, checked, agrees) in zip(keypoints, evidence):
        kps = np.asarray(kps, np.float64).reshape(-1, 2)
        want = np.nonzero(~tri & in_band)[0]
        # where no triangulated landmark is near, the view's agreement with the plan decides,
        # or the whole map's for a view without any (a room mapped from one panorama)
        if checked.sum() >= min_checked:
            fallback = bool(agrees.sum() >= min_agreement * checked.sum())
        else:
            fallback = map_ok
        if tri.any() and len(want):
            near = cKDTree(kps[tri]).query_ball_point(kps[want], radius_px)
            agree_f = agrees.astype(np.float64)
            keep = np.array([agree_f[n].mean() >= min_agreement if len(n) >= min_neighbours
                             else (fallback and not len(n)) for n in near], bool)
        else:
            keep = np.full(len(want), fallback)
        chosen = want[keep].astype(np.int64)
        rows_out.append(np.arange(len(chosen)) + count)
        count += len(chosen)
        kp_out.append(chosen)
        new_xyz.append(points[chosen])
    xyz = np.concatenate(new_xyz) if new_xyz else np.zeros((0, 3))
    return PlanLandmarks(xyz, kp_out, rows_out, sum(len(i) for i in ids_all),
                         sum(int((i >= 0).sum()) for i in ids_all), agree_n, checked_n)


def add_plan_landmarks(landmarks_xyz: np.ndarray, landmark_ids: Sequence[np.ndarray],
                       found: PlanLandmarks) -> Tuple[np.ndarray, List[np.ndarray]]:
    """Return the landmarks with ``found`` appended and the per-view ids pointing to them."""
    base = len(landmarks_xyz)
    xyz = np.concatenate([np.asarray(landmarks_xyz, np.float64).reshape(-1, 3), found.xyz])
    out = []
    for ids, kp, rows in zip(landmark_ids, found.keypoint_ids, found.landmark_rows):
        ids = np.array(ids, np.int64, copy=True).reshape(-1)
        ids[kp] = base + rows
        out.append(ids)
    return xyz, out
