"""
Triangulated landmarks the floor plan rules out: points a view could only see through a wall.

A landmark observed by a view lies along that view's ray; if a wall of the plan
(placed in the map frame by the inverse of T) crosses the ray more than
``margin_m`` before the point, the view cannot have seen it: the match that made
the track was wrong (a repeated texture, a keypoint matched along the epipolar
line to the wrong depth). Such a point is not only useless but harmful: PnP at
query time trusts it, and :mod:`unav_ros.mapping.plan_landmarks` reads it as
evidence that the view's keypoints do not lie on the walls and refuses the view
its plan landmarks. Every landmark with at least one such observation is dropped.

A wall within ``margin_m`` of the point along the ray is the point's own wall
(the plan draws a wall's centre line, the texture is on its face) or a door jamb
the ray grazes; it does not count. Door gaps are gaps in the plan, so what a view
sees through a door is kept.
"""

from dataclasses import dataclass
from typing import List, Sequence

import numpy as np

from unav_ros.mapping.covisibility import wall_between


@dataclass
class OccludedLandmarks:
    """The landmarks kept (re-numbered ids per view) and what was dropped."""

    xyz: np.ndarray
    landmark_ids: List[np.ndarray]
    dropped: int          # landmarks seen through a wall by at least one of their views
    observations: int     # observations that were seen through a wall

    def summary(self) -> dict:
        """Return the counts for the build summary."""
        return {'dropped': self.dropped, 'kept': int(len(self.xyz)),
                'observations_through_walls': self.observations}


def through_walls(landmarks_xyz: np.ndarray, landmark_ids: Sequence[np.ndarray],
                  cam_to_world: np.ndarray, walls_xz: np.ndarray, unit_m: float,
                  margin_m: float = 0.3) -> List[np.ndarray]:
    """Return, per view, whether each keypoint's landmark lies behind a wall for that view."""
    xyz = np.asarray(landmarks_xyz, np.float64).reshape(-1, 3)
    poses = np.asarray(cam_to_world, np.float64).reshape(-1, 3, 4)
    out = []
    for pose, ids in zip(poses, landmark_ids):
        ids = np.asarray(ids).reshape(-1)
        hidden = np.zeros(len(ids), bool)
        seen = np.nonzero(ids >= 0)[0]
        hidden[seen] = wall_between(np.broadcast_to(pose[:, 3], (len(seen), 3)),
                                    xyz[ids[seen]], walls_xz, margin_m / unit_m)
        out.append(hidden)
    return out


def drop_occluded(landmarks_xyz: np.ndarray, landmark_ids: Sequence[np.ndarray],
                  cam_to_world: np.ndarray, walls_xz: np.ndarray, unit_m: float,
                  margin_m: float = 0.3) -> OccludedLandmarks:
    """Drop every landmark a view of it sees through a wall; re-number the rest."""
    xyz = np.asarray(landmarks_xyz, np.float64).reshape(-1, 3)
    ids_all = [np.asarray(ids, np.int64).reshape(-1) for ids in landmark_ids]
    hidden = through_walls(xyz, ids_all, cam_to_world, walls_xz, unit_m, margin_m)
    bad = np.zeros(len(xyz), bool)
    for ids, h in zip(ids_all, hidden):
        bad[ids[h]] = True
    new_id = np.full(len(xyz), -1, np.int64)
    new_id[~bad] = np.arange(int((~bad).sum()))
    out = [np.where(ids >= 0, new_id[np.maximum(ids, 0)], -1) for ids in ids_all]
    return OccludedLandmarks(xyz[~bad], out, int(bad.sum()),
                             int(sum(int(h.sum()) for h in hidden)))
