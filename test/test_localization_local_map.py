"""Local-map refinement: landmark summaries, visibility, guided matching, pose refinement."""

import numpy as np
from pinhole_helpers import look_pose, project as pinhole_project
import pytest

from unav_ros.localization.local_map import (
    guided_matches, LandmarkIndex, refine_pose, visible_landmarks)
from unav_ros.localization.pnp import estimate_pose
from unav_ros.mapfile import FeatureStore, ViewFeatures

W, H, F = 640, 480, 500.0


def project(pose, xyz, focal=F):
    return pinhole_project(pose, xyz, focal, (W, H))


@pytest.fixture
def scene():
    """Landmarks on a wall and the floor in front of a reference view at the origin."""
    rng = np.random.default_rng(0)
    wall = np.column_stack([rng.uniform(-3, 3, 250), rng.uniform(-1.2, 1.4, 250),
                            np.full(250, 6.0) + rng.normal(0, 0.05, 250)])
    floor = np.column_stack([rng.uniform(-2, 2, 150), np.full(150, 1.5),
                             rng.uniform(2.5, 6.0, 150)])
    xyz = np.concatenate([wall, floor])
    desc = rng.normal(size=(len(xyz), 32)).astype(np.float32)
    desc /= np.linalg.norm(desc, axis=1, keepdims=True)
    ref = look_pose([0, 0, 0], 0)
    kp = project(ref, xyz).astype(np.float32)
    store = FeatureStore.from_list([ViewFeatures(kp, desc, np.ones(len(kp), np.float32),
                                                 np.arange(len(kp)))])
    return xyz, desc, ref, store, rng


def query_view(xyz, desc, pose, rng, distractors=200):
    """Query keypoints: landmark projections (+0.3 px noise) and random distractors."""
    uv = project(pose, xyz)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < W) & (uv[:, 1] >= 0) & (uv[:, 1] < H)
    kp = uv[inside] + rng.normal(0, 0.3, (inside.sum(), 2))
    d = desc[inside] + rng.normal(0, 0.05, desc[inside].shape).astype(np.float32)
    extra_kp = rng.uniform([0, 0], [W, H], (distractors, 2))
    extra_d = rng.normal(size=(distractors, desc.shape[1])).astype(np.float32)
    return (np.concatenate([kp, extra_kp]).astype(np.float32),
            np.concatenate([d, extra_d]).astype(np.float32), np.nonzero(inside)[0])


def test_index_averages_observations(scene):
    xyz, desc, ref, store, _ = scene
    index = LandmarkIndex.from_map(store, ref[None], xyz)
    assert len(index) == len(xyz)
    np.testing.assert_allclose(index.descriptors, desc, atol=1e-6)
    rays = xyz / np.linalg.norm(xyz, axis=1, keepdims=True)
    np.testing.assert_allclose(index.directions, rays, atol=1e-9)


def test_visibility_drops_behind_outside_far_and_back_facing(scene):
    xyz, desc, ref, store, _ = scene
    index = LandmarkIndex.from_map(store, ref[None], xyz)
    ids, proj = visible_landmarks(index, ref, F, (W, H), 15.0, 60.0)
    uv = project(ref, xyz)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] <= W - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= H - 1)
    assert 300 < len(ids) and ids.tolist() == np.nonzero(inside)[0].tolist()
    np.testing.assert_allclose(proj, project(ref, xyz[ids]), atol=1e-6)
    turned = look_pose([0, 0, 0], 180)  # looking away: everything is behind
    assert len(visible_landmarks(index, turned, F, (W, H), 15.0, 60.0)[0]) == 0
    assert len(visible_landmarks(index, ref, F, (W, H), 4.0, 60.0)[0]) < len(xyz)
    # from the far side of the wall the surfaces face away from the camera
    behind = look_pose([0, 0, 12.0], 180)
    assert len(visible_landmarks(index, behind, F, (W, H), 15.0, 60.0)[0]) == 0
    assert len(visible_landmarks(index, behind, F, (W, H), 15.0, 180.0)[0]) > 0


def test_guided_matching_ratio_and_one_landmark_per_keypoint():
    """Ambiguous landmarks are dropped; a keypoint claimed twice goes to the closer one."""
    index = LandmarkIndex(np.zeros((4, 3)),
                          np.array([[1, 0], [0, 1], [0.9, 0.1], [0.96, 0.1]], np.float32),
                          np.zeros((4, 3)))
    keypoints = np.array([[10.0, 10.0], [12.0, 10.0], [100.0, 100.0]], np.float32)
    descriptors = np.array([[0.95, 0.1], [0.95, -0.1], [0, 1]], np.float32)
    ids = np.arange(4)
    proj = np.array([[11.0, 10.0], [100.0, 101.0], [10.5, 10.0], [10.0, 10.5]])
    kp, lm = guided_matches(index, ids, proj, keypoints, descriptors, radius_px=5.0, ratio=0.9)
    # landmark 0 is as close to keypoint 0 as to keypoint 1: rejected by the ratio test;
    # landmarks 2 and 3 both want keypoint 0, and 3 is closer; landmark 1 has keypoint 2
    assert sorted(zip(kp.tolist(), lm.tolist())) == [(0, 3), (2, 1)]
    far = guided_matches(index, ids, proj + 50.0, keypoints, descriptors, 5.0, 0.9)
    assert len(far[0]) == 0


def test_refinement_recovers_the_pose_from_a_rough_seed(scene):
    xyz, desc, ref, store, rng = scene
    index = LandmarkIndex.from_map(store, ref[None], xyz)
    truth = look_pose([0.4, 0.0, 0.8], 8.0)
    kp, d, seen = query_view(xyz, desc, truth, rng)
    # a seed from 15 correct 2D-3D matches, with 1 px noise, then a deliberately rough start
    pick = rng.choice(len(seen), 15, replace=False)
    seed = estimate_pose(kp[pick] + rng.normal(0, 1.0, (15, 2)), xyz[seen[pick]], (W, H),
                         450.0, 8.0, 10)
    assert seed.ok
    seed.cam_to_world = seed.cam_to_world.copy()
    seed.cam_to_world[:, 3] += [0.08, 0.0, -0.1]
    refined, q_idx, lm_ids = refine_pose(index, seed, kp, d, (W, H))
    assert refined.ok and refined is not seed
    assert refined.num_inliers >= 0.9 * len(seen)
    assert np.linalg.norm(refined.cam_to_world[:, 3] - truth[:, 3]) < 0.02
    assert abs(refined.focal_px - F) / F < 0.01
    # the matches it returns are the true landmark of each keypoint
    true_landmark = seen[np.minimum(q_idx, len(seen) - 1)]
    correct = np.isin(q_idx, np.arange(len(seen))) & (lm_ids == true_landmark)
    assert correct.mean() > 0.95


def test_refinement_keeps_a_pose_it_cannot_improve(scene):
    """Query keypoints that are all clutter: no pass improves the seed, which is returned."""
    xyz, desc, ref, store, rng = scene
    index = LandmarkIndex.from_map(store, ref[None], xyz)
    truth = look_pose([0.4, 0.0, 0.8], 8.0)
    kp, d, seen = query_view(xyz, desc, truth, rng)
    seed = estimate_pose(kp[:40], xyz[seen[:40]], (W, H), 450.0, 8.0, 10)
    clutter = rng.uniform([0, 0], [W, H], (300, 2)).astype(np.float32)
    refined, q_idx, _ = refine_pose(index, seed, clutter, d[-300:], (W, H))
    assert seed.ok and refined is seed and len(q_idx) == 0
