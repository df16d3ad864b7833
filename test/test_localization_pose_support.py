"""Pose support: a query pose checked against each candidate's verified matches."""

import numpy as np
from pinhole_helpers import look_pose, project as pinhole_project

from unav_ros.cameras import pinhole_matrix
from unav_ros.localization.pose_support import epipolar_support, supported_share, supporting
from unav_ros.localization.verification import verify_matches

W, H, F = 640, 480, 500.0
K = pinhole_matrix(F, W, H)


def project(pose, xyz):
    return pinhole_project(pose, xyz, F, (W, H))


def scene():
    """Return a wall of points, the query pose, a view beside it and a view elsewhere."""
    rng = np.random.default_rng(3)
    wall = np.column_stack([rng.uniform(-3, 3, 200), rng.uniform(-1.2, 1.2, 200),
                            rng.uniform(5.0, 7.0, 200)])
    query = look_pose([0.0, 0.0, 0.0], 0.0)
    near = look_pose([0.8, 0.0, -0.5], -8.0)
    far = look_pose([9.0, 0.0, 4.0], 95.0)
    return wall, query, near, far


def test_right_matches_agree_and_row_keeping_wrong_ones_do_not():
    wall, query, near, far = scene()
    q_kps = project(query, wall)
    right = np.stack([np.arange(len(wall))] * 2, axis=1)
    # a look-alike: the far view's keypoints on the same rows as the query's, in another
    # order along the row (what level cameras at one height give for repeated structure)
    rng = np.random.default_rng(4)
    far_kps = np.column_stack([rng.uniform(20, W - 20, len(wall)), q_kps[:, 1]])
    # verification by a fundamental matrix lets such matches through: the sideways step
    assert verify_matches(q_kps, far_kps).mean() > 0.9
    near_kps = project(near, wall)
    agree = epipolar_support(query, K, q_kps, [right, right], [near_kps, far_kps], [K, K],
                             [near, far], 4.0)
    assert agree[0] == len(wall)
    assert agree[1] < 0.2 * len(wall)
    assert supporting([len(wall)] * 2, agree, 0.5).tolist() == [True, False]


def test_a_wrong_pose_loses_the_support_of_the_right_view():
    wall, query, near, _ = scene()
    q_kps, near_kps = project(query, wall), project(near, wall)
    right = np.stack([np.arange(len(wall))] * 2, axis=1)
    moved = look_pose([1.5, 0.0, 1.0], 20.0)  # 1.8 m and 20 deg off
    agree = epipolar_support(moved, K, q_kps, [right], [near_kps], [K], [near], 4.0)
    assert agree[0] < 0.2 * len(wall)


def test_supported_share_counts_matches_of_the_named_candidates():
    counts, agree = [100, 300, 50, 10], [90, 20, 50, 0]
    assert supporting(counts, agree, 0.5).tolist() == [True, False, True, False]
    assert supported_share(counts, agree, 0.5, [0, 1]) == 0.25
    assert supported_share(counts, agree, 0.5, [0, 2]) == 1.0
    assert supported_share(counts, agree, 0.5, []) == 0.0
    assert supported_share([0], [0], 0.5, [0]) == 0.0
