"""Landmarks from the floor plan (unav_ros.mapping.plan_landmarks): a crafted room, a map."""

import numpy as np

from unav_ros import mapfile
from unav_ros.geometry import apply_floorplan_transform
from unav_ros.mapping.plan_landmarks import (add_plan_landmarks, cast_to_walls,
                                             plan_landmarks)
from unav_ros.mapping.poses import floorplan_frame_pose, floorplan_frame_transform, pose_matrix
from unav_ros.navigation.segments import SegmentIndex
from unav_ros.sim import load_site

MPP = 0.05
ROOM_PX = np.array([[[0, 0], [200, 0]], [[200, 0], [200, 200]], [[200, 200], [0, 200]],
                    [[0, 200], [0, 0]]], np.float64)     # a 10 m square room
INTRINSICS = np.array([640, 360, 500.0, 500.0, 319.5, 179.5])


def _camera():
    """Return a camera 1.5 m high at the room's centre facing +x (the wall x = 10 m)."""
    R, c = floorplan_frame_pose(100.0, 100.0, 0.0, 1.5, MPP)
    return pose_matrix(R, c), R, c


def _truth(uv, R, c):
    """Points where the pixels' rays meet the wall x = 10 m (the camera faces it)."""
    fx, fy, cx, cy = INTRINSICS[2:]
    rays = np.stack([(uv[:, 0] - cx) / fx, (uv[:, 1] - cy) / fy, np.ones(len(uv))], 1) @ R.T
    t = (10.0 - c[0]) / rays[:, 0]
    return c + t[:, None] * rays


def _grid():
    u, v = np.meshgrid(np.arange(20, 640, 20.0), np.arange(10, 360, 10.0))
    return np.stack([u.ravel(), v.ravel()], 1)


def test_cast_to_walls_hits_the_nearest_wall():
    """A ray meets the nearest wall in front of it; one parallel to every wall meets none."""
    walls = np.array([[[4.0, -1.0], [4.0, 1.0]], [[2.0, -1.0], [2.0, 1.0]]])
    t = cast_to_walls(np.zeros(3), np.array([[1.0, 0.3, 0.0], [-1.0, 0.0, 0.0],
                                             [0.0, 0.0, 1.0]]), walls)
    assert np.isclose(t[0], 2.0) and np.isinf(t[1]) and np.isinf(t[2])


def test_plan_landmarks_lie_on_the_wall_and_reproject_exactly():
    """Keypoints without 3D get the wall point of their ray: within 1 mm of the truth, 1 px."""
    P, R, c = _camera()
    uv = _grid()
    xyz_true = _truth(uv, R, c)
    ids = np.full(len(uv), -1)
    tri = np.arange(0, len(uv), 3)                 # a third triangulated (exactly)
    ids[tri] = np.arange(len(tri))
    found = plan_landmarks([uv], [ids], xyz_true[tri], P[None], INTRINSICS[None], ROOM_PX,
                           floorplan_frame_transform(MPP), MPP)
    kp, rows = found.keypoint_ids[0], found.landmark_rows[0]
    assert len(kp) > 0.2 * len(uv) and np.all(ids[kp] == -1)
    assert np.abs(found.xyz[rows] - xyz_true[kp]).max() < 1e-3
    # only within the band: 1.2 m below to 0.5 m above the camera (up is -y in this frame)
    rise = found.xyz[rows][:, 1] - c[1]
    assert rise.min() >= -1.2 - 1e-9 and rise.max() <= 0.5 + 1e-9
    X = (found.xyz[rows] - c) @ R
    proj = np.stack([500 * X[:, 0] / X[:, 2] + 319.5, 500 * X[:, 1] / X[:, 2] + 179.5], 1)
    assert np.abs(proj - uv[kp]).max() < 1.0
    assert found.triangulated_on_walls == found.triangulated_checked > 0
    xyz, new_ids = add_plan_landmarks(xyz_true[tri], [ids], found)
    assert np.all(new_ids[0][kp] >= len(tri)) and np.allclose(xyz[new_ids[0][kp]], found.xyz)
    assert np.array_equal(new_ids[0][tri], ids[tri])


def test_keypoints_on_furniture_get_no_plan_landmark():
    """Where the triangulated neighbours stand 3 m in front of the wall, nothing is added."""
    P, R, c = _camera()
    uv = _grid()
    xyz = _truth(uv, R, c)
    box = (uv[:, 0] < 320)                        # the left half sees a cabinet 3 m away
    xyz[box] = c + (xyz[box] - c) * (3.0 / (10.0 - c[0]))
    ids = np.full(len(uv), -1)
    tri = np.arange(0, len(uv), 3)
    ids[tri] = np.arange(len(tri))
    found = plan_landmarks([uv], [ids], xyz[tri], P[None], INTRINSICS[None], ROOM_PX,
                           floorplan_frame_transform(MPP), MPP, radius_px=30.0)
    kp = found.keypoint_ids[0]
    assert len(kp) > 0
    assert np.all(uv[kp, 0] >= 320 - 30)          # none deep in the cabinet's half
    assert found.triangulated_on_walls < found.triangulated_checked


def test_a_view_without_landmarks_follows_the_whole_map():
    """
    Give a view no triangulation reached (a room of one panorama) what the map says.

    Plan landmarks when the map's landmarks agree with the plan, none when they
    do not.
    """
    P, R, c = _camera()
    uv = _grid()
    xyz = _truth(uv, R, c)
    ids_a = np.full(len(uv), -1)
    tri = np.arange(0, len(uv), 3)
    ids_a[tri] = np.arange(len(tri))
    ids_b = np.full(len(uv), -1)                  # the second view: no landmark at all
    args = ([uv, uv], [ids_a, ids_b])
    rest = (np.stack([P, P]), np.stack([INTRINSICS, INTRINSICS]), ROOM_PX,
            floorplan_frame_transform(MPP), MPP)
    agree = plan_landmarks(*args, xyz[tri], *rest)
    assert len(agree.keypoint_ids[1]) > 0.3 * len(uv)
    off = plan_landmarks(*args, c + (xyz[tri] - c) * 0.5, *rest)   # the map disagrees
    assert len(off.keypoint_ids[1]) == 0 and len(off.keypoint_ids[0]) == 0


def test_plan_landmarks_on_a_built_map_lie_on_the_true_walls(small_map, small_site):
    """
    Put the added landmarks of a built map on the site's true walls.

    The synthetic building's map (SLAM frame, arbitrary scale); its triangulated
    landmarks mostly agree with the plan too.
    """
    data = mapfile.load_map(small_map)
    feats = [data.features[i] for i in range(len(data.views))]
    found = plan_landmarks([f.keypoints for f in feats], [f.landmark_ids for f in feats],
                           data.landmarks_xyz, data.views.cam_to_world, data.views.intrinsics,
                           data.boundaries_px, data.T, data.meters_per_pixel)
    summary = found.summary()
    assert summary['with_3d_after'] > summary['with_3d_before'] + 0.05, summary
    assert summary['triangulated_on_walls'] > 0.8, summary
    site = load_site(small_site)
    px = apply_floorplan_transform(data.T, found.xyz)
    walls = site.full_height_walls_px
    d = SegmentIndex(walls, 10.0).min_distance(px, px)
    assert np.percentile(d * site.meters_per_pixel, 95) < 0.1


def test_landmarks_of_the_built_map_are_true_to_the_sim_surfaces(small_map, small_site):
    """Depth along each observing ray against the sim's surfaces (unav bench hard's figure)."""
    from unav_ros.bench.landmark_truth import landmark_truth
    truth = landmark_truth(mapfile.load_map(small_map), load_site(small_site), step=6)
    assert truth['plan_share'] > 0.1 and truth['with_3d'] > truth['plan_share']
    assert truth['plan_within_0.1m'] > 0.9, truth
    assert truth['triangulated_within_0.1m'] > 0.7, truth
