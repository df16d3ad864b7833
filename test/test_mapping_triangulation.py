"""Tests of landmark triangulation with known poses (unav_ros.mapping.triangulation)."""

import numpy as np
import pytest

from unav_ros.mapping.poses import floorplan_frame_pose, pose_matrix
from unav_ros.mapping.slicing import view_pose
from unav_ros.mapping.triangulation import (fundamental_from_poses, reprojection_errors,
                                            sampson_distance, select_pairs, tracks_from_matches,
                                            triangulate)
from unav_ros.models import Matches

INTR = np.array([640, 360, 417.0, 417.0, 319.5, 179.5])
K = np.array([[417.0, 0, 319.5], [0, 417.0, 179.5], [0, 0, 1.0]])


def _rig(n_frames: int = 4, offsets=(0.0, 90.0, 180.0, 270.0)):
    """Return view poses (N, 3, 4) and frame ids of panoramas along a line, yaw 0."""
    poses, frames = [], []
    for f in range(n_frames):
        R, c = floorplan_frame_pose(100 + 20 * f, 100, 0.0, 1.5, 0.05)
        for off in offsets:
            poses.append(pose_matrix(*view_pose(R, c, off)))
            frames.append(f)
    return np.array(poses), frames


class _IdMatcher:
    """Match keypoints by the point id hidden in their descriptor (exact, for tests)."""

    def match(self, f0, f1):
        ids0, ids1 = f0[:, 0], f1[:, 0]
        common, i0, i1 = np.intersect1d(ids0, ids1, return_indices=True)
        return Matches(np.stack([i0, i1], axis=1), np.ones(len(common)))


def _observe(points, poses, noise_px=0.0, seed=0):
    rng = np.random.default_rng(seed)
    kps, descs = [], []
    for pose in poses:
        p = (points - pose[:, 3]) @ pose[:, :3]
        uv = (K @ (p / p[:, 2:3]).T).T[:, :2]
        ok = (p[:, 2] > 0.2) & (uv[:, 0] > 0) & (uv[:, 0] < 639) & (uv[:, 1] > 0) \
            & (uv[:, 1] < 359)
        kps.append(uv[ok] + rng.normal(0, noise_px, (ok.sum(), 2)) if noise_px else uv[ok])
        descs.append(np.nonzero(ok)[0][:, None].astype(np.float32))
    return kps, descs


def _points(n=400, seed=1):
    rng = np.random.default_rng(seed)
    # points on the walls of a box around the rig (X 3..11 m, Z 2..8 m, height 0..3 m)
    pts = []
    for _ in range(n):
        side = rng.integers(4)
        x, z, y = rng.uniform(3, 11), rng.uniform(2, 8), rng.uniform(0, 3)
        pts.append([(3.0, 11.0, x, x)[side], y, (z, z, 2.0, 8.0)[side]])
    return np.array(pts)


def test_select_pairs_links_neighbouring_frames_looking_alike():
    """Pairs join views of different frames whose axes are within the angle limit."""
    poses, frames = _rig()
    pairs = select_pairs(poses, frames, neighbours=2, max_angle_deg=30.0)
    assert len(pairs)
    frames = np.array(frames)
    assert np.all(frames[pairs[:, 0]] != frames[pairs[:, 1]])
    cos = np.einsum('ij,ij->i', poses[pairs[:, 0], :, 2], poses[pairs[:, 1], :, 2])
    assert np.all(cos > np.cos(np.radians(30.0)))


def test_sampson_distance_is_zero_for_true_correspondences():
    """Projections of one point satisfy the epipolar constraint of the known poses."""
    poses, _ = _rig(2, offsets=(0.0,))
    X = np.array([[7.0, 1.0, 6.0], [9.0, 2.5, 3.0]])
    uv = [(K @ (((X - p[:, 3]) @ p[:, :3]) / ((X - p[:, 3]) @ p[:, :3])[:, 2:3]).T).T[:, :2]
          for p in poses]
    F = fundamental_from_poses(K, poses[0], K, poses[1])
    assert np.all(sampson_distance(F, uv[0], uv[1]) < 1e-6)
    assert np.all(sampson_distance(F, uv[0], uv[1] + [0.0, 10.0]) > 1.0)


def test_tracks_chain_matches_and_drop_ambiguous_ones():
    """Matches 0-1 and 1-2 chain into one track; a track hitting a view twice is dropped."""
    matches = {(0, 1): np.array([[0, 0], [1, 1]]), (1, 2): np.array([[0, 3], [1, 4]]),
               (0, 2): np.array([[1, 2]])}
    tracks = tracks_from_matches([2, 2, 5], matches)
    assert [t.tolist() for t in tracks] == [[[0, 0], [1, 0], [2, 3]]]


@pytest.mark.parametrize('noise_px', [0.0, 0.5])
def test_triangulated_landmarks_match_the_truth(noise_px):
    """Landmarks land on the true points and reproject within the noise level."""
    poses, frames = _rig()
    points = _points()
    kps, descs = _observe(points, poses, noise_px)
    pairs = select_pairs(poses, frames, neighbours=3, max_angle_deg=60.0)
    result = triangulate(kps, lambda i: descs[i], poses, np.tile(INTR, (len(poses), 1)),
                         pairs, _IdMatcher(), epipolar_px=3.0, max_reprojection_px=3.0,
                         min_angle_deg=1.0)
    assert len(result.landmarks_xyz) > 200
    truth_of = {}
    for v, ids in enumerate(result.landmark_ids):
        for k in np.nonzero(ids >= 0)[0]:
            truth_of.setdefault(int(ids[k]), int(descs[v][k, 0]))
    err = [np.linalg.norm(result.landmarks_xyz[lid] - points[pid])
           for lid, pid in truth_of.items()]
    assert np.median(err) < (1e-6 if noise_px == 0 else 0.05)
    assert np.median(result.reprojection_errors_px) <= max(1e-6, 1.5 * noise_px)
    v = 0
    ids = result.landmark_ids[v]
    ok = ids >= 0
    e = reprojection_errors(result.landmarks_xyz[ids[ok]], poses[v], INTR, kps[v][ok])
    assert np.all(e <= 3.0)
