"""
How true a synthetic map's landmarks are: depth along each ray against the sim's surfaces.

For every ``step``-th view of a map built from a generated site, each landmark the
view observes is taken to the floor frame (the site's true SLAM frame), and the
ray from the view's camera through it is cast in the site's 3D world
(:func:`unav_ros.sim.render.cast_rays`, furniture included): the error is the
difference between the landmark's distance and the true surface's. Landmarks seen
from two views or more are triangulated ones; a landmark of one observation is a
floor-plan landmark (:mod:`unav_ros.mapping.plan_landmarks`).
"""

from typing import Dict, Sequence

import numpy as np


def landmark_truth(map_data, site, step: int = 3) -> Dict[str, float]:
    """Return keypoint shares with 3D by source and the share within 0.1 m of the truth."""
    views, feats = map_data.views, map_data.features
    ids_all = [np.asarray(feats[i].landmark_ids) for i in range(len(views))]
    flat = np.concatenate([i[i >= 0] for i in ids_all]) if ids_all else np.zeros(0, int)
    seen = np.bincount(flat, minlength=len(map_data.landmarks_xyz))
    keypoints = sum(len(i) for i in ids_all)
    errors = {'triangulated': [], 'plan': []}
    for v in range(0, len(views), step):
        ids = ids_all[v][ids_all[v] >= 0]
        if not len(ids):
            continue
        err = depth_errors(site, views.cam_to_world[v], map_data.landmarks_xyz[ids])
        single = seen[ids] == 1
        errors['plan'].append(err[single])
        errors['triangulated'].append(err[~single])
    out = {'with_3d': float(len(flat) / max(keypoints, 1)),
           'plan_share': float((seen[flat] == 1).sum() / max(keypoints, 1))}
    for name, parts in errors.items():
        e = np.concatenate(parts) if parts else np.zeros(0)
        out[f'{name}_within_0.1m'] = float(np.mean(e < 0.1)) if len(e) else float('nan')
    return out


def landmark_errors(landmarks_xyz: np.ndarray, landmark_ids: Sequence[np.ndarray],
                    cam_to_world: np.ndarray, site) -> np.ndarray:
    """Return each landmark's depth error (metres) along the ray of its first observing view."""
    xyz = np.asarray(landmarks_xyz, np.float64).reshape(-1, 3)
    err = np.full(len(xyz), np.nan)
    for pose, ids in zip(np.asarray(cam_to_world, np.float64), landmark_ids):
        ids = np.unique(np.asarray(ids)[np.asarray(ids) >= 0])
        ids = ids[np.isnan(err[ids])]
        if not len(ids):
            continue
        err[ids] = depth_errors(site, pose, xyz[ids])
    return err


def depth_errors(site, cam_to_world: np.ndarray, points_xyz: np.ndarray) -> np.ndarray:
    """Return how far (metres) each map point lies from the true surface along the view's ray."""
    from unav_ros.sim.render import cast_rays
    centre = site.slam.slam_to_floor(np.asarray(cam_to_world)[:, 3][None])[0]
    ray = site.slam.slam_to_floor(points_xyz) - centre
    dist = np.linalg.norm(ray, axis=1)
    hits = cast_rays(site.world, centre, ray / np.maximum(dist[:, None], 1e-12))
    return np.abs(dist - hits.distance)
