"""Landmarks from the floor plan (unav_ros.mapping.plan_landmarks): a crafted room, a map."""

import numpy as np
import pytest

from unav_ros import mapfile
from unav_ros.geometry import apply_floorplan_transform
from unav_ros.mapping.plan_landmarks import (add_plan_landmarks, cast_to_walls, fit_plane,
                                             FLOOR_SEARCH_M, plan_landmarks, PlaneRays)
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


def _every_third(n):
    """Return landmark ids for n keypoints, a third triangulated (every third one), and those."""
    ids = np.full(n, -1)
    tri = np.arange(0, n, 3)
    ids[tri] = np.arange(len(tri))
    return ids, tri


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
    ids, tri = _every_third(len(uv))               # a third triangulated (exactly)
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


def test_floor_landmarks_from_the_floor_plane_the_landmarks_show():
    """
    Find the floor 1.5 m below from triangulated floor points; give the rest of the floor 3D.

    Keypoints in the lower part of the image see the floor before the wall: they get
    the floor's point (exact, reprojecting within 1 px); without the floor's peak in
    the landmarks (planes off) they get nothing.
    """
    P, R, c = _camera()
    u, v = np.meshgrid(np.arange(20, 640, 20.0), np.arange(332, 360, 2.0))
    uv = np.stack([u.ravel(), v.ravel()], 1)   # the floor 1.5 m down, before the wall 5 m away
    fx, fy, cx, cy = INTRINSICS[2:]
    rays = np.stack([(uv[:, 0] - cx) / fx, (uv[:, 1] - cy) / fy, np.ones(len(uv))], 1) @ R.T
    down = R[:, 1]
    t = 1.5 / (rays @ down)
    xyz_true = c + t[:, None] * rays
    ids, tri = _every_third(len(uv))
    args = ([uv], [ids], xyz_true[tri], P[None], INTRINSICS[None], ROOM_PX,
            floorplan_frame_transform(MPP), MPP)
    found = plan_landmarks(*args)
    assert abs(found.floor_m + 1.5) < 0.02 and found.ceiling_m is None
    kp, rows = found.keypoint_ids[0], found.landmark_rows[0]
    assert len(kp) == len(uv) - len(tri) and found.added_by_surface == (0, len(kp), 0)
    assert np.abs(found.xyz[rows] - xyz_true[kp]).max() < 1e-3
    X = (found.xyz[rows] - c) @ R
    proj = np.stack([fx * X[:, 0] / X[:, 2] + cx, fy * X[:, 1] / X[:, 2] + cy], 1)
    assert np.abs(proj - uv[kp]).max() < 1.0
    # a ceiling given over the floor: 2.8 m above the fitted floor, seen by no keypoint here
    ceiled = plan_landmarks(*args, ceiling_over_floor_m=2.8)
    assert ceiled.ceiling_m == pytest.approx(found.floor_m + 2.8)
    assert ceiled.added_by_surface == found.added_by_surface
    walls_only = plan_landmarks(*args, planes=False)
    assert walls_only.floor_m is None and len(walls_only.keypoint_ids[0]) == 0


def test_fit_plane_takes_the_height_the_rays_agree_with():
    """
    Find a floor 1.6 m down that 60 % of the downward rays see; none from a wall's spread.

    The rays meet each candidate height at their own depth; only the true floor has
    most of them see their landmark there. Landmarks spread over all heights (a wall
    seen at a slant) convince no height.
    """
    rng = np.random.default_rng(0)
    n = 2000
    climb = -rng.uniform(0.1, 0.6, n)                    # looking down, 6-37 deg
    floor = rng.random(n) < 0.6
    landmark = np.where(floor, -1.6 + rng.normal(0, 0.03, n), rng.uniform(-1.5, 1.0, n))
    rays = PlaneRays(np.zeros(n), climb, np.full(n, np.inf), landmark)
    assert abs(fit_plane(rays, FLOOR_SEARCH_M) + 1.6) < 0.02
    spread = PlaneRays(np.zeros(n), climb, np.full(n, np.inf), rng.uniform(-2.5, 1.0, n))
    assert fit_plane(spread, FLOOR_SEARCH_M) is None
    # rays that meet a wall first (closer than the floor) are not asked about the floor
    blocked = PlaneRays(np.zeros(n), climb, np.full(n, 0.5), landmark)
    assert fit_plane(blocked, FLOOR_SEARCH_M) is None


def test_keypoints_on_furniture_get_no_plan_landmark():
    """Where the triangulated neighbours stand 3 m in front of the wall, nothing is added."""
    P, R, c = _camera()
    uv = _grid()
    xyz = _truth(uv, R, c)
    box = (uv[:, 0] < 320)                        # the left half sees a cabinet 3 m away
    xyz[box] = c + (xyz[box] - c) * (3.0 / (10.0 - c[0]))
    ids, tri = _every_third(len(uv))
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
    ids_a, tri = _every_third(len(uv))
    ids_b = np.full(len(uv), -1)                  # the second view: no landmark at all
    args = ([uv, uv], [ids_a, ids_b])
    rest = (np.stack([P, P]), np.stack([INTRINSICS, INTRINSICS]), ROOM_PX,
            floorplan_frame_transform(MPP), MPP)
    agree = plan_landmarks(*args, xyz[tri], *rest)
    assert len(agree.keypoint_ids[1]) > 0.3 * len(uv)
    off = plan_landmarks(*args, c + (xyz[tri] - c) * 0.5, *rest)   # the map disagrees
    assert len(off.keypoint_ids[1]) == 0 and len(off.keypoint_ids[0]) == 0


def test_a_view_with_few_landmarks_is_judged_by_the_map():
    """
    A view facing a wall close by gets few triangulated points, and noisy ones.

    Eight landmarks, half of them 0.6 m off the wall 5 m away (beyond the 5 %
    tolerance): judged by its own, the view (4 of 8 agree) would get no plan
    landmark. Under a dozen, the map's landmarks decide (the other view's agree),
    except next to a landmark that disagrees; a lone agreeing neighbour does not veto.
    """
    P, R, c = _camera()
    uv = _grid()
    xyz = _truth(uv, R, c)
    ids_a, tri_a = _every_third(len(uv))
    cols = 31                                      # _grid(): u fastest, 20 px x 10 px apart
    few = np.array([r * cols + k for r in (14, 26) for k in (3, 11, 19, 27)])  # in the band
    off = few[1::2]                                # every other one lies 0.6 m short
    xyz_b = xyz[few].copy()
    shift = np.isin(few, off)
    depth = np.linalg.norm(xyz_b[shift] - c, axis=1, keepdims=True)
    xyz_b[shift] = c + (xyz_b[shift] - c) * (1 - 0.6 / depth)
    ids_b = np.full(len(uv), -1)
    ids_b[few] = len(tri_a) + np.arange(len(few))
    args = ([uv, uv], [ids_a, ids_b], np.concatenate([xyz[tri_a], xyz_b]),
            np.stack([P, P]), np.stack([INTRINSICS, INTRINSICS]), ROOM_PX,
            floorplan_frame_transform(MPP), MPP)
    found = plan_landmarks(*args, radius_px=40.0)
    kp = found.keypoint_ids[1]
    assert len(kp) > 400                          # of about 520 whose ray meets the band
    assert np.abs(found.xyz[found.landmark_rows[1]] - xyz[kp]).max() < 1e-3

    def near(points):
        return (np.linalg.norm(uv[kp][:, None] - uv[points][None], axis=2) <= 40).any(axis=1)
    assert not near(off).any()                     # a disagreeing neighbour vetoes
    assert near(np.setdiff1d(few, off)).sum() > 20  # an agreeing one does not
    # judged by its own eight, as with a threshold of 5 checked landmarks: nothing
    assert len(plan_landmarks(*args, radius_px=40.0, min_checked=5).keypoint_ids[1]) == 0


def _plan_landmarks_of(map_dir, **options):
    """Run plan_landmarks on a built map's triangulated landmarks (seen by two views or more)."""
    data = mapfile.load_map(map_dir)
    feats = [data.features[i] for i in range(len(data.views))]
    ids = [np.asarray(f.landmark_ids) for f in feats]
    flat = np.concatenate(ids)
    seen = np.bincount(flat[flat >= 0], minlength=len(data.landmarks_xyz))
    ids = [np.where((i >= 0) & (seen[np.maximum(i, 0)] >= 2), i, -1) for i in ids]
    return data, plan_landmarks([f.keypoints for f in feats], ids, data.landmarks_xyz,
                                data.views.cam_to_world, data.views.intrinsics,
                                data.boundaries_px, data.T, data.meters_per_pixel, **options)


def test_plan_landmarks_on_a_built_map_lie_on_the_true_walls_and_floor(small_map, small_site):
    """
    Put the added landmarks of a built map on the site's true walls and floor.

    The synthetic building's map (SLAM frame, arbitrary scale); its triangulated
    landmarks mostly agree with the plan too. The floor's height is given (the
    mapping camera's height): the ORB test map has too few triangulated floor points
    to fit it.
    """
    site = load_site(small_site)
    camera_m = float(site.meta['mapping']['camera_height_m'])
    data, found = _plan_landmarks_of(small_map, floor_m=-camera_m)
    summary = found.summary()
    assert summary['with_3d_after'] > summary['with_3d_before'] + 0.05, summary
    assert summary['triangulated_on_walls'] > 0.8, summary
    assert found.added_by_surface[0] > 0 and found.added_by_surface[1] > 0, summary
    assert found.added_by_surface[2] == 0 and found.ceiling_m is None   # never fitted
    px = apply_floorplan_transform(data.T, found.xyz)
    walls = site.full_height_walls_px
    d = SegmentIndex(walls, 10.0).min_distance(px, px) * site.meters_per_pixel
    height = site.slam.slam_to_floor(found.xyz)[:, 2]
    assert np.mean((d < 0.1) | (np.abs(height) < 0.05)) > 0.95
    # the points near the floor lie on it (the floor points, and wall points near the floor)
    assert np.percentile(np.abs(height[np.abs(height) < 0.5]), 95) < 0.05


def test_the_floor_is_fitted_from_the_accuracy_maps_landmarks(accuracy_map, small_site):
    """The default-models map's triangulated floor points give the floor within 5 cm (-1.62 m)."""
    camera_m = float(load_site(small_site).meta['mapping']['camera_height_m'])
    _, found = _plan_landmarks_of(accuracy_map)
    assert found.floor_m is not None and abs(found.floor_m + camera_m) < 0.05, found.summary()
    assert found.added_by_surface[1] > 1000, found.summary()


def test_landmarks_of_the_built_map_are_true_to_the_sim_surfaces(small_map, small_site):
    """Depth along each observing ray against the sim's surfaces (unav bench hard's figure)."""
    from unav_ros.bench.landmark_truth import landmark_truth
    truth = landmark_truth(mapfile.load_map(small_map), load_site(small_site), step=6)
    assert truth['plan_share'] > 0.1 and truth['with_3d'] > truth['plan_share']
    assert truth['plan_within_0.1m'] > 0.9, truth
    assert truth['triangulated_within_0.1m'] > 0.7, truth
