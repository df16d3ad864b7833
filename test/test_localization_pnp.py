"""Absolute pose with unknown focal length (pycolmap) on synthetic 2D-3D matches."""

import math

import numpy as np
import pytest

from unav_ros.localization.pnp import estimate_pose, pool_correspondences
from unav_ros.localization.query_image import focal_from_fov


def synthetic_view(fov_deg, n=200, outliers=0.2, noise_px=0.5, seed=0):
    """Return points2d, points3d, true cam_to_world, true focal for a 640x360 camera."""
    rng = np.random.default_rng(seed)
    w, h = 640, 360
    f = focal_from_fov(w, fov_deg)
    yaw = rng.uniform(-math.pi, math.pi)
    R = np.array([[math.cos(yaw), 0.0, math.sin(yaw)], [0.0, 1.0, 0.0],
                  [-math.sin(yaw), 0.0, math.cos(yaw)]])
    c = rng.uniform(-5, 5, 3) * [1, 0.1, 1]
    depth = rng.uniform(2.0, 12.0, n)
    uv = rng.uniform([0, 0], [w - 1, h - 1], (n, 2))
    rays = np.column_stack([(uv - [(w - 1) / 2, (h - 1) / 2]) / f, np.ones(n)])
    points3d = (rays * depth[:, None]) @ R.T + c
    points2d = uv + rng.normal(0, noise_px, uv.shape)
    bad = rng.random(n) < outliers
    points2d[bad] = rng.uniform([0, 0], [w - 1, h - 1], (int(bad.sum()), 2))
    return points2d, points3d, np.column_stack([R, c]), f


def rotation_error_deg(Ra, Rb):
    """Rotation error deg."""
    cos = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return math.degrees(math.acos(np.clip(cos, -1.0, 1.0)))


@pytest.mark.parametrize('fov_deg', [50.0, 70.0, 90.0])
def test_unknown_focal_is_recovered_from_a_wrong_guess(fov_deg):
    """Unknown focal is recovered from a wrong guess."""
    p2, p3, pose, f = synthetic_view(fov_deg, seed=int(fov_deg))
    res = estimate_pose(p2, p3, (640, 360), initial_focal_px=focal_from_fov(640, 65.0))
    assert res.ok, res.reason
    assert abs(res.focal_px - f) / f < 0.01
    assert np.linalg.norm(res.cam_to_world[:, 3] - pose[:, 3]) < 0.05
    assert rotation_error_deg(res.cam_to_world[:, :3], pose[:, :3]) < 0.3
    inliers_true = res.inliers.sum()
    assert 0.7 * 200 < inliers_true <= 200
    assert res.centre_covariance.shape == (3, 3)
    assert np.all(np.linalg.eigvalsh(res.centre_covariance) >= -1e-12)


def test_too_few_or_degenerate_correspondences_fail_cleanly():
    """Too few or degenerate correspondences fail cleanly."""
    p2, p3, _, _ = synthetic_view(60.0, n=5, outliers=0.0)
    res = estimate_pose(p2, p3, (640, 360), 500.0, min_inliers=4)
    assert not res.ok and 'too few' in res.reason
    rng = np.random.default_rng(3)
    res = estimate_pose(rng.uniform(0, 300, (80, 2)), rng.uniform(-1, 1, (80, 3)),
                        (640, 360), 500.0)
    assert not res.ok and res.reason
    res = estimate_pose(np.zeros((50, 2)), np.zeros((50, 3)), (640, 360), 500.0)
    assert not res.ok


def test_pooling_keeps_landmarked_pairs_once():
    """Pooling keeps landmarked pairs once."""
    m0 = np.array([[0, 0], [1, 1], [2, 2]])
    m1 = np.array([[0, 1], [3, 0], [4, 2]])
    ids0 = np.array([7, -1, 9])
    ids1 = np.array([8, 7, -1])
    q, lm = pool_correspondences([m0, m1], [ids0, ids1])
    assert sorted(zip(q.tolist(), lm.tolist())) == [(0, 7), (2, 9), (3, 8)]
    q, lm = pool_correspondences([], [])
    assert len(q) == len(lm) == 0


def test_heading_from_bearings_corrects_the_reference_heading():
    """Heading from bearings corrects the reference heading."""
    from unav_ros.localization.bearing import heading_from_bearings
    rng = np.random.default_rng(4)
    bearings = rng.uniform(-20, 20, 50)  # degrees, seen from the reference
    f_ref, f_q = 500.0, 400.0
    ref = np.column_stack([319.5 + f_ref * np.tan(np.radians(bearings)), np.full(50, 180.0)])
    q = np.column_stack([319.5 + f_q * np.tan(np.radians(bearings - 12.0)), np.full(50, 180.0)])
    q[:5, 0] = rng.uniform(0, 640, 5)  # outliers
    assert heading_from_bearings(350.0, q, f_q, 319.5, ref, f_ref, 319.5) == pytest.approx(
        2.0, abs=0.5)
    assert heading_from_bearings(90.0, np.zeros((0, 2)), f_q, 0, ref[:0], f_ref, 0) == 90.0


def test_focal_outside_the_fov_range_is_replaced_by_the_initial_guess():
    """
    A field of view outside the plausible range makes PnP re-run with the focal fixed.

    The true camera has a 100 deg FOV; with a range that excludes it the pose is
    estimated again at the initial 65 deg focal (so that focal is reported), and with
    the default range the true focal is found.
    """
    p2, p3, pose, f = synthetic_view(100.0, outliers=0.0, seed=5)
    initial = focal_from_fov(640, 65.0)
    free = estimate_pose(p2, p3, (640, 360), initial)
    assert free.ok and abs(free.focal_px - f) / f < 0.01
    fixed = estimate_pose(p2, p3, (640, 360), initial, max_error_px=40.0,
                          fov_range_deg=(30.0, 90.0))
    assert fixed.ok and fixed.focal_px == pytest.approx(initial)
    # a wrong fixed focal cannot explain the points as well as the true one does
    assert fixed.num_inliers <= free.num_inliers
