"""
Real photos: held-out frames of ../shared/data/fox localized against the other frames.

The map is built the way the mapping issue's perspective-photo input does it
(given poses, no floor plan): the 40 map photos are undistorted with the given
intrinsics and resized to 360x640, XFeat features are triangulated with
``unav_ros.mapping.triangulation`` from the given poses, VLAD is fitted on them.
Every 5th frame is held out and localized from its raw JPEG (distorted, unknown
focal length); the answer is the 6-DoF pose in the map's own 3D frame.
"""

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from unav_ros.localization import Localizer
from unav_ros.mapfile import FeatureStore, MapData, save_map, ViewFeatures, Views

FOX = Path(__file__).resolve().parents[2] / 'shared' / 'data' / 'fox'
SCALE = 1.0 / 3.0
HOLD_OUT_EVERY = 5


def fox_frames():
    """Return (meta, [(image path, OpenCV cam_to_world 3x4)]) of the frames that exist."""
    meta = json.loads((FOX / 'transforms.json').read_text())
    frames = []
    for f in meta['frames']:
        path = FOX / f['file_path']
        if path.exists():
            c2w = np.asarray(f['transform_matrix'], np.float64) @ np.diag([1.0, -1.0, -1.0, 1.0])
            frames.append((path, c2w[:3, :4]))
    return meta, sorted(frames, key=lambda x: x[0].name)


def small_intrinsics(meta):
    """Return K and distortion of the photos resized by SCALE (OpenCV pixel centres)."""
    K = np.array([[meta['fl_x'] * SCALE, 0.0, (meta['cx'] + 0.5) * SCALE - 0.5],
                  [0.0, meta['fl_y'] * SCALE, (meta['cy'] + 0.5) * SCALE - 0.5],
                  [0.0, 0.0, 1.0]])
    return K, np.array([meta['k1'], meta['k2'], meta['p1'], meta['p2']])


def build_fox_map(map_dir, frames, meta):
    """Map of the given photos: undistorted views, triangulated XFeat, VLAD (no floor plan)."""
    from unav_ros.mapping.triangulation import select_pairs, triangulate
    from unav_ros.models import get_extractor, get_global_descriptor, get_matcher
    K, dist = small_intrinsics(meta)
    size = (round(meta['w'] * SCALE), round(meta['h'] * SCALE))
    extractor = get_extractor('xfeat', {'max_keypoints': 1024})
    feats = []
    for path, _ in frames:
        small = cv2.resize(cv2.imread(str(path)), size, interpolation=cv2.INTER_AREA)
        feats.append(extractor.extract(cv2.undistort(small, K, dist)))
    poses = np.array([pose for _, pose in frames])
    intrinsics = np.tile([size[0], size[1], K[0, 0], K[1, 1], K[0, 2], K[1, 2]],
                         (len(frames), 1))
    matcher = get_matcher('mnn')
    pairs = select_pairs(poses, list(range(len(frames))), neighbours=4, max_angle_deg=60.0)
    tri = triangulate([f.keypoints for f in feats], lambda i: feats[i], poses, intrinsics,
                      pairs, matcher, epipolar_px=2.0, max_reprojection_px=2.0,
                      min_angle_deg=2.0)
    vlad = get_global_descriptor('vlad', {'num_clusters': 32, 'extractor': 'xfeat',
                                          'extractor_conf': {'max_keypoints': 1024}})
    vlad.fit([f.descriptors for f in feats])
    names = [p.name for p, _ in frames]
    data = MapData(
        site='fox', floor='', meters_per_pixel=None, floorplan_size=None, T=None,
        views=Views.from_poses(names, names, poses, intrinsics, None),
        features=FeatureStore.from_list([ViewFeatures(f.keypoints, f.descriptors, f.scores, ids)
                                         for f, ids in zip(feats, tri.landmark_ids)]),
        landmarks_xyz=tri.landmarks_xyz,
        global_descriptors=vlad.describe_batch([None] * len(feats), feats),
        global_state=vlad.state_dict(),
        models={'local': extractor.describe_model(), 'matcher': matcher.describe_model(),
                'global': vlad.describe_model()})
    save_map(map_dir, data)
    return map_dir


def rotation_error_deg(Ra, Rb):
    """Angle of Ra^T Rb in degrees."""
    return math.degrees(math.acos(np.clip((np.trace(Ra.T @ Rb) - 1.0) / 2.0, -1.0, 1.0)))


@pytest.fixture(scope='module')
def fox_results(tmp_path_factory):
    """Localize every held-out frame; return (results, true poses, scene size)."""
    if not (FOX / 'transforms.json').is_file():
        pytest.skip(f'real test photos not found at {FOX}')
    meta, frames = fox_frames()
    held = frames[::HOLD_OUT_EVERY]
    mapped = [f for i, f in enumerate(frames) if i % HOLD_OUT_EVERY]
    map_dir = build_fox_map(tmp_path_factory.mktemp('fox') / 'map', mapped, meta)
    loc = Localizer.from_map_dir(map_dir)
    results = [loc.localize(path) for path, _ in held]
    centres = np.array([pose[:, 3] for _, pose in frames])
    scene_size = float(np.linalg.norm(centres.max(axis=0) - centres.min(axis=0)))
    return results, [pose for _, pose in held], scene_size, meta


def test_held_out_fox_frames_are_localized_in_6dof(fox_results):
    """
    Held-out real photos get their 6-DoF pose with an unknown focal length.

    Thresholds: the given poses are COLMAP's (sub-pixel); the query is distorted (k1 0.06)
    and its principal point is assumed central (15 px off at full size), which biases
    the pose slightly. Measured here: centre error 0.3% of the scene (median, 1% max),
    rotation 0.5 deg (median, 0.8 max), focal 0.8%. Asserted with room: medians 2% and
    1.5 deg, 8 of 10 frames within 3% and 2 deg, focal within 3%, every frame localized.
    """
    results, poses, scene_size, meta = fox_results
    assert all(r.ok for r in results), [r.reason for r in results]
    centre_err = np.array([np.linalg.norm(r.cam_to_world[:, 3] - p[:, 3]) / scene_size
                           for r, p in zip(results, poses)])
    rot_err = np.array([rotation_error_deg(r.cam_to_world[:, :3], p[:, :3])
                        for r, p in zip(results, poses)])
    focal_err = np.array([abs(r.focal_px - meta['fl_x']) / meta['fl_x'] for r in results])
    print(f'fox: scene size {scene_size:.2f}; centre error / scene size median '
          f'{np.median(centre_err):.4f} max {centre_err.max():.4f}; rotation error median '
          f'{np.median(rot_err):.2f} max {rot_err.max():.2f} deg; focal error median '
          f'{100 * np.median(focal_err):.1f}%')
    assert all(r.position_source == 'pnp' for r in results)
    assert np.median(centre_err) < 0.02 and np.median(rot_err) < 1.5
    assert np.sum((centre_err < 0.03) & (rot_err < 2.0)) >= 8
    assert np.median(focal_err) < 0.03
    assert all(r.x_px is None and r.covariance_xy is None for r in results)  # no floor plan
