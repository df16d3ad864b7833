"""
Landmarks from known poses: verified matching, tracks, triangulation.

The view pairs (:mod:`unav_ros.mapping.covisibility`, or :func:`select_pairs`:
views of neighbouring frames that look the same way) are matched either guided
by the known poses (:func:`epipolar_mutual_nn`: mutual nearest descriptors among
the keypoints near the epipolar line) or by a matcher (e.g. LighterGlue) whose
matches are then kept when they agree with the known relative pose (Sampson
distance to the epipolar line); matches are chained into tracks (connected
components over keypoints) and every track seen from at least two views is
triangulated by pycolmap's robust multi-view triangulation
(``pycolmap.estimate_triangulation``, reprojection-error LO-RANSAC).
"""

from dataclasses import dataclass
import logging
import math
import multiprocessing
from typing import Callable, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from unav_ros.colmap import pycolmap

LOG = logging.getLogger(__name__)

Progress = Optional[Callable[[int, int], None]]


@dataclass
class TriangulationResult:
    """Landmarks and the landmark id of every keypoint (-1 none), per view."""

    landmarks_xyz: np.ndarray
    landmark_ids: List[np.ndarray]
    reprojection_errors_px: np.ndarray
    num_pairs: int
    num_verified_matches: int
    num_tracks: int


def select_pairs(cam_to_world: np.ndarray, frame_ids: Sequence[int], neighbours: int,
                 max_angle_deg: float) -> np.ndarray:
    """
    Return view pairs (P, 2), i < j, worth matching.

    For every view, the ``neighbours`` nearest other frames (by camera centre) each
    give their view whose optical axis is closest to this view's, if within
    ``max_angle_deg``.
    """
    poses = np.asarray(cam_to_world, np.float64)
    frame_ids = np.asarray(frame_ids)
    frames, first = np.unique(frame_ids, return_index=True)
    if len(frames) < 2:
        return np.zeros((0, 2), np.int64)
    centres = poses[first, :, 3]
    axes = poses[:, :, 2]
    k = min(len(frames), neighbours + 1)
    _, near = cKDTree(centres).query(centres, k=k)
    views_of = {f: np.nonzero(frame_ids == f)[0] for f in frames}
    cos_max = math.cos(math.radians(max_angle_deg))
    pairs = set()
    for fi, frame in enumerate(frames):
        for other in np.atleast_1d(near[fi])[1:]:
            cand = views_of[frames[other]]
            for i in views_of[frame]:
                cos = axes[cand] @ axes[i]
                j = int(cand[np.argmax(cos)])
                if cos.max() >= cos_max:
                    pairs.add((min(i, j), max(i, j)))
    return np.array(sorted(pairs), np.int64).reshape(-1, 2)


def fundamental_from_poses(K_i: np.ndarray, pose_i: np.ndarray, K_j: np.ndarray,
                           pose_j: np.ndarray) -> np.ndarray:
    """Return F with ``x_j^T F x_i = 0`` from camera-to-world poses (3x4) and intrinsics."""
    R_i, c_i = pose_i[:, :3], pose_i[:, 3]
    R_j, c_j = pose_j[:, :3], pose_j[:, 3]
    R = R_j.T @ R_i
    t = R_j.T @ (c_i - c_j)
    tx = np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])
    return np.linalg.inv(K_j).T @ (tx @ R) @ np.linalg.inv(K_i)


def sampson_distance(F: np.ndarray, x_i: np.ndarray, x_j: np.ndarray) -> np.ndarray:
    """Return the Sampson distance (pixels) of correspondences (M, 2) under F."""
    xi = np.concatenate([x_i, np.ones((len(x_i), 1))], axis=1)
    xj = np.concatenate([x_j, np.ones((len(x_j), 1))], axis=1)
    Fx = xi @ F.T
    Ftx = xj @ F
    num = np.einsum('ij,ij->i', xj, Fx)
    den = Fx[:, 0] ** 2 + Fx[:, 1] ** 2 + Ftx[:, 0] ** 2 + Ftx[:, 1] ** 2
    return np.abs(num) / np.sqrt(np.maximum(den, 1e-12))


def epipolar_mutual_nn(desc_i: np.ndarray, desc_j: np.ndarray, kp_i: np.ndarray,
                       kp_j: np.ndarray, F: np.ndarray, max_px: float = 3.0,
                       ratio: Optional[float] = 0.9) -> np.ndarray:
    """
    Return matches (M, 2): mutual nearest descriptors among the keypoints on the epipolar line.

    With known poses most false matches of a descriptor search are off the
    epipolar line; searching only within ``max_px`` (Sampson distance) of it
    leaves the true partner competing with a handful of keypoints instead of
    thousands. ``ratio``: Lowe's test against the second-best keypoint in the band
    (both directions), which drops repeated texture along the line.
    """
    if not len(desc_i) or not len(desc_j):
        return np.zeros((0, 2), np.int64)
    xi = np.concatenate([np.asarray(kp_i, np.float64), np.ones((len(kp_i), 1))], axis=1)
    xj = np.concatenate([np.asarray(kp_j, np.float64), np.ones((len(kp_j), 1))], axis=1)
    Fx = xi @ F.T                                       # epipolar lines in j (Ki, 3)
    Ftx = xj @ F                                        # epipolar lines in i (Kj, 3)
    den = ((Fx[:, 0] ** 2 + Fx[:, 1] ** 2)[:, None]
           + (Ftx[:, 0] ** 2 + Ftx[:, 1] ** 2)[None]).astype(np.float32)
    num = (Fx @ xj.T).astype(np.float32)
    off_band = num * num > (float(max_px) ** 2) * den
    d_i = np.asarray(desc_i, np.float32)
    d_j = np.asarray(desc_j, np.float32)
    # squared L2 distance: |a|^2 - 2 a.b + |b|^2
    dist = d_i @ d_j.T
    dist *= -2.0
    dist += np.einsum('ij,ij->i', d_i, d_i)[:, None]
    dist += np.einsum('ij,ij->i', d_j, d_j)[None]
    np.maximum(dist, 0.0, out=dist)
    dist[off_band] = np.inf
    rows, cols = np.arange(len(d_i)), np.arange(len(d_j))
    nn_ij = dist.argmin(axis=1)
    nn_ji = dist.argmin(axis=0)
    best = dist[rows, nn_ij]
    keep = np.isfinite(best) & (nn_ji[nn_ij] == rows)
    if ratio is not None:
        r2 = float(ratio) ** 2
        dist[rows, nn_ij] = np.inf                      # i's second-best in the band
        second_j = dist.min(axis=1)
        dist[rows, nn_ij] = best
        col_best = dist[nn_ji, cols]
        dist[nn_ji, cols] = np.inf                      # its partner's second-best
        second_i = dist.min(axis=0)[nn_ij]
        dist[nn_ji, cols] = col_best
        keep &= (best <= r2 * second_j) & (best <= r2 * second_i)
    idx = np.flatnonzero(keep)
    return np.stack([idx, nn_ij[idx]], axis=1).astype(np.int64)


def tracks_from_matches(num_keypoints: Sequence[int],
                        matches: Dict[Tuple[int, int], np.ndarray]) -> List[np.ndarray]:
    """
    Chain pairwise matches into tracks.

    Returns one (L, 2) array ``(view, keypoint)`` per track of length >= 2 that sees
    every view at most once (tracks that fold back onto a view are ambiguous and dropped).
    """
    offsets = np.concatenate([[0], np.cumsum(num_keypoints)]).astype(np.int64)
    total = int(offsets[-1])
    rows, cols = [], []
    for (i, j), m in matches.items():
        rows.append(offsets[i] + m[:, 0])
        cols.append(offsets[j] + m[:, 1])
    if not rows or total == 0:
        return []
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(r), np.int8), (r, c)), shape=(total, total))
    _, labels = connected_components(graph, directed=False)
    used = np.unique(np.concatenate([r, c]))
    view_of = np.searchsorted(offsets, used, side='right') - 1
    order = np.argsort(labels[used], kind='stable')
    used, view_of = used[order], view_of[order]
    bounds = np.flatnonzero(np.diff(labels[used])) + 1
    tracks = []
    for kp, views in zip(np.split(used, bounds), np.split(view_of, bounds)):
        if len(kp) >= 2 and len(np.unique(views)) == len(views):
            tracks.append(np.stack([views, kp - offsets[views]], axis=1))
    return tracks


def _pycolmap_camera(intrinsics: np.ndarray) -> 'pycolmap.Camera':
    w, h, fx, fy, cx, cy = (float(v) for v in intrinsics)
    # OpenCV pixel centres sit at integers, COLMAP's at +0.5: shift the principal point.
    return pycolmap.Camera(model='PINHOLE', width=int(w), height=int(h),
                           params=[fx, fy, cx + 0.5, cy + 0.5])


def _cam_from_world(pose: np.ndarray) -> 'pycolmap.Rigid3d':
    R, c = pose[:, :3], pose[:, 3]
    return pycolmap.Rigid3d(pycolmap.Rotation3d(R.T), -R.T @ c)


def reprojection_errors(xyz: np.ndarray, pose: np.ndarray, intrinsics: np.ndarray,
                        keypoints: np.ndarray) -> np.ndarray:
    """Return pixel distances between keypoints (M, 2) and projected points (M, 3) in a view."""
    xyz = np.asarray(xyz, np.float64).reshape(-1, 3)
    n = len(xyz)
    return projection_errors(xyz, np.broadcast_to(pose, (n, 3, 4)),
                             np.broadcast_to(intrinsics, (n, 6)), keypoints)


def projection_errors(xyz: np.ndarray, poses: np.ndarray, intrinsics: np.ndarray,
                      points: np.ndarray) -> np.ndarray:
    """Row-wise reprojection errors: point xyz[l] in view (poses[l], intrinsics[l])."""
    p = np.einsum('lji,lj->li', poses[:, :, :3], xyz - poses[:, :, 3])
    z = np.where(p[:, 2] > 1e-9, p[:, 2], np.nan)
    uv = np.stack([intrinsics[:, 2] * p[:, 0] / z + intrinsics[:, 4],
                   intrinsics[:, 3] * p[:, 1] / z + intrinsics[:, 5]], axis=1)
    points = np.asarray(points, np.float64).reshape(-1, 2)
    return np.hypot(uv[:, 0] - points[:, 0], uv[:, 1] - points[:, 1])


def verified_matches(pairs: np.ndarray, keypoints: Sequence[np.ndarray],
                     descriptors_of: Callable[[int], object], cam_to_world: np.ndarray,
                     intrinsics: np.ndarray, matcher=None, epipolar_px: float = 3.0,
                     ratio: Optional[float] = 0.9, progress: Progress = None,
                     on_pair: Optional[Callable[[Tuple[int, int], np.ndarray], None]] = None,
                     workers: int = 1) -> Dict[Tuple[int, int], np.ndarray]:
    """
    Return the matches of every pair that agree with the known poses.

    With a ``matcher`` (e.g. LighterGlue) its matches within ``epipolar_px`` (Sampson
    distance) are kept; without one the search is guided by the poses
    (:func:`epipolar_mutual_nn` on the descriptors, with ``ratio``).
    ``descriptors_of(i)`` returns the ``unav_ros.models.Features`` of view ``i``;
    ``on_pair((i, j), matches)`` is called after every pair (the build cache).
    Guided matching runs in ``workers`` processes (forked, so the features are
    shared); a learned matcher runs here, on its runtime's threads.
    """
    poses = np.asarray(cam_to_world, np.float64)
    intrinsics = np.asarray(intrinsics, np.float64)
    Ks = [np.array([[f[2], 0, f[4]], [0, f[3], f[5]], [0, 0, 1.0]]) for f in intrinsics]
    matches: Dict[Tuple[int, int], np.ndarray] = {}
    pairs = [(int(i), int(j)) for i, j in pairs]
    if matcher is None:
        _GUIDED.update(kp=keypoints, desc_of=descriptors_of, poses=poses, K=Ks,
                       px=float(epipolar_px), ratio=ratio)
        found = _guided_results(pairs, workers)
    else:
        found = (_learned_pair(matcher, descriptors_of, keypoints, poses, Ks, epipolar_px, i, j)
                 for i, j in pairs)
    try:
        # found first: after the last pair it is asked once more and ends its workers
        for n, (m, (i, j)) in enumerate(zip(found, pairs)):
            _count_pair(matches, on_pair, progress, n, len(pairs), i, j, m)
    finally:
        if hasattr(found, 'close'):
            found.close()          # ends the worker pool, also when interrupted
        _GUIDED.clear()
    return matches


# guided matching's inputs, read by the worker processes (fork: shared, not copied)
_GUIDED: Dict[str, object] = {}


def _guided_pair(pair: Tuple[int, int]) -> np.ndarray:
    i, j = pair
    g = _GUIDED
    F = fundamental_from_poses(g['K'][i], g['poses'][i], g['K'][j], g['poses'][j])
    fi, fj = g['desc_of'](i), g['desc_of'](j)
    return epipolar_mutual_nn(fi.descriptors, fj.descriptors, g['kp'][i], g['kp'][j], F,
                              g['px'], g['ratio'])


def _guided_results(pairs: List[Tuple[int, int]], workers: int) -> Iterator[np.ndarray]:
    """Guided matches of each pair, in order: in ``workers`` forked processes where possible."""
    if workers <= 1 or len(pairs) < 4 * workers or \
            'fork' not in multiprocessing.get_all_start_methods():
        yield from map(_guided_pair, pairs)
        return
    pool = multiprocessing.get_context('fork').Pool(workers)
    try:
        yield from pool.imap(_guided_pair, pairs, chunksize=4)
        pool.close()               # the workers exit by themselves ...
        pool.join()
    finally:
        pool.terminate()           # ... or, interrupted, are stopped


def _learned_pair(matcher, descriptors_of, keypoints, poses, Ks, epipolar_px, i, j):
    m = matcher.match(descriptors_of(i), descriptors_of(j)).indices
    if len(m):
        F = fundamental_from_poses(Ks[i], poses[i], Ks[j], poses[j])
        d = sampson_distance(F, keypoints[i][m[:, 0]], keypoints[j][m[:, 1]])
        m = m[d <= epipolar_px]
    return m


def _count_pair(matches, on_pair, progress, n, total, i, j, m) -> None:
    m = np.asarray(m, np.int64).reshape(-1, 2)
    if len(m):
        matches[(i, j)] = m
    if on_pair is not None:
        on_pair((i, j), m)
    if progress:
        progress(n + 1, total)


def triangulate_matches(keypoints: Sequence[np.ndarray], cam_to_world: np.ndarray,
                        intrinsics: np.ndarray, matches: Dict[Tuple[int, int], np.ndarray],
                        max_reprojection_px: float = 3.0, min_angle_deg: float = 1.0,
                        progress: Progress = None) -> TriangulationResult:
    """Chain matches into tracks and triangulate every track with the known poses."""
    poses = np.asarray(cam_to_world, np.float64)
    intrinsics = np.asarray(intrinsics, np.float64)
    tracks = tracks_from_matches([len(k) for k in keypoints], matches)
    n_verified = int(sum(len(m) for m in matches.values()))
    LOG.info('%d matched pairs, %d verified matches, %d tracks', len(matches), n_verified,
             len(tracks))
    options = pycolmap.EstimateTriangulationOptions()
    options.residual_type = pycolmap.TriangulationResidualType.REPROJECTION_ERROR
    options.ransac.max_error = float(max_reprojection_px)
    options.ransac.random_seed = 0  # the same inputs give the same map
    options.min_tri_angle = math.radians(min_angle_deg)
    cameras = {}
    rigids = {}
    ids = [np.full(len(k), -1, np.int64) for k in keypoints]
    xyz_out, errors = [], []
    for n, track in enumerate(tracks):
        views, kps = track[:, 0], track[:, 1]
        pts = np.array([keypoints[v][k] for v, k in zip(views, kps)], np.float64)
        cams = [cameras.setdefault(v, _pycolmap_camera(intrinsics[v])) for v in views]
        rigs = [rigids.setdefault(v, _cam_from_world(poses[v])) for v in views]
        result = pycolmap.estimate_triangulation(pts + 0.5, rigs, cams, options)
        if progress and n % 500 == 0:
            progress(n, len(tracks))
        if result is None:
            continue
        inl = np.asarray(result['inliers'], bool)
        if inl.sum() < 2:
            continue
        xyz = np.asarray(result['xyz'], np.float64).reshape(3)
        err = projection_errors(np.broadcast_to(xyz, (int(inl.sum()), 3)), poses[views[inl]],
                                intrinsics[views[inl]], pts[inl])
        good = np.isfinite(err) & (err <= max_reprojection_px)
        if good.sum() < 2:
            continue
        lid = len(xyz_out)
        xyz_out.append(xyz)
        for v, k in zip(views[inl][good], kps[inl][good]):
            ids[v][k] = lid
        errors.append(err[good])
    if progress:
        progress(len(tracks), len(tracks))
    return TriangulationResult(
        landmarks_xyz=np.array(xyz_out, np.float64).reshape(-1, 3), landmark_ids=ids,
        reprojection_errors_px=np.concatenate(errors) if errors else np.zeros(0),
        num_pairs=len(matches), num_verified_matches=n_verified, num_tracks=len(tracks))


def triangulate(keypoints: Sequence[np.ndarray], descriptors_of: Callable[[int], object],
                cam_to_world: np.ndarray, intrinsics: np.ndarray, pairs: np.ndarray,
                matcher=None, epipolar_px: float = 3.0, ratio: Optional[float] = 0.9,
                max_reprojection_px: float = 3.0, min_angle_deg: float = 1.0,
                progress: Progress = None) -> TriangulationResult:
    """Match the given view pairs (:func:`verified_matches`) and triangulate their tracks."""
    matches = verified_matches(pairs, keypoints, descriptors_of, cam_to_world, intrinsics,
                               matcher, epipolar_px, ratio, progress)
    result = triangulate_matches(keypoints, cam_to_world, intrinsics, matches,
                                 max_reprojection_px, min_angle_deg)
    result.num_pairs = len(pairs)
    return result
