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
landmark near it, or a single one that agrees, gets the point if its view's
landmarks agree with the plan as a whole, or, in a view with fewer than
``min_checked`` of them (a room mapped from one panorama has none), if the whole
map's do. A dozen landmarks are needed to judge a view by its own: a view facing
a wall at arm's length gets few triangulated points, from partners that see
that wall far off and at a slant, and 0.1-0.5 m of their depth error then
outvotes a plan that is right (in each of the six such views of small synthetic
seeds 0 and 3, 99-100 % of the plan points lay within 0.1 m of the true wall).

The floor is a plane too (``planes``): its height comes from the map's
triangulated landmarks (:func:`fit_plane`: the height that the largest share
of the rays meeting it see their landmarks at, a clear peak; none when no
height stands out) or is given
(``floor_m``, from the mapping camera's height). The ceiling is used only when
its height is given (``ceiling_m``, or ``ceiling_over_floor_m`` above the
floor): fitted, it is fooled by the signs and
lintels over doors seen through the plan's door gaps (a medium synthetic map fit
2.3 m for a 2.8 m ceiling), and a real ceiling is often too plain to match
anyway. A ray that meets such a plane before any wall, within
``plane_max_depth_m``, gets that point, under the same agreement rule (a
triangulated neighbour agrees when it lies within ``plane_tol_m`` of the
plane's height: depth is too loose a test along a grazing ray). In the hard
synthetic building's corridors most verified matches of a query lie on the
floor and the ceiling (up to 93 % of a candidate's), where the walls alone gave
them no 3D point.

The vertical direction is the map frame's axis T ignores (``y``); metres per
map unit come from T's scale and the plan's ``meters_per_pixel``.
"""

from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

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
    # or the floor / ceiling plane; added points by surface; plane heights (metres
    # relative to the cameras' median height, None: not found)
    added_by_surface: Tuple[int, int, int] = (0, 0, 0)   # walls, floor, ceiling
    floor_m: Optional[float] = None
    ceiling_m: Optional[float] = None

    def summary(self) -> dict:
        """Return the counts for the build summary: keypoints with 3D before, after; agreement."""
        n = max(self.keypoints, 1)
        walls, floor, ceiling = self.added_by_surface
        return {'added': int(len(self.xyz)), 'keypoints': self.keypoints,
                'with_3d_before': round(self.triangulated / n, 4),
                'with_3d_after': round((self.triangulated + len(self.xyz)) / n, 4),
                'triangulated_on_walls': round(self.triangulated_on_walls
                                               / max(self.triangulated_checked, 1), 4),
                'added_walls': walls, 'added_floor': floor, 'added_ceiling': ceiling,
                'floor_m': None if self.floor_m is None else round(self.floor_m, 3),
                'ceiling_m': None if self.ceiling_m is None else round(self.ceiling_m, 3)}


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


def _up_axis(poses: np.ndarray) -> np.ndarray:
    """Return the map frame's unit 'up': minus the mean of the views' camera y axes (down)."""
    down = poses[:, :, 1].mean(axis=0) if len(poses) else np.array([0.0, 1.0, 0.0])
    n = float(np.linalg.norm(down))
    return -down / n if n > 0 else np.array([0.0, -1.0, 0.0])


@dataclass
class PlaneRays:
    """The triangulated observations, as the plane fit sees them (heights in metres)."""

    camera_m: np.ndarray     # (N,) the observing camera's height over the cameras' median
    climb_m: np.ndarray      # (N,) metres of height per metre along the ray (+ up)
    wall_m: np.ndarray       # (N,) metres along the ray to the first wall (inf: none)
    landmark_m: np.ndarray   # (N,) the landmark's height over the cameras' median


def plane_rays(keypoints, ids_all, xyz_all, poses, intrinsics, walls, unit_m, up,
               base) -> PlaneRays:
    """Gather every triangulated observation's ray for :func:`fit_plane`."""
    parts = []
    for v, (kps, ids) in enumerate(zip(keypoints, ids_all)):
        tri = ids >= 0
        if not tri.any():
            continue
        R, c = poses[v][:, :3], poses[v][:, 3]
        rays = _view_rays(np.asarray(kps)[tri], intrinsics[v], R)
        rays = rays / np.linalg.norm(rays, axis=1, keepdims=True)
        wall = cast_to_walls(c, rays, walls) * unit_m
        h = (float(c @ up) - base) * unit_m
        parts.append((np.full(len(rays), h), rays @ up, wall,
                      (xyz_all[ids[tri]] @ up - base) * unit_m))
    if not parts:
        return PlaneRays(*[np.zeros(0)] * 4)
    return PlaneRays(*[np.concatenate(x) for x in zip(*parts)])


def fit_plane(obs: PlaneRays, heights_m: np.ndarray, tol_m: float = 0.1,
              max_depth_m: float = 15.0, wall_clear_m: float = 0.5, min_rays: int = 50,
              min_share: float = 0.25, contrast: float = 3.0,
              min_agreeing: int = 30) -> Optional[float]:
    """
    Return the height among ``heights_m`` that the largest share of rays agrees with, or None.

    For a candidate height, the rays that meet its plane at least ``wall_clear_m``
    before any wall of the plan (within ``max_depth_m``; nearer a wall, the wall's own
    landmarks sit at any height) should see landmarks at that height (within
    ``tol_m``). The height with the largest share of agreeing rays wins if at least
    ``min_rays`` rays meet it, ``min_agreeing`` of them agree, and its share is at
    least ``min_share`` and ``contrast`` times the median share of the candidates: a
    floor is a peak. The true floor of the synthetic maps: 31-64 % against 2-9 %
    elsewhere; landmarks spread over all heights convince no height.
    """
    shares, nears = [], []
    for height in np.asarray(heights_m, np.float64):
        with np.errstate(divide='ignore', invalid='ignore'):
            depth = (height - obs.camera_m) / obs.climb_m
        first = (depth > 0) & (depth < obs.wall_m - wall_clear_m) & (depth <= max_depth_m)
        n = int(first.sum())
        near = first & (np.abs(obs.landmark_m - height) <= tol_m)
        shares.append(near.sum() / n if n >= min_rays else np.nan)
        nears.append(near)
    shares = np.asarray(shares, np.float64)
    enough = np.isfinite(shares) & (np.array([n.sum() for n in nears]) >= min_agreeing)
    if not enough.any():
        return None
    k = int(np.argmax(np.where(enough, shares, -1.0)))
    if shares[k] < max(min_share, contrast * float(np.nanmedian(shares))):
        return None
    return float(np.median(obs.landmark_m[nears[k]]))   # the agreeing landmarks' height


FLOOR_SEARCH_M = np.arange(-2.5, -0.9 + 1e-9, 0.05)    # below the cameras


def _plane_depth(centre: np.ndarray, rays: np.ndarray, up: np.ndarray, unit_m: float,
                 base: float, floor_m: Optional[float],
                 ceiling_m: Optional[float]) -> Tuple[np.ndarray, np.ndarray]:
    """Return each ray's parameter to the floor or ceiling plane it meets (inf: none), which."""
    climb = rays @ up                                   # map units up per unit of t
    h = (float(centre @ up) - base) * unit_m            # camera height over the base, metres
    t = np.full(len(rays), np.inf)
    which = np.zeros(len(rays), np.int8)                # 1 floor, 2 ceiling
    with np.errstate(divide='ignore', invalid='ignore'):
        for plane_m, sign, code in ((floor_m, -1.0, 1), (ceiling_m, 1.0, 2)):
            if plane_m is None:
                continue
            tp = (plane_m - h) / unit_m / climb
            hit = (sign * climb > 1e-9) & (tp > 0)
            t = np.where(hit, tp, t)
            which = np.where(hit, code, which)
    return t, which


def _view_evidence(kps, ids, pose, intrinsics, walls, unit_m, xyz_all, band_m, depth_tol,
                   depth_tol_m, planes=None, plane_tol_m=0.3):
    """
    Surface points of a view's keypoints, which have one, which landmarks agree; surface.

    ``planes`` is (up, base, floor_m, ceiling_m, max_depth_m) or None (walls only);
    the surface code per keypoint is 0 none, 1 wall, 2 floor, 3 ceiling.
    """
    R, c = pose[:, :3], pose[:, 3]
    rays = _view_rays(kps, intrinsics, R)
    t = cast_to_walls(c, rays, walls)
    points = c + np.where(np.isfinite(t), t, 0.0)[:, None] * rays
    # height of the hit relative to the camera, in metres; 'down' is the camera's y axis
    down = R[:, 1] / np.linalg.norm(R[:, 1])
    rise_m = -((points - c) @ down) * unit_m
    in_band = np.isfinite(t) & (rise_m >= band_m[0]) & (rise_m <= band_m[1])
    surface = np.where(in_band, 1, 0).astype(np.int8)
    if planes is not None:
        up, base, floor_m, ceiling_m, max_depth_m = planes
        tp, which = _plane_depth(c, rays, up, unit_m, base, floor_m, ceiling_m)
        ray_m = np.linalg.norm(rays, axis=1) * unit_m
        first = np.isfinite(tp) & (tp < t)            # the floor or ceiling hides the wall
        plane = first & (tp * ray_m <= max_depth_m)
        surface = np.where(plane, which + 1, np.where(first, 0, surface)).astype(np.int8)
        t = np.where(plane, tp, t)
        points = c + np.where(np.isfinite(t), t, 0.0)[:, None] * rays
        in_band = surface > 0
    tri = ids >= 0
    depth_tri = np.linalg.norm(xyz_all[ids[tri]] - c, axis=1)
    depth_wall = t[tri] * np.linalg.norm(rays[tri], axis=1)
    tol = np.maximum(depth_tol * depth_tri, depth_tol_m / unit_m)
    checked = in_band[tri]
    agrees = checked & (np.abs(depth_wall - depth_tri) <= tol)
    if planes is not None:
        # on the floor or the ceiling, a landmark agrees when it is at the plane's height
        # (depth along a grazing ray is too loose a test: 5 cm of height is 3 % of depth)
        lm_height = (xyz_all[ids[tri]] @ up - base) * unit_m   # over the cameras' median
        for code, plane_m in ((2, floor_m), (3, ceiling_m)):
            on = surface[tri] == code
            if plane_m is not None and on.any():
                agrees[on] = np.abs(lm_height[on] - plane_m) <= plane_tol_m
    return points, in_band, tri, checked, agrees, surface


def plan_landmarks(keypoints: Sequence[np.ndarray], landmark_ids: Sequence[np.ndarray],
                   landmarks_xyz: np.ndarray, cam_to_world: np.ndarray,
                   intrinsics: np.ndarray, boundaries_px: np.ndarray, T: np.ndarray,
                   meters_per_pixel: float, band_m: Tuple[float, float] = (-1.2, 0.5),
                   radius_px: float = 40.0, min_neighbours: int = 2,
                   min_agreement: float = 0.75, depth_tol: float = 0.05,
                   depth_tol_m: float = 0.1, min_checked: int = 12, planes: bool = True,
                   plane_max_depth_m: float = 15.0, floor_m: Optional[float] = None,
                   ceiling_m: Optional[float] = None,
                   ceiling_over_floor_m: Optional[float] = None) -> PlanLandmarks:
    """
    Find landmarks for the keypoints without one, from the floor plan (see the module doc).

    ``floor_m`` / ``ceiling_m``: the floor's and the ceiling's heights relative to the
    cameras' median (metres, the floor's negative) when known; a floor left None is
    fitted from the landmarks, a ceiling left None is ``ceiling_over_floor_m`` above the
    floor (given or fitted) or none.
    """
    walls = walls_in_map_frame(boundaries_px, T)
    unit_m = metres_per_unit(T, meters_per_pixel)
    poses = np.asarray(cam_to_world, np.float64).reshape(-1, 3, 4)
    xyz_all = np.asarray(landmarks_xyz, np.float64).reshape(-1, 3)
    ids_all = [np.asarray(ids).reshape(-1) for ids in landmark_ids]
    if planes and len(poses):
        up = _up_axis(poses)
        base = float(np.median(poses[:, :, 3] @ up))
        if floor_m is None:
            obs = plane_rays(keypoints, ids_all, xyz_all, poses, intrinsics, walls, unit_m, up,
                             base)
            floor_m = fit_plane(obs, FLOOR_SEARCH_M, max_depth_m=plane_max_depth_m)
        floor_m = None if floor_m is None else float(floor_m)
        if ceiling_m is None and ceiling_over_floor_m and floor_m is not None:
            ceiling_m = floor_m + float(ceiling_over_floor_m)
        ceiling_m = None if ceiling_m is None else float(ceiling_m)
    else:
        floor_m = ceiling_m = None

    plane_args = (None if floor_m is None and ceiling_m is None else
                  (up, base, floor_m, ceiling_m, plane_max_depth_m))
    evidence = [_view_evidence(kps, ids, poses[v], intrinsics[v], walls, unit_m, xyz_all,
                               band_m, depth_tol, depth_tol_m, plane_args)
                for v, (kps, ids) in enumerate(zip(keypoints, ids_all))]
    checked_n = sum(int(e[3].sum()) for e in evidence)
    agree_n = sum(int(e[4].sum()) for e in evidence)
    map_ok = checked_n >= min_checked and agree_n >= min_agreement * checked_n
    new_xyz, kp_out, rows_out = [], [], []
    count = 0
    by_surface = np.zeros(4, np.int64)
    for kps, (points, in_band, tri, checked, agrees, surface) in zip(keypoints, evidence):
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
            # too few neighbours to vote: the view's verdict, unless one of them disagrees
            keep = np.array([agree_f[n].mean() >= min_agreement if len(n) >= min_neighbours
                             else (fallback and bool(agree_f[n].all())) for n in near], bool)
        else:
            keep = np.full(len(want), fallback)
        chosen = want[keep].astype(np.int64)
        by_surface += np.bincount(surface[chosen], minlength=4)
        rows_out.append(np.arange(len(chosen)) + count)
        count += len(chosen)
        kp_out.append(chosen)
        new_xyz.append(points[chosen])
    xyz = np.concatenate(new_xyz) if new_xyz else np.zeros((0, 3))
    return PlanLandmarks(xyz, kp_out, rows_out, sum(len(i) for i in ids_all),
                         sum(int((i >= 0).sum()) for i in ids_all), agree_n, checked_n,
                         tuple(int(v) for v in by_surface[1:]), floor_m, ceiling_m)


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
