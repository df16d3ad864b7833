"""Query-time triangulation: 3D points for query matches from two known reference views."""

import math

import numpy as np
from pinhole_helpers import look_pose, project as pinhole_project
import pytest

from unav_ros.localization import Localizer, LocalizerConfig
from unav_ros.localization.query_tracks import triangulate_query_matches
from unav_ros.mapfile import FeatureStore, load_map, save_map, ViewFeatures

W, H, F = 640, 480, 500.0
INTRINSICS = [W, H, F, F, (W - 1) / 2, (H - 1) / 2]


def project(pose, xyz):
    return pinhole_project(pose, xyz, F, (W, H))


@pytest.fixture
def two_views():
    """Return a wall of points seen by views 0 and 1 (1.5 m apart) and 2 (at 0's centre)."""
    rng = np.random.default_rng(1)
    xyz = np.column_stack([rng.uniform(-2, 2, 60), rng.uniform(-1, 1, 60),
                           rng.uniform(5.0, 7.0, 60)])
    poses = np.stack([look_pose([0, 0, 0], 0), look_pose([1.5, 0, 0], -10),
                      look_pose([0, 0, 0], 5)])
    kps = [project(p, xyz) for p in poses]
    return xyz, poses, np.tile(INTRINSICS, (3, 1)), kps


def identity_matches(n, offset=0):
    """Query keypoint i matched to reference keypoint i (plus ``offset`` on the query side)."""
    return np.stack([np.arange(n) + offset, np.arange(n)], axis=1)


def test_points_are_recovered_from_two_views(two_views):
    xyz, poses, intr, kps = two_views
    m = identity_matches(len(xyz))
    q, pts = triangulate_query_matches([m, m], [0, 1], kps[:2], poses, intr, np.zeros(0))
    assert len(q) == len(xyz)
    assert np.abs(pts - xyz[q]).max() < 1e-6


def test_skipped_keypoints_and_same_centre_views_give_nothing(two_views):
    xyz, poses, intr, kps = two_views
    m = identity_matches(len(xyz))
    q, _ = triangulate_query_matches([m, m], [0, 1], kps[:2], poses, intr, np.arange(10))
    assert len(q) == len(xyz) - 10 and q.min() == 10
    # views 0 and 2 share a centre: no baseline, no point
    q, _ = triangulate_query_matches([m, m], [0, 2], [kps[0], kps[2]], poses, intr,
                                     np.zeros(0))
    assert len(q) == 0
    # one candidate alone gives no pair
    q, _ = triangulate_query_matches([m], [0], kps[:1], poses, intr, np.zeros(0))
    assert len(q) == 0


def test_inconsistent_matches_are_rejected(two_views):
    xyz, poses, intr, kps = two_views
    m0 = identity_matches(len(xyz))
    m1 = np.stack([np.arange(len(xyz)), np.roll(np.arange(len(xyz)), 7)], axis=1)  # wrong
    m1[:20] = m0[:20]  # the first 20 are right
    q, pts = triangulate_query_matches([m0, m1], [0, 1], kps[:2], poses, intr, np.zeros(0))
    right = q < 20
    assert right.sum() == 20 and np.abs(pts[right] - xyz[q[right]]).max() < 1e-6
    # two views cannot reject a wrong match that happens to lie on the epipolar line
    assert (~right).sum() <= 4, q[~right]


def test_narrow_rays_are_rejected(two_views):
    xyz, poses, intr, kps = two_views
    m = identity_matches(len(xyz))
    near = poses.copy()
    near[1, :, 3] = [0.05, 0.0, 0.0]  # 5 cm baseline: rays meet at ~0.5 deg at 6 m
    kp1 = project(near[1], xyz)
    q, _ = triangulate_query_matches([m, m], [0, 1], [kps[0], kp1], near, intr, np.zeros(0),
                                     min_angle_deg=2.0)
    assert len(q) == 0
    q, _ = triangulate_query_matches([m, m], [0, 1], [kps[0], kp1], near, intr, np.zeros(0),
                                     min_angle_deg=0.1)
    assert len(q) == len(xyz)


@pytest.fixture
def map_without_landmarks(accuracy_map, tmp_path):
    """Return the accuracy map with every keypoint's landmark link removed."""
    data = load_map(accuracy_map, with_features=True)
    data.features = FeatureStore.from_list([
        ViewFeatures(f.keypoints, f.descriptors, f.scores,
                     np.full(len(f.keypoints), -1, np.int64)) for f in data.features])
    save_map(tmp_path / 'map', data)
    return tmp_path / 'map'


def test_a_map_without_landmarks_still_gives_poses(map_without_landmarks, small_site):
    """With no landmark links at all, PnP runs only on query-time triangulated points."""
    import csv
    import json
    mpp = json.loads((small_site / 'site.json').read_text())['meters_per_pixel']
    rows = list(csv.DictReader((small_site / 'queries' / 'queries.csv').open()))[:9]
    errors = {}
    for tri in (False, True):
        loc = Localizer.from_map_dir(map_without_landmarks,
                                     LocalizerConfig(triangulate_matches=tri))
        errors[tri] = []
        for row in rows:
            res = loc.localize(small_site / 'queries' / row['image'])
            if res.ok and res.position_source == 'pnp':
                errors[tri].append(math.hypot(res.x_px - float(row['x_px']),
                                              res.y_px - float(row['y_px'])) * mpp)
    print('PnP poses without landmarks: off', errors[False], 'on', errors[True])
    assert errors[False] == []
    assert len(errors[True]) >= 4 and np.median(errors[True]) < 0.5
