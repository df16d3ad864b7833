"""
Which views to match: pairs that see the same surfaces, by co-visibility of known poses.

Every view casts a grid of rays (``cols`` x ``rows`` over its image) to the floor
plan's walls (placed in the map frame by the inverse of T); the points where they
meet a wall within ``max_depth_m`` are the view's samples of what it sees. A
sample is co-visible in another view (of another frame) when it projects into that
view's image in front of the camera, no wall of the plan stands between that
view's centre and it, and the two rays meet at a triangulation angle between
``min_angle_deg`` and ``max_angle_deg`` (too little parallax triangulates
nothing, too much and the descriptors no longer match). A pair's score is the
mean of the two views' shares of co-visible samples; every view keeps its
``per_view`` best partners above ``min_score``. Without a floor plan (no walls)
the samples lie at a few assumed depths (``depths_m``) along the image's middle
row and nothing occludes them.

Pairs through a wall score 0 and pairs that look the same way from neighbouring
frames but see different rooms are never chosen, unlike pairing each view with
the most parallel view of the nearest frames
(:func:`unav_ros.mapping.triangulation.select_pairs`, ``pairing: parallel``).
"""

import math
from typing import List, Optional, Sequence

import numpy as np

from unav_ros.mapping.plan_landmarks import cast_to_walls


def view_samples(pose: np.ndarray, intrinsics: np.ndarray, walls_xz: Optional[np.ndarray],
                 unit_m: float, cols: int = 12, rows: Sequence[float] = (0.3, 0.5, 0.7),
                 max_depth_m: float = 15.0,
                 depths_m: Sequence[float] = (2.0, 4.0, 8.0)) -> np.ndarray:
    """Return the sample points (N, 3) a view sees: on the walls, or at assumed depths."""
    w, h, fx, fy, cx, cy = (float(v) for v in intrinsics)
    us = (np.arange(cols) + 0.5) * w / cols
    R, c = pose[:, :3], pose[:, 3]
    if walls_xz is None or not len(walls_xz):
        cam = np.stack([(us - cx) / fx, np.zeros(cols), np.ones(cols)], axis=1)
        rays = cam @ R.T
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        return np.concatenate([c + rays * (d / unit_m) for d in depths_m])
    vs = np.asarray(rows, np.float64) * h
    uu, vv = np.meshgrid(us, vs)
    cam = np.stack([(uu.ravel() - cx) / fx, (vv.ravel() - cy) / fy, np.ones(uu.size)], axis=1)
    rays = cam @ R.T
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    t = cast_to_walls(c, rays, walls_xz)
    keep = np.isfinite(t) & (t * unit_m <= max_depth_m)
    return c + rays[keep] * t[keep, None]


def _crosses(o: np.ndarray, p: np.ndarray, walls_xz: np.ndarray, tol: float) -> np.ndarray:
    """Whether a wall crosses o -> p; ``o`` and ``p`` (..., 2) broadcast against each other."""
    o, d = o[..., None, :], (p - o)[..., None, :]                # (..., 1, 2)
    p0 = walls_xz[:, 0]                                          # (B, 2)
    e = walls_xz[:, 1] - p0
    w = p0 - o                                                   # (..., B, 2)
    denom = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    with np.errstate(divide='ignore', invalid='ignore'):
        t = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / denom   # along the way, 1: point
        s = (w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]) / denom
    length = np.linalg.norm(d[..., 0, :], axis=-1)[..., None]
    end = 1.0 - tol / np.maximum(length, 1e-9)
    return ((np.abs(denom) > 1e-12) & (t > 1e-9) & (t < end) & (s >= 0.0) & (s <= 1.0)).any(-1)


def wall_between(origins: np.ndarray, points: np.ndarray, walls_xz: np.ndarray,
                 tol: float) -> np.ndarray:
    """
    Return (N,): whether a wall crosses the segment from ``origins[n]`` to ``points[n]``.

    In the map frame's (x, z); walls are the plan's segments (B, 2, 2) there. A wall
    within ``tol`` (map units) of the point itself does not count: the point lies on its
    own wall.
    """
    o = np.asarray(origins, np.float64).reshape(-1, 3)[:, [0, 2]]
    p = np.asarray(points, np.float64).reshape(-1, 3)[:, [0, 2]]
    if not len(walls_xz) or not len(p):
        return np.zeros(len(p), bool)
    return _crosses(o, p, walls_xz, tol)


def blocked_by_walls(origins: np.ndarray, points: np.ndarray, walls_xz: np.ndarray,
                     tol: float) -> np.ndarray:
    """Return (F, N): :func:`wall_between` for every origin f and point n."""
    F, N = len(origins), len(points)
    if not len(walls_xz) or not F or not N:
        return np.zeros((F, N), bool)
    o = np.asarray(origins, np.float64)[:, [0, 2]][:, None, :]   # (F, 1, 2)
    p = np.asarray(points, np.float64)[:, [0, 2]][None, :, :]    # (1, N, 2)
    return _crosses(o, p, walls_xz, tol)


def covisibility_scores(cam_to_world: np.ndarray, intrinsics: np.ndarray,
                        frame_ids: Sequence[int], walls_xz: Optional[np.ndarray] = None,
                        unit_m: float = 1.0, min_angle_deg: float = 2.0,
                        max_angle_deg: float = 60.0, max_depth_m: float = 15.0,
                        **sample_options) -> np.ndarray:
    """Return the (V, V) matrix of co-visible shares: row i, the share of i's samples j sees."""
    poses = np.asarray(cam_to_world, np.float64)
    intrinsics = np.asarray(intrinsics, np.float64)
    frame_ids = np.asarray(frame_ids)
    V = len(poses)
    scores = np.zeros((V, V))
    frames, first, frame_row = np.unique(frame_ids, return_index=True, return_inverse=True)
    centres = poses[first, :, 3]
    reach = max_depth_m / unit_m
    cos_min, cos_max = math.cos(math.radians(max_angle_deg)), math.cos(math.radians(min_angle_deg))
    tol = 0.05 / unit_m
    for i in range(V):
        P = view_samples(poses[i], intrinsics[i], walls_xz, unit_m, max_depth_m=max_depth_m,
                         **sample_options)
        if not len(P):
            continue
        near = np.flatnonzero((np.linalg.norm(centres - poses[i, :, 3], axis=1) <= reach)
                              & (frames != frame_ids[i]))
        if not len(near):
            continue
        cand = np.flatnonzero(np.isin(frame_row, near))
        blocked = (blocked_by_walls(centres[near], P, walls_xz, tol)
                   if walls_xz is not None else np.zeros((len(near), len(P)), bool))
        blocked_of = blocked[np.searchsorted(near, frame_row[cand])]          # (J, N)
        R, c = poses[cand, :, :3], poses[cand, :, 3]
        rel = P[None] - c[:, None]                                            # (J, N, 3)
        X = np.einsum('jnk,jkl->jnl', rel, R)                                 # camera coords
        K = intrinsics[cand]
        z = np.where(X[..., 2] > 1e-6, X[..., 2], np.nan)
        u = K[:, None, 2] * X[..., 0] / z + K[:, None, 4]
        v = K[:, None, 3] * X[..., 1] / z + K[:, None, 5]
        inside = (u >= 0) & (u < K[:, None, 0]) & (v >= 0) & (v < K[:, None, 1])
        ray_i = P - poses[i, :, 3]
        ray_i /= np.linalg.norm(ray_i, axis=1, keepdims=True)
        cos = (np.einsum('jnk,nk->jn', rel, ray_i)
               / np.maximum(np.linalg.norm(rel, axis=2), 1e-12))
        parallax = (cos >= cos_min) & (cos <= cos_max)
        seen = inside & parallax & ~blocked_of
        scores[i, cand] = seen.mean(axis=1)
    return scores


def covisible_pairs(cam_to_world: np.ndarray, intrinsics: np.ndarray, frame_ids: Sequence[int],
                    walls_xz: Optional[np.ndarray] = None, unit_m: float = 1.0,
                    per_view: int = 5, min_score: float = 0.2, **options) -> np.ndarray:
    """Return view pairs (P, 2), i < j: every view's ``per_view`` best co-visible partners."""
    shares = covisibility_scores(cam_to_world, intrinsics, frame_ids, walls_xz, unit_m,
                                 **options)
    score = 0.5 * (shares + shares.T)
    pairs = set()
    for i in range(len(score)):
        order = np.argsort(-score[i], kind='stable')[:max(0, per_view)]
        pairs.update((min(i, int(j)), max(i, int(j))) for j in order if score[i, j] >= min_score)
    return np.array(sorted(pairs), np.int64).reshape(-1, 2)


def pairs_per_view(pairs: np.ndarray, n_views: int) -> List[int]:
    """Return how many pairs each view is in."""
    return np.bincount(np.asarray(pairs, np.int64).ravel(), minlength=n_views).tolist()
