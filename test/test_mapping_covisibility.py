"""Co-visibility pairing and guided matching (unav_ros.mapping.covisibility, triangulation)."""

import numpy as np

from unav_ros.mapping.covisibility import blocked_by_walls, covisible_pairs
from unav_ros.mapping.triangulation import (epipolar_mutual_nn, fundamental_from_poses,
                                            select_pairs)

INTR = np.array([640.0, 360.0, 417.0, 417.0, 319.5, 179.5])
K = np.array([[417.0, 0.0, 319.5], [0.0, 417.0, 179.5], [0.0, 0.0, 1.0]])

# Two 4 m x 4 m rooms side by side, a solid wall between them at x = 4 (no door).
WALLS = np.array([[[0, 0], [8, 0]], [[8, 0], [8, 4]], [[8, 4], [0, 4]], [[0, 4], [0, 0]],
                  [[4, 0], [4, 4]]], np.float64)


def _pose(x: float, z: float, yaw_deg: float) -> np.ndarray:
    """Camera-to-world (3, 4) at (x, 1, z) looking along yaw (0: +z, 90: +x), y down."""
    a = np.radians(yaw_deg)
    R = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    return np.concatenate([R, [[x], [1.0], [z]]], axis=1)


def _two_rooms():
    """Two frames per room, 4 views each (yaw 0, 90, 180, 270)."""
    centres = [(1.0, 1.5), (3.0, 2.5), (5.0, 1.5), (7.0, 2.5)]
    poses, frames = [], []
    for f, (x, z) in enumerate(centres):
        for yaw in (0.0, 90.0, 180.0, 270.0):
            poses.append(_pose(x, z, yaw))
            frames.append(f)
    return np.array(poses), np.array(frames)


def test_covisible_pairs_stay_in_their_room_and_join_views_of_one_wall():
    """Every pair joins the two frames of one room; views that face the same wall pair."""
    poses, frames = _two_rooms()
    pairs = covisible_pairs(poses, np.tile(INTR, (len(poses), 1)), frames, WALLS, 1.0,
                            per_view=3, min_score=0.2)
    assert len(pairs)
    room = frames // 2
    assert np.all(room[pairs[:, 0]] == room[pairs[:, 1]])          # none through the wall
    assert np.all(frames[pairs[:, 0]] != frames[pairs[:, 1]])      # no zero-baseline pair
    as_set = {tuple(p) for p in pairs.tolist()}
    for first in (0, 8):                  # in each room: the two views facing the same wall
        for k in range(4):
            assert (first + k, first + 4 + k) in as_set
    # facing away from each other, the two frames' views see nothing in common
    assert (0, 6) not in as_set and (8, 14) not in as_set


def test_parallel_pairs_cross_the_wall_that_covisible_pairs_respect():
    """The old rule pairs look-alike axes of the nearest frames, through the wall too."""
    poses, frames = _two_rooms()
    pairs = select_pairs(poses, frames, neighbours=3, max_angle_deg=60.0)
    room = frames // 2
    assert np.any(room[pairs[:, 0]] != room[pairs[:, 1]])


def test_blocked_by_walls_ignores_the_points_own_wall():
    """A segment ending on a wall is free; one crossing a wall on the way is blocked."""
    walls = np.array([[[4.0, 0.0], [4.0, 4.0]]])
    origins = np.array([[1.0, 1.0, 2.0]])
    points = np.array([[4.0, 1.0, 2.0], [6.0, 1.0, 2.0], [3.0, 1.0, 3.5]])
    assert blocked_by_walls(origins, points, walls, 0.05).tolist() == [[False, True, False]]


def test_guided_matching_picks_the_partner_on_the_epipolar_line():
    """With look-alike descriptors, the poses pick the true partner; off-line ones never."""
    rng = np.random.default_rng(0)
    pose_a, pose_b = _pose(1.0, 0.0, 0.0), _pose(2.0, 0.0, 0.0)
    X = np.stack([rng.uniform(-2, 4, 200), rng.uniform(-0.5, 2.5, 200),
                  rng.uniform(4, 8, 200)], axis=1)

    def project(pose):
        cam = (X - pose[:, 3]) @ pose[:, :3]
        return (cam[:, :2] / cam[:, 2:3]) * 417.0 + [319.5, 179.5]

    kp_a, kp_b = project(pose_a), project(pose_b)
    desc = rng.standard_normal((200, 32)).astype(np.float32)
    desc /= np.linalg.norm(desc, axis=1, keepdims=True)
    # view b: the true descriptors, plus an exact copy of each put off its epipolar line
    order = rng.permutation(200)
    kp_b_all = np.concatenate([kp_b[order], kp_b[order] + [0.0, 40.0]])
    desc_b = np.concatenate([desc[order], desc[order]]) + 0.01 * rng.standard_normal(
        (400, 32)).astype(np.float32)
    F = fundamental_from_poses(K, pose_a, K, pose_b)
    m = epipolar_mutual_nn(desc, desc_b, kp_a, kp_b_all, F, max_px=2.0, ratio=0.9)
    assert len(m) >= 190
    assert np.all(m[:, 1] < 200)                          # never the off-line copy
    assert np.all(order[m[:, 1]] == m[:, 0])              # the true partner
