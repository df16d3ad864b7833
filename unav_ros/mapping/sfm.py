"""
Structure from motion when no poses are given: pycolmap, one rig per panorama.

The views of one panorama share a centre and differ by known yaw offsets, so they
form a COLMAP rig (``pycolmap.apply_rig_config``; sensor ``k`` = view ``k``,
``cam_from_rig`` its known rotation, rig extrinsics kept fixed). Our own local
features and matches (pairs retrieved by global descriptor between different
frames) are written to a COLMAP database, verified (``pycolmap.verify_matches``)
and reconstructed by ``pycolmap.incremental_mapping``. The result is turned so
that its vertical axis is ``y`` (every view is level, so the cameras' ``y`` axes
give gravity), as Eq. 1 expects; its scale stays arbitrary until registration.

Status: experimental. On the small synthetic building it registers 40 of 42
frames (0.65 px mean reprojection error) but the frames' relative placement is
wrong (Eq. 1 fitted to all frame centres leaves a median residual of ~260 px), so
the pipeline's floor-plan check refuses the result. The known-pose path is the
validated one.
"""

from dataclasses import dataclass
import logging
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

import numpy as np

from unav_ros.cameras import view_rotation
from unav_ros.colmap import pycolmap

LOG = logging.getLogger(__name__)


class SfMError(RuntimeError):
    """Structure from motion registered too little to build a map."""


@dataclass
class SfMResult:
    """Camera-to-world poses (3x4) of the registered views, y vertical."""

    poses: Dict[int, np.ndarray]
    registered_frames: int
    total_frames: int
    mean_reprojection_px: float


def retrieval_pairs(global_descriptors: np.ndarray, frame_ids: Sequence[int],
                    k: int) -> np.ndarray:
    """Return pairs (P, 2), i < j: each view with its ``k`` most similar views of other frames."""
    g = np.asarray(global_descriptors, np.float32)
    frames = np.asarray(frame_ids)
    sim = g @ g.T
    sim[frames[:, None] == frames[None, :]] = -np.inf
    k = min(k, max(1, len(g) - 1))
    nearest = np.argpartition(-sim, k - 1, axis=1)[:, :k]
    pairs = {(min(i, int(j)), max(i, int(j))) for i in range(len(g)) for j in nearest[i]
             if np.isfinite(sim[i, j])}
    return np.array(sorted(pairs), np.int64).reshape(-1, 2)


def _image_name(k: int, frame: str) -> str:
    return f'v{k:02d}/{frame}.jpg'


def _rig_config(offsets_deg: Dict[int, float]) -> 'pycolmap.RigConfig':
    cams = []
    for n, (k, off) in enumerate(sorted(offsets_deg.items())):
        # camera k turned ``off`` right of the rig (= panorama) frame: cam_from_rig = R^T
        rig_from_cam = view_rotation(off)
        cams.append(pycolmap.RigConfigCamera(
            image_prefix=f'v{k:02d}/', ref_sensor=(n == 0),
            cam_from_rig=pycolmap.Rigid3d(pycolmap.Rotation3d(rig_from_cam.T), np.zeros(3))))
    return pycolmap.RigConfig(cameras=cams)


def run_sfm(work_dir: Path, keypoints: Sequence[np.ndarray], view_k: Sequence[int],
            frame_names: Sequence[str], offsets_deg: Dict[int, float],
            intrinsics: np.ndarray, pairs: np.ndarray,
            matches: Dict[Tuple[int, int], np.ndarray], num_threads: int = 2) -> SfMResult:
    """
    Reconstruct the views with pycolmap; ``matches[(i, j)]`` are keypoint index pairs.

    All views share ``intrinsics`` (w, h, fx, fy, cx, cy; OpenCV pixel centres).
    """
    level_before = pycolmap.logging.minloglevel
    pycolmap.logging.minloglevel = 1 if LOG.getEffectiveLevel() > logging.DEBUG else 0
    try:
        return _run_sfm(Path(work_dir), keypoints, view_k, frame_names, offsets_deg, intrinsics,
                        pairs, matches, num_threads)
    finally:
        pycolmap.logging.minloglevel = level_before


def _run_sfm(work: Path, keypoints, view_k, frame_names, offsets_deg, intrinsics, pairs,
             matches, num_threads) -> SfMResult:
    work.mkdir(parents=True, exist_ok=True)
    db_path = work / 'database.db'
    db_path.unlink(missing_ok=True)
    w, h, fx, fy, cx, cy = (float(v) for v in intrinsics)
    camera = pycolmap.Camera(model='PINHOLE', width=int(w), height=int(h),
                             params=[fx, fy, cx + 0.5, cy + 0.5])
    camera.has_prior_focal_length = True  # known intrinsics: calibrated two-view geometry
    ids: List[int] = []
    with pycolmap.Database.open(str(db_path)) as db:
        # one camera per rig sensor (view index k), all with the same intrinsics
        cam_ids = {k: db.write_camera(camera) for k in sorted(set(view_k))}
        for kps, k, frame in zip(keypoints, view_k, frame_names):
            image_id = db.write_image(pycolmap.Image(name=_image_name(k, frame),
                                                     camera_id=cam_ids[k]))
            db.write_keypoints(image_id, np.asarray(kps, np.float32).reshape(-1, 2) + 0.5)
            ids.append(image_id)
        for (i, j), m in matches.items():
            db.write_matches(ids[i], ids[j], np.asarray(m, np.uint32).reshape(-1, 2))
        pycolmap.apply_rig_config([_rig_config(offsets_deg)], db)
    pairs_path = work / 'pairs.txt'
    pairs_path.write_text(''.join(f'{_image_name(view_k[i], frame_names[i])} '
                                  f'{_image_name(view_k[j], frame_names[j])}\n'
                                  for i, j in pairs if (int(i), int(j)) in matches))
    pycolmap.verify_matches(str(db_path), str(pairs_path), pycolmap.TwoViewGeometryOptions())
    options = pycolmap.IncrementalPipelineOptions()
    options.ba_refine_sensor_from_rig = False
    options.ba_refine_focal_length = False
    options.ba_refine_principal_point = False
    options.ba_refine_extra_params = False
    options.num_threads = num_threads
    options.multiple_models = False
    options.extract_colors = False
    (work / 'images').mkdir(exist_ok=True)
    (work / 'sparse').mkdir(exist_ok=True)
    recs = pycolmap.incremental_mapping(str(db_path), str(work / 'images'), str(work / 'sparse'),
                                        options)
    if not recs:
        raise SfMError('structure from motion registered no frames (too few verified matches)')
    rec = max(recs.values(), key=lambda r: r.num_reg_images())
    index_of = {name: n for n, name in enumerate(_image_name(k, f)
                                                 for k, f in zip(view_k, frame_names))}
    poses = {}
    for image in rec.images.values():
        if not image.has_pose:
            continue
        cam_from_world = image.cam_from_world().matrix()
        R = cam_from_world[:, :3].T
        poses[index_of[image.name]] = np.concatenate([R, (-R @ cam_from_world[:, 3])[:, None]],
                                                     axis=1)
    poses = level(poses)
    frames_reg = len({frame_names[i] for i in poses})
    LOG.info('SfM: %d of %d views, %d of %d frames registered, mean reprojection %.2f px',
             len(poses), len(keypoints), frames_reg, len(set(frame_names)),
             rec.compute_mean_reprojection_error())
    return SfMResult(poses, frames_reg, len(set(frame_names)),
                     float(rec.compute_mean_reprojection_error()))


def level(poses: Dict[int, np.ndarray]) -> Dict[int, np.ndarray]:
    """Rotate the world so that the (level) cameras' down axis is world +y."""
    if not poses:
        return poses
    down = np.mean([p[:, 1] for p in poses.values()], axis=0)
    down /= np.linalg.norm(down)
    target = np.array([0.0, 1.0, 0.0])
    v = np.cross(down, target)
    s, c = np.linalg.norm(v), float(down @ target)
    if s < 1e-12:
        Rw = np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        Rw = np.eye(3) + vx + vx @ vx * ((1 - c) / s ** 2)
    return {i: np.concatenate([Rw @ p[:, :3], (Rw @ p[:, 3])[:, None]], axis=1)
            for i, p in poses.items()}
