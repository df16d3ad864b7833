"""
The Localizer facade end to end on a small exact scene, and map evolution.

The scene is an inside corner of two textured walls and a floor (front wall z = 4,
right wall x = 3, floor y = 0.6; 3D map frame with y vertical, pointing down)
rendered exactly by plane homographies, so every pixel's 3D point is known:
reference views get exact landmarks, queries exact ground truth. It builds in a
few seconds with SIFT, so these tests depend on neither the synthetic building nor
a neural network.
"""

import json
import math
import multiprocessing
import os
from pathlib import Path
import shutil
import signal

import cv2
import numpy as np
import pytest

from unav_ros.geometry import camera_heading_deg, heading_difference_deg, heading_to_yaw
from unav_ros.localization import Localizer, LocalizerConfig
from unav_ros.localization.evolution import count_evolved
from unav_ros.mapfile import FeatureStore, load_map, MapData, save_map, ViewFeatures, Views
from unav_ros.models import get_extractor, get_global_descriptor

W, H = 640, 360
FRONT_Z, RIGHT_X, FLOOR_Y = 4.0, 3.0, 0.6
TEXTURE_M_PER_PX = 0.0025
# Eq. 1 of the scene: 50 px per metre, 0.02 m per pixel, x right, z up the plan.
T_SCENE = np.array([[50.0, 0.0, 200.0], [0.0, -50.0, 300.0]])
PLAN_SIZE = (400, 400)


def texture(seed, w=3200, h=1600):
    """Blob-and-stroke texture with detail at several scales."""
    rng = np.random.default_rng(seed)
    img = cv2.resize(rng.integers(0, 256, (h // 80, w // 80, 3), dtype=np.uint8), (w, h),
                     interpolation=cv2.INTER_CUBIC)
    for size in (50, 20, 8):
        for _ in range(int(60000 / size)):
            c = tuple(int(v) for v in rng.integers(0, 256, 3))
            p = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            if rng.random() < 0.5:
                cv2.circle(img, p, int(rng.integers(size // 4, size)), c, -1)
            else:
                q = (p[0] + int(rng.integers(-2 * size, 2 * size)),
                     p[1] + int(rng.integers(-2 * size, 2 * size)))
                cv2.line(img, p, q, c, max(1, size // 10))
    return img


def yaw_pose(yaw_deg, centre):
    """Camera-to-world [R | c] of a level camera turned yaw_deg from +z towards +x."""
    a = math.radians(yaw_deg)
    R = np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0],
                  [-math.sin(a), 0.0, math.cos(a)]])
    return np.column_stack([R, np.asarray(centre, float)])


def focal(fov_deg):
    """Focal length in pixels of a W-wide camera."""
    return W / (2.0 * math.tan(math.radians(fov_deg) / 2.0))


class CornerScene:
    """Two textured walls and a floor; renders views and back-projects pixels exactly."""

    # plane: (origin, axis u per texture pixel, axis v per texture pixel, normal, offset)
    def __init__(self):
        s = TEXTURE_M_PER_PX
        self.textures = [texture(1), texture(2), texture(3, h=2800)]
        self.planes = [  # texture pixel (u, v) -> 3D point = o + u * a + v * b
            (np.array([-5.0, -2.0, FRONT_Z]), np.array([s, 0, 0]), np.array([0, s, 0]), 2,
             FRONT_Z),
            (np.array([RIGHT_X, -2.0, FRONT_Z]), np.array([0, 0, -s]), np.array([0, s, 0]), 0,
             RIGHT_X),
            (np.array([-5.0, FLOOR_Y, -3.0]), np.array([s, 0, 0]), np.array([0, 0, s]), 1,
             FLOOR_Y)]

    def render(self, pose, f):
        """Render the view of camera pose [R | c] with focal f (principal point centred)."""
        K = np.array([[f, 0, (W - 1) / 2], [0, f, (H - 1) / 2], [0, 0, 1]])
        R, c = pose[:, :3], pose[:, 3]
        depth = self._depths(pose, f)
        out = np.zeros((H, W, 3), np.uint8)
        nearest = np.argmin(depth, axis=0)
        for k, ((o, a, b, _, _), tex) in enumerate(zip(self.planes, self.textures)):
            A = np.column_stack([a, b, o - c])
            Hm = K @ R.T @ A
            img = cv2.warpPerspective(tex, Hm, (W, H), flags=cv2.INTER_LINEAR,
                                      borderMode=cv2.BORDER_CONSTANT, borderValue=(90, 90, 90))
            mask = (nearest == k) & np.isfinite(depth[k])
            out[mask] = img[mask]
        return out

    def _depths(self, pose, f, points=None):
        R, c = pose[:, :3], pose[:, 3]
        if points is None:
            u, v = np.meshgrid(np.arange(W), np.arange(H))
            points = np.stack([u, v], axis=-1).reshape(-1, 2)
        rays = np.column_stack([(points[:, 0] - (W - 1) / 2) / f,
                                (points[:, 1] - (H - 1) / 2) / f, np.ones(len(points))]) @ R.T
        depth = []
        for _, _, _, axis, offset in self.planes:
            with np.errstate(divide='ignore', invalid='ignore'):
                t = (offset - c[axis]) / rays[:, axis]
            t[~(t > 0)] = np.inf
            depth.append(t)
        shape = (len(self.planes),) + ((H, W) if points is None or len(points) == H * W
                                       else (len(points),))
        return np.array(depth).reshape(shape)

    def backproject(self, pose, f, points):
        """3D points seen at pixels (N, 2) of a view."""
        R, c = pose[:, :3], pose[:, 3]
        rays = np.column_stack([(points[:, 0] - (W - 1) / 2) / f,
                                (points[:, 1] - (H - 1) / 2) / f, np.ones(len(points))]) @ R.T
        t = self._depths(pose, f, points).reshape(len(self.planes), -1).min(axis=0)
        return c + rays * t[:, None]


REFERENCE_POSES = [yaw_pose(yaw, (x, 0.0, z)) for x in (-1.0, 0.0, 1.0) for z in (-1.0, 0.0)
                   for yaw in (-20.0, 0.0, 20.0)]
REFERENCE_FOV = 75.0


def build_map(scene, map_dir, poses=REFERENCE_POSES):
    """Write a map of the scene's reference views: SIFT features, exact landmarks, VLAD."""
    extractor = get_extractor('sift', {'max_keypoints': 1000})
    f = focal(REFERENCE_FOV)
    feats, landmarks, views_feats = [], [], []
    for pose in poses:
        ft = extractor.extract(scene.render(pose, f))
        xyz = scene.backproject(pose, f, ft.keypoints.astype(np.float64))
        start = sum(len(x) for x in landmarks)
        ids = start + np.arange(len(xyz))
        landmarks.append(xyz)
        feats.append(ft)
        views_feats.append(ViewFeatures(ft.keypoints, ft.descriptors, ft.scores, ids))
    vlad = get_global_descriptor('vlad', {'num_clusters': 16, 'extractor': 'sift'})
    vlad.fit([ft.descriptors for ft in feats])
    names = [f'v{i:02d}' for i in range(len(poses))]
    views = Views.from_poses(names, names, np.array(poses),
                             np.tile([W, H, f, f, (W - 1) / 2, (H - 1) / 2], (len(poses), 1)),
                             T_SCENE)
    data = MapData(site='corner', floor='0', meters_per_pixel=0.02, floorplan_size=PLAN_SIZE,
                   T=T_SCENE, views=views, features=FeatureStore.from_list(views_feats),
                   landmarks_xyz=np.concatenate(landmarks),
                   global_descriptors=vlad.describe_batch([None] * len(feats), feats),
                   global_state=vlad.state_dict(),
                   models={'local': extractor.describe_model(), 'global': vlad.describe_model(),
                           'matcher': {'name': 'mnn', 'conf': {'ratio_threshold': 0.9}}})
    save_map(map_dir, data, floorplan=np.full((PLAN_SIZE[1], PLAN_SIZE[0], 3), 250, np.uint8))
    return map_dir


@pytest.fixture(scope='module')
def scene():
    """Build the corner scene."""
    return CornerScene()


@pytest.fixture(scope='module')
def corner_map(scene, tmp_path_factory):
    """Build a map directory of the scene (read-only for tests: copy it to change it)."""
    return build_map(scene, tmp_path_factory.mktemp('corner') / 'map')


@pytest.fixture(scope='module')
def localizer(corner_map):
    """Make a localizer on the corner map with default options."""
    return Localizer.from_map_dir(corner_map)


def position_error_m(res, pose):
    """Floor-plan distance in metres between the result and the true camera centre."""
    true_px = T_SCENE @ np.array([pose[0, 3], pose[2, 3], 1.0])
    return math.hypot(res.x_px - true_px[0], res.y_px - true_px[1]) * 0.02


@pytest.mark.parametrize('fov_deg', [50.0, 70.0, 90.0])
def test_unseen_pose_with_unknown_focal_is_localized(scene, localizer, fov_deg):
    """Unseen pose with unknown focal is localized."""
    pose = yaw_pose(10.0, (0.4, 0.1, -0.5))
    res = localizer.localize(scene.render(pose, focal(fov_deg)))
    assert res.ok, res.reason
    assert res.position_source == 'pnp'
    assert position_error_m(res, pose) < 0.05
    assert heading_difference_deg(res.heading_deg, camera_heading_deg(T_SCENE, pose[:, :3])) < 0.5
    assert abs(res.focal_px - focal(fov_deg)) / focal(fov_deg) < 0.02
    assert np.linalg.norm(res.cam_to_world[:, 3] - pose[:, 3]) < 0.05
    assert res.yaw == pytest.approx(heading_to_yaw(res.heading_deg))
    assert res.x_m == pytest.approx(res.x_px * 0.02) and res.y_m == pytest.approx(
        (PLAN_SIZE[1] - res.y_px) * 0.02)
    assert res.covariance_xy.shape == (2, 2) and np.all(np.linalg.eigvalsh(res.covariance_xy) > 0)
    assert 0.5 < res.confidence <= 1.0
    assert {'extract', 'global', 'retrieval', 'match', 'verify', 'pnp', 'total'} <= set(
        res.timings_ms)
    assert len(res.candidates) == 10 and all(m >= 0 for _, m in res.candidates)


def test_result_json_has_the_cli_fields(scene, localizer):
    """Result JSON has the CLI fields."""
    res = localizer.localize(scene.render(yaw_pose(0.0, (0.0, 0.0, -0.4)), focal(60.0)))
    line = json.loads(json.dumps(res.to_json()))
    for key in ('ok', 'x_px', 'y_px', 'x_m', 'y_m', 'heading_deg', 'focal_px', 'num_inliers',
                'candidates', 'reason', 'timing_ms'):
        assert key in line
    assert line['ok'] and line['num_inliers'] == res.num_inliers


def bad_images(tmp_path, scene):
    """Return the robustness cases of the issue: arrays and files."""
    good = scene.render(yaw_pose(20.0, (0.0, 0.0, -0.4)), focal(60.0))
    ok, jpg = cv2.imencode('.jpg', good)
    truncated = tmp_path / 'truncated.jpg'
    truncated.write_bytes(jpg.tobytes()[:len(jpg) // 3])
    return {
        'black': np.zeros((H, W, 3), np.uint8),
        'white': np.full((H, W, 3), 255, np.uint8),
        'tiny': good[:8, :8],
        'huge': cv2.resize(good, (8000, 4500), interpolation=cv2.INTER_LINEAR),
        'huge_4_3': cv2.resize(good, (8000, 6000), interpolation=cv2.INTER_NEAREST),
        'gray': cv2.cvtColor(good, cv2.COLOR_BGR2GRAY),
        'rgba': cv2.cvtColor(good, cv2.COLOR_BGR2BGRA),
        'truncated': truncated,
        'missing': tmp_path / 'missing.png',
        'noise': np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8),
        # bright and contrasted enough to pass the input checks, but no corner anywhere
        'gradient': np.tile(np.linspace(0, 255, W).astype(np.uint8)[None, :, None], (H, 1, 3)),
        'list': [[1, 2], [3, 4]],
    }


def test_bad_images_give_clean_results(scene, localizer, tmp_path):
    """Bad images give clean results, never an exception."""
    results = {k: localizer.localize(v) for k, v in bad_images(tmp_path, scene).items()}
    for name in ('black', 'white', 'tiny', 'truncated', 'missing', 'list'):
        assert not results[name].ok and results[name].reason, name
    assert 'too dark' in results['black'].reason
    assert 'too bright' in results['white'].reason
    assert 'too small' in results['tiny'].reason
    assert 'truncated' in results['truncated'].reason
    assert not results['noise'].ok  # random pixels are no place in the map
    assert not results['gradient'].ok and 'not enough image features' in \
        results['gradient'].reason, results['gradient'].reason
    for name in ('gray', 'rgba', 'huge'):  # valid images of the scene still localize
        assert results[name].ok, (name, results[name].reason)
    assert results['huge_4_3'].reason or results['huge_4_3'].ok  # stretched: anything but raise
    assert results['huge'].focal_px == pytest.approx(focal(60.0) * 8000 / W, rel=0.03)


def test_cli_prints_one_json_line_per_image(scene, corner_map, tmp_path, capsys):
    """CLI prints one JSON line per image."""
    from unav_ros.cli import main
    query = scene.render(yaw_pose(15.0, (0.2, 0, -0.3)), focal(65.0))
    cv2.imwrite(str(tmp_path / 'a.png'), query)
    cv2.imwrite(str(tmp_path / 'b.png'), np.zeros((H, W, 3), np.uint8))
    assert main(['localize', '--map', str(corner_map), str(tmp_path), '--json']) == 0
    lines = [json.loads(s) for s in capsys.readouterr().out.strip().splitlines()]
    assert [Path(x['image']).name for x in lines] == ['a.png', 'b.png']
    assert lines[0]['ok'] and not lines[1]['ok'] and lines[1]['reason'] == 'too dark'
    assert main(['localize', '--map', str(tmp_path / 'nomap'), str(tmp_path)]) == 1
    assert 'map.json' in capsys.readouterr().out


# --- map evolution -------------------------------------------------------------------------

# Walking right and turning right, towards the right wall that no reference view faces.
CHAIN = [yaw_pose(25.0 + 8.0 * i, (1.0 + 0.15 * i, 0.0, -0.5 + 0.04 * i)) for i in range(6)]
TARGET = yaw_pose(88.0, (1.85, 0.0, -0.25))
EVOLUTION = {'evolution': True, 'evolution_min_inliers': 60,
             'evolution_max_disagreement_m': 1.0, 'evolution_min_spacing_m': 0.5,
             'evolution_min_heading_deg': 10.0}


def test_evolution_makes_an_unmapped_direction_localizable(scene, corner_map, tmp_path):
    """Evolution makes an unmapped direction localizable."""
    map_dir = tmp_path / 'map'
    shutil.copytree(corner_map, map_dir)
    target = TARGET
    image = scene.render(target, focal(60.0))
    before = Localizer.from_map_dir(map_dir).localize(image)
    assert not (before.ok and before.position_source == 'pnp'
                and position_error_m(before, target) < 0.2), 'the target was mapped already'
    loc = Localizer.from_map_dir(map_dir, LocalizerConfig(**EVOLUTION))
    added = [loc.localize(scene.render(p, focal(60.0))).added_view for p in CHAIN]
    assert sum(a is not None for a in added) >= 2, added
    after = Localizer.from_map_dir(map_dir).localize(image)
    assert after.ok and after.position_source == 'pnp', after.reason
    assert position_error_m(after, target) < 0.05
    assert any(name.startswith('evolved-') for name, m in after.candidates if m > 0)
    assert count_evolved(load_map(map_dir).views) == sum(a is not None for a in added)


def test_evolution_is_bounded_and_skips_duplicates(scene, corner_map, tmp_path):
    """Evolution is bounded and skips duplicates."""
    map_dir = tmp_path / 'map'
    shutil.copytree(corner_map, map_dir)
    loc = Localizer.from_map_dir(map_dir, LocalizerConfig(**{**EVOLUTION,
                                                             'evolution_max_views': 1}))
    image = scene.render(CHAIN[1], focal(60.0))
    assert loc.localize(image).added_view is not None
    assert loc.localize(scene.render(CHAIN[3], focal(60.0))).added_view is None  # bound
    loc = Localizer.from_map_dir(map_dir, LocalizerConfig(**EVOLUTION))
    assert loc.localize(image).added_view is None  # the same place is mapped now
    assert count_evolved(load_map(map_dir).views) == 1


def _evolve_and_die(map_dir, image_path, when):
    """Child process: localize with evolution; SIGKILL itself in the middle of the write."""
    from unav_ros import mapfile
    real = {'commit': mapfile._commit, 'shard': mapfile._write_shard}

    def die(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGKILL)

    def shard_then_die(*args, **kwargs):
        real['shard'](*args, **kwargs)
        die()

    if when == 'before_commit':
        mapfile._commit = die
    else:
        mapfile._write_shard = shard_then_die
    loc = Localizer.from_map_dir(map_dir, LocalizerConfig(**EVOLUTION))
    loc.localize(str(image_path))


@pytest.mark.parametrize('when', ['after_shard', 'before_commit'])
def test_killed_evolution_write_leaves_the_previous_map(scene, corner_map, tmp_path, when):
    """Killed evolution write leaves the previous map."""
    map_dir = tmp_path / 'map'
    shutil.copytree(corner_map, map_dir)
    before = load_map(map_dir)
    image_path = tmp_path / 'q.png'
    cv2.imwrite(str(image_path), scene.render(CHAIN[1], focal(60.0)))
    child = multiprocessing.get_context('fork').Process(
        target=_evolve_and_die, args=(map_dir, image_path, when))
    child.start()
    child.join(120)
    assert child.exitcode == -signal.SIGKILL
    after = load_map(map_dir)
    assert after.views.names == before.views.names
    np.testing.assert_array_equal(after.global_descriptors, before.global_descriptors)
    assert len(after.landmarks_xyz) == len(before.landmarks_xyz)
    res = Localizer.from_map_dir(map_dir, LocalizerConfig(**EVOLUTION)).localize(str(image_path))
    assert res.ok and res.added_view is not None  # the map is still writable
    assert len(load_map(map_dir).views) == len(before.views) + 1
