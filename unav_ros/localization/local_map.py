"""
Pose refinement against the local map (guided matching).

A first PnP pose comes from the 2D-3D matches that query-to-view matching found,
and most of a view's matched keypoints have no landmark. This stage projects the
map's landmarks that the first pose should see into the query, pairs each with the
query keypoint near its projection whose descriptor is closest to the landmark's
(Lowe's ratio test among the keypoints within the radius), and estimates the pose
again from all of them. Each landmark's descriptor is the mean of its
observations' descriptors; its viewing direction is the mean direction from the
views that observed it. A landmark is "seen" when it lies in front of the camera,
inside the image, within ``max_distance_m`` and with its viewing direction within
``max_view_angle_deg`` of the query's (the surface faces the query as it faced the
map's views; this drops most landmarks behind walls).
"""

from dataclasses import dataclass
import logging
import math
from typing import Optional, Tuple

import numpy as np
from scipy.spatial import cKDTree

from unav_ros.localization.pnp import estimate_pose, FOV_RANGE_DEG, PnPResult

LOG = logging.getLogger(__name__)


@dataclass
class LandmarkIndex:
    """Per landmark: position, mean descriptor, mean viewing direction (unit, world)."""

    xyz: np.ndarray
    descriptors: np.ndarray
    directions: np.ndarray

    @classmethod
    def from_map(cls, features, cam_to_world: np.ndarray,
                 landmarks_xyz: np.ndarray) -> 'LandmarkIndex':
        """Summarise the observations of every landmark of a map's feature store."""
        xyz = np.asarray(landmarks_xyz, np.float64).reshape(-1, 3)
        dim = features.descriptor_dim
        desc_sum = np.zeros((len(xyz), dim), np.float32)
        dir_sum = np.zeros((len(xyz), 3), np.float64)
        count = np.zeros(len(xyz), np.int64)
        centres = np.asarray(cam_to_world, np.float64)[:, :, 3]
        row = 0
        for shard in features.shards:
            ids = np.asarray(shard.landmark_ids)
            seen = ids >= 0
            views = np.repeat(np.arange(row, row + len(shard)), np.diff(shard.offsets))
            row += len(shard)
            if not seen.any():
                continue
            lm = ids[seen]
            np.add.at(desc_sum, lm, np.asarray(shard.descriptors[seen], np.float32))
            rays = xyz[lm] - centres[views[seen]]
            rays /= np.maximum(np.linalg.norm(rays, axis=1, keepdims=True), 1e-9)
            np.add.at(dir_sum, lm, rays)
            np.add.at(count, lm, 1)
        desc = desc_sum / np.maximum(count, 1)[:, None]
        directions = dir_sum / np.maximum(np.linalg.norm(dir_sum, axis=1, keepdims=True), 1e-9)
        return cls(xyz, desc.astype(np.float32), directions)

    def __len__(self) -> int:
        return len(self.xyz)


@dataclass
class GuidedMatchOptions:
    """Search radii (px, one pass each), visibility limits and the ratio test."""

    radii_px: Tuple[float, ...] = (16.0, 6.0)
    max_distance_m: float = 15.0
    max_view_angle_deg: float = 60.0
    ratio: float = 0.9
    max_error_px: float = 4.0
    min_inliers: int = 12
    fov_range_deg: Tuple[float, float] = FOV_RANGE_DEG


def visible_landmarks(index: LandmarkIndex, cam_to_world: np.ndarray, focal_px: float,
                      image_size: Tuple[int, int], max_distance_m: float,
                      max_view_angle_deg: float) -> Tuple[np.ndarray, np.ndarray]:
    """Return (landmark ids, their projections (N, 2) in OpenCV pixels) the pose sees."""
    R, c = cam_to_world[:, :3], cam_to_world[:, 3]
    rel = index.xyz - c
    dist = np.linalg.norm(rel, axis=1)
    cam = rel @ R  # world -> camera: R^T (X - c)
    w, h = image_size
    z = cam[:, 2]
    front = (z > 0.1) & (dist < max_distance_m)
    u = focal_px * cam[:, 0] / np.where(front, z, 1.0) + (w - 1) / 2.0
    v = focal_px * cam[:, 1] / np.where(front, z, 1.0) + (h - 1) / 2.0
    inside = front & (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
    rays = rel / np.maximum(dist, 1e-9)[:, None]
    facing = np.einsum('ij,ij->i', rays, index.directions) >= math.cos(
        math.radians(max_view_angle_deg))
    ids = np.nonzero(inside & facing)[0]
    return ids, np.stack([u[ids], v[ids]], axis=1)


def self_distances(descriptors: np.ndarray) -> np.ndarray:
    """Squared L2 distance from each descriptor to the nearest other one of the same image."""
    d = np.asarray(descriptors, np.float32)
    if len(d) < 2:
        return np.full(len(d), np.inf, np.float32)
    sq = np.einsum('ij,ij->i', d, d)
    out = np.empty(len(d), np.float32)
    for a in range(0, len(d), 1024):  # blocks keep the distance matrix small
        block = sq[a:a + 1024, None] - 2.0 * d[a:a + 1024] @ d.T + sq[None]
        block[np.arange(len(block)), np.arange(a, a + len(block))] = np.inf
        out[a:a + 1024] = np.maximum(block.min(axis=1), 0.0)
    return out


def guided_matches(index: LandmarkIndex, ids: np.ndarray, projections: np.ndarray,
                   keypoints: np.ndarray, descriptors: np.ndarray, radius_px: float,
                   ratio: float, neighbours: int = 6,
                   self_dist: Optional[np.ndarray] = None) -> Tuple[np.ndarray, np.ndarray]:
    """
    Pair projected landmarks with query keypoints; return (keypoint idx, landmark ids).

    For each landmark, the keypoints within ``radius_px`` of its projection compete by
    L2 descriptor distance; the best one must beat the second by ``ratio`` (when
    there is one) and, with ``self_dist`` (see :func:`self_distances`), also the
    keypoint's nearest look-alike in the query: a keypoint on a repeated pattern
    (ceiling tiles, floor grid) cannot be told apart by its descriptor, and landmarks
    on such patterns support wrong poses shifted by the pattern's period. A
    keypoint claimed by several landmarks keeps the closest.
    """
    empty = np.zeros(0, np.int64)
    if not len(ids) or not len(keypoints):
        return empty, empty
    k = min(neighbours, len(keypoints))
    dist, nn = cKDTree(keypoints).query(projections, k=k, distance_upper_bound=radius_px)
    dist, nn = dist.reshape(len(ids), k), nn.reshape(len(ids), k)
    valid = np.isfinite(dist)
    nn_safe = np.where(valid, nn, 0)
    q = np.asarray(descriptors, np.float32)[nn_safe]  # (N, k, D)
    d = index.descriptors[ids][:, None, :]
    dd = np.where(valid, ((q - d) ** 2).sum(axis=2), np.inf)
    order = np.argsort(dd, axis=1)
    best = np.take_along_axis(dd, order[:, :1], axis=1)[:, 0]
    second = (np.take_along_axis(dd, order[:, 1:2], axis=1)[:, 0] if k > 1
              else np.full(len(ids), np.inf))
    kp_all = np.take_along_axis(nn_safe, order[:, :1], axis=1)[:, 0]
    ok = np.isfinite(best) & (best <= ratio ** 2 * second)
    if self_dist is not None:
        ok &= best <= ratio ** 2 * self_dist[kp_all]
    kp, lm, cost = kp_all[ok], ids[ok], best[ok]
    keep = np.lexsort((cost, kp))  # per keypoint, the lowest cost first
    first = np.ones(len(keep), bool)
    first[1:] = kp[keep][1:] != kp[keep][:-1]
    sel = keep[first]
    return kp[sel].astype(np.int64), lm[sel].astype(np.int64)


def refine_pose(index: LandmarkIndex, pose: PnPResult, keypoints: np.ndarray,
                descriptors: np.ndarray, image_size: Tuple[int, int],
                options: Optional[GuidedMatchOptions] = None
                ) -> Tuple[PnPResult, np.ndarray, np.ndarray]:
    """
    Refine a PnP pose with guided matches; return (pose, keypoint idx, landmark ids).

    Each pass searches the landmarks the current pose sees within its radius and
    re-estimates the pose (focal included, unless the pose's focal is known: then it
    stays fixed); a pass whose pose has fewer inliers than
    the current one is discarded and refinement stops. Returns the input pose (and
    empty arrays) when no pass improves it.
    """
    opts = options or GuidedMatchOptions()
    best, best_kp, best_lm = pose, np.zeros(0, np.int64), np.zeros(0, np.int64)
    if not pose.ok or not len(index):
        return best, best_kp, best_lm
    own = self_distances(descriptors)
    for radius in opts.radii_px:
        ids, proj = visible_landmarks(index, best.cam_to_world, best.focal_px, image_size,
                                      opts.max_distance_m, opts.max_view_angle_deg)
        kp, lm = guided_matches(index, ids, proj, keypoints, descriptors, radius, opts.ratio,
                                self_dist=own)
        trial = estimate_pose(keypoints[kp], index.xyz[lm], image_size, best.focal_px,
                              opts.max_error_px, opts.min_inliers, opts.fov_range_deg,
                              known_focal_px=(best.focal_px if pose.focal_source == 'known'
                                              else None))
        LOG.debug('guided matching at %.0f px: %d landmarks seen, %d matches, %d inliers',
                  radius, len(ids), len(kp), trial.num_inliers)
        if not trial.ok or trial.num_inliers < best.num_inliers:
            break
        best, best_kp, best_lm = trial, kp, lm
    return best, best_kp, best_lm
