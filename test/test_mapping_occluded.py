"""Landmarks seen through a wall of the floor plan are dropped (unav_ros.mapping.occluded)."""

import numpy as np
import pytest

from unav_ros.mapping.occluded import drop_occluded, through_walls

# Two 4 m x 4 m rooms side by side; the wall between them at x = 4 has a door gap
# from z = 1.5 to z = 2.5.
WALLS = np.array([[[0, 0], [8, 0]], [[8, 0], [8, 4]], [[8, 4], [0, 4]], [[0, 4], [0, 0]],
                  [[4, 0], [4, 1.5]], [[4, 2.5], [4, 4]]], np.float64)


def _pose(x: float, z: float) -> np.ndarray:
    """Camera-to-world (3, 4) at (x, 1, z), looking along +x, y down."""
    R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    return np.concatenate([R, [[x], [1.0], [z]]], axis=1)


# landmarks: 0 on the near face of the middle wall, 1 behind it in the next room,
# 2 in the next room seen through the door, 3 on the first room's floor, 4 0.1 m past
# the wall's centre line (the plan draws the centre line, the texture is on its face:
# within the margin)
XYZ = np.array([[3.95, 1.0, 0.8], [6.0, 1.0, 0.8], [6.0, 1.0, 2.0], [2.0, 2.0, 1.0],
                [4.1, 1.0, 3.2]])


def test_a_point_behind_a_wall_is_hidden_and_one_through_the_door_is_not():
    """Only the view whose ray meets the wall well before the point sees it through the wall."""
    poses = np.array([_pose(1.0, 1.0), _pose(1.0, 2.0)])
    ids = [np.array([0, 1, 2, 3, 4, -1]), np.array([-1, 2, 1, 0])]
    hidden = through_walls(XYZ, ids, poses, WALLS, unit_m=1.0, margin_m=0.3)
    assert hidden[0].tolist() == [False, True, False, False, False, False]
    # from (1, 2) the ray to landmark 1 at (6, 0.8) meets the wall's lower piece
    assert hidden[1].tolist() == [False, False, True, False]


def test_drop_occluded_removes_the_landmark_for_every_view_and_renumbers():
    """A landmark hidden from one view goes from all; the ids of the rest stay consistent."""
    # view 1 stands in the next room: landmark 1 is in plain sight there, and landmark 3
    # (in the first room) lies behind the wall for it
    poses = np.array([_pose(1.0, 1.0), _pose(5.0, 1.0)])
    ids = [np.array([0, 1, 2, -1]), np.array([1, 2, 4, 3])]
    kept = drop_occluded(XYZ, ids, poses, WALLS, unit_m=1.0, margin_m=0.3)
    assert kept.dropped == 2 and kept.observations == 2
    assert len(kept.xyz) == 3
    for gone in (1, 3):
        assert not any(np.allclose(x, XYZ[gone]) for x in kept.xyz)
    for view_ids, before in zip(kept.landmark_ids, ids):
        assert len(view_ids) == len(before)
        for new, old in zip(view_ids, before):
            if old in (1, 3) or old < 0:
                assert new == -1
            else:
                assert np.allclose(kept.xyz[new], XYZ[old])
    assert kept.summary() == {'dropped': 2, 'kept': 3, 'observations_through_walls': 2}


def test_map_units_scale_the_margin():
    """The margin is in metres: in map units it spans margin_m / unit_m."""
    poses = np.array([_pose(1.0, 3.2)])
    ids = [np.array([4])]           # 0.1 units behind the wall's centre line
    assert not through_walls(XYZ, ids, poses, WALLS, unit_m=1.0, margin_m=0.3)[0][0]
    assert not through_walls(XYZ, ids, poses, WALLS, unit_m=0.5, margin_m=0.3)[0][0]
    assert through_walls(XYZ, ids, poses, WALLS, unit_m=10.0, margin_m=0.3)[0][0]


@pytest.mark.slow   # builds a map of the small site
def test_on_a_built_map_the_landmarks_behind_walls_are_wrong(small_site, tmp_path_factory):
    """
    The ORB test map built without the filter: what it would drop is wrong by the sim's truth.

    Measured on that map: 15 % of the triangulated landmarks dropped, 97 % of them more
    than 0.3 m off the true surface along their ray; the share more than 0.3 m off goes
    from 17 % to 3 %.
    """
    import os
    from unav_ros import mapfile
    from unav_ros.bench.landmark_truth import landmark_errors
    from unav_ros.mapping.plan_landmarks import metres_per_unit, walls_in_map_frame
    from unav_ros.mapping.sim_maps import cached_map
    from unav_ros.sim import load_site
    root = os.environ.get('UNAV_MAP_CACHE') or tmp_path_factory.mktemp('maps')
    data = mapfile.load_map(cached_map(small_site, root, 'quick', drop_occluded=False,
                                       plan_landmarks=False))
    ids = [np.asarray(data.features[i].landmark_ids) for i in range(len(data.views))]
    hidden = through_walls(data.landmarks_xyz, ids, data.views.cam_to_world,
                           walls_in_map_frame(data.boundaries_px, data.T),
                           metres_per_unit(data.T, data.meters_per_pixel))
    dropped = np.zeros(len(data.landmarks_xyz), bool)
    for view_ids, h in zip(ids, hidden):
        dropped[view_ids[h]] = True
    err = landmark_errors(data.landmarks_xyz, ids, data.views.cam_to_world,
                          load_site(small_site))
    wrong = err > 0.3
    assert dropped.sum() >= 100
    assert wrong[dropped].mean() >= 0.9
    assert wrong[~dropped].mean() < 0.5 * wrong.mean()
