"""
3D points for a query's matches from the reference views' known poses.

A query keypoint matched to keypoints of two reference views taken from different
places gives two rays from known camera centres; where they meet is a 3D point that
the map may not hold as a landmark (the map links keypoints only between the view
pairs it chose to match). On the synthetic building 72 of 411 views of the accuracy
map carry fewer than 20 landmarks, and the queries that see mostly such views had
too few 2D-3D matches for a pose, or a wrong one. The rays meet at the midpoint of
their closest approach; a point is kept when both rays point at it (positive
depth), they meet at an angle of at least ``min_angle_deg`` and it reprojects within
``max_error_px`` into both views. Per query keypoint the pair with the widest angle
wins.
"""

from typing import Sequence, Tuple

import numpy as np

from unav_ros.mapping.triangulation import projection_errors


def triangulate_query_matches(matches: Sequence[np.ndarray], rows: Sequence[int],
                              ref_keypoints: Sequence[np.ndarray], cam_to_world: np.ndarray,
                              intrinsics: np.ndarray, skip: np.ndarray,
                              min_angle_deg: float = 2.0, max_error_px: float = 3.0,
                              max_views: int = 6) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return (query keypoint indices (P,), points (P, 3)) triangulated from view pairs.

    :param matches: per candidate, (M_j, 2) rows (query keypoint, reference keypoint).
    :param rows: per candidate, its view row in ``cam_to_world`` / ``intrinsics``.
    :param ref_keypoints: per candidate, the (K_j, 2) keypoints of its view.
    :param cam_to_world: (V, 3, 4) ``[R | c]`` of every map view (OpenCV camera).
    :param intrinsics: (V, 6) ``(w, h, fx, fy, cx, cy)`` of every map view.
    :param skip: query keypoint indices that need no point (they have a landmark).
    :param max_views: per query keypoint, at most this many observations are paired.
    """
    q, view, uv = _observations(matches, rows, ref_keypoints, skip)
    empty = np.zeros(0, np.int64), np.zeros((0, 3), np.float64)
    if len(q) < 2:
        return empty
    a, b = _pairs(q, view, cam_to_world, max_views)
    if not len(a):
        return empty
    poses, intr = np.asarray(cam_to_world, np.float64), np.asarray(intrinsics, np.float64)
    ca, cb = poses[view[a], :, 3], poses[view[b], :, 3]
    da = _rays(poses[view[a]], intr[view[a]], uv[a])
    db = _rays(poses[view[b]], intr[view[b]], uv[b])
    x, sa, sb = _midpoints(ca, da, cb, db)
    cos = np.einsum('ij,ij->i', da, db)
    ok = (sa > 0) & (sb > 0) & (cos <= np.cos(np.radians(min_angle_deg)))
    # the mapping's reprojection (NaN behind a camera, which fails the test)
    ok &= projection_errors(x, poses[view[a]], intr[view[a]], uv[a]) <= max_error_px
    ok &= projection_errors(x, poses[view[b]], intr[view[b]], uv[b]) <= max_error_px
    if not ok.any():
        return empty
    qa, x, cos = q[a][ok], x[ok], cos[ok]
    order = np.lexsort((cos, qa))  # per keypoint, the widest angle (smallest cosine) first
    qa, x = qa[order], x[order]
    first = np.unique(qa, return_index=True)[1]
    return qa[first], x[first]


def _observations(matches: Sequence[np.ndarray], rows: Sequence[int],
                  ref_keypoints: Sequence[np.ndarray], skip: np.ndarray
                  ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flatten the matches to (query keypoint, view row, reference pixel), sorted by keypoint."""
    q, view, uv = [], [], []
    for m, row, kps in zip(matches, rows, ref_keypoints):
        m = np.asarray(m, np.int64).reshape(-1, 2)
        q.append(m[:, 0])
        view.append(np.full(len(m), int(row), np.int64))
        uv.append(np.asarray(kps, np.float64)[m[:, 1]].reshape(-1, 2))
    if not q:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2))
    q, view, uv = np.concatenate(q), np.concatenate(view), np.concatenate(uv)
    keep = ~np.isin(q, np.asarray(skip, np.int64))
    q, view, uv = q[keep], view[keep], uv[keep]
    order = np.argsort(q, kind='stable')
    return q[order], view[order], uv[order]


def _pairs(q: np.ndarray, view: np.ndarray, cam_to_world: np.ndarray,
           max_views: int) -> Tuple[np.ndarray, np.ndarray]:
    """Index pairs of observations of the same keypoint from different camera centres."""
    starts = np.flatnonzero(np.r_[True, q[1:] != q[:-1]])
    counts = np.diff(np.r_[starts, len(q)])
    pos = np.arange(len(q)) - np.repeat(starts, counts)  # place of each element in its group
    size = np.repeat(np.minimum(counts, max_views), counts)
    offsets = range(1, max_views)
    a = np.concatenate([np.flatnonzero(pos + o < size) for o in offsets])
    b = a + np.repeat(np.array(offsets), [np.count_nonzero(pos + o < size) for o in offsets])
    centres = np.asarray(cam_to_world, np.float64)[:, :, 3]
    apart = np.linalg.norm(centres[view[a]] - centres[view[b]], axis=1) > 1e-6
    return a[apart], b[apart]


def _rays(poses: np.ndarray, intr: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Return unit world directions of pixels ``uv`` of views (poses, intrinsics), row-wise."""
    d = np.stack([(uv[:, 0] - intr[:, 4]) / intr[:, 2], (uv[:, 1] - intr[:, 5]) / intr[:, 3],
                  np.ones(len(uv))], axis=1)
    d = np.einsum('lij,lj->li', poses[:, :, :3], d)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _midpoints(ca: np.ndarray, da: np.ndarray, cb: np.ndarray,
               db: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Midpoints of the closest approach of rays ca + s da and cb + t db, with s and t."""
    w = ca - cb
    b = np.einsum('ij,ij->i', da, db)
    d, e = np.einsum('ij,ij->i', da, w), np.einsum('ij,ij->i', db, w)
    denom = np.maximum(1.0 - b * b, 1e-12)  # unit directions: a = c = 1
    s, t = (b * e - d) / denom, (e - b * d) / denom
    return (ca + s[:, None] * da + cb + t[:, None] * db) / 2.0, s, t
