"""
Absolute pose of a query with unknown (or known) focal length from pooled 2D-3D matches.

pycolmap's LO-RANSAC + refinement (``estimate_and_refine_absolute_pose`` with
``estimate_focal_length`` and ``refine_focal_length``) on a SIMPLE_PINHOLE camera
whose principal point is the image centre. Keypoints are in OpenCV pixel
coordinates (pixel (u, v)'s centre at (u, v)); COLMAP's centres are at +0.5.
With a known focal length (``known_focal_px``) the pose is calibrated: pycolmap's
P3P LO-RANSAC with the focal fixed, no focal estimate and no field-of-view fallback.
"""

from dataclasses import dataclass
import logging
from typing import Optional, Sequence, Tuple

import numpy as np

LOG = logging.getLogger(__name__)

MIN_CORRESPONDENCES = 6
FOV_RANGE_DEG = (30.0, 130.0)


@dataclass
class PnPResult:
    """
    Outcome of the pose estimate.

    ``cam_to_world`` is the 3x4 ``[R | c]`` of the OpenCV camera in the 3D map frame;
    ``focal_px`` is at the resolution of the points given; ``centre_covariance`` is the
    3x3 covariance of ``c`` (map units squared) or None; ``inliers`` is a mask over the
    correspondences; ``reason`` says why ``ok`` is False. ``focal_source`` says where
    the focal length came from: 'estimated' (free, by PnP), 'fallback' (the free one
    gave an implausible field of view and the initial guess was used) or 'known'
    (calibrated PnP with a given focal length).
    """

    ok: bool
    reason: str = ''
    cam_to_world: Optional[np.ndarray] = None
    focal_px: float = float('nan')
    num_inliers: int = 0
    inliers: Optional[np.ndarray] = None
    centre_covariance: Optional[np.ndarray] = None
    focal_source: str = ''


def pool_correspondences(matches: Sequence[np.ndarray],
                         landmark_ids: Sequence[np.ndarray]) -> Tuple[np.ndarray, np.ndarray]:
    """
    Pool query keypoint -> landmark pairs over candidates, each pair once.

    :param matches: per candidate, (M_j, 2) rows (query keypoint, candidate keypoint) of
        its verified matches.
    :param landmark_ids: per candidate, the landmark id of each of its keypoints (-1: none).
    :returns: (query keypoint indices (P,), landmark ids (P,)).
    """
    pairs = []
    for m, ids in zip(matches, landmark_ids):
        m = np.asarray(m, np.int64).reshape(-1, 2)
        lm = np.asarray(ids, np.int64)[m[:, 1]] if len(m) else np.zeros(0, np.int64)
        keep = lm >= 0
        pairs.append(np.stack([m[keep, 0], lm[keep]], axis=1))
    if not pairs:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    unique = np.unique(np.concatenate(pairs), axis=0)
    return unique[:, 0], unique[:, 1]


def estimate_pose(points2d: np.ndarray, points3d: np.ndarray, image_size: Tuple[int, int],
                  initial_focal_px: float, max_error_px: float = 8.0,
                  min_inliers: int = 30,
                  fov_range_deg: Tuple[float, float] = FOV_RANGE_DEG,
                  ransac_seed: int = 0, runs: int = 1,
                  known_focal_px: Optional[float] = None) -> PnPResult:
    """
    Estimate the camera pose and focal length; never raises on degenerate input.

    With ``known_focal_px`` the focal length is fixed at that value (calibrated P3P;
    ``initial_focal_px`` and ``fov_range_deg`` are then unused).

    When the estimated focal length gives a horizontal field of view outside
    ``fov_range_deg``, the pose is estimated again with the focal length fixed at
    ``initial_focal_px``: with most points far away or on one wall, moving the camera
    along its axis while zooming (the "dolly zoom") explains the points nearly as well,
    and on the synthetic building such poses were metres off with focal lengths 2-3
    times the truth.

    With ``runs`` > 1, LO-RANSAC runs that many times with different seeds and the pose
    with the most inliers wins (ties: the first run). One run's focal length often lands
    on a worse hypothesis than its own inlier count could find: on the synthetic
    building, queries whose single run gave 1.5 m / 164 inliers (FOV 109 deg, truth
    59) got 0.03 m / 182 inliers from another seed.

    :param points2d: (P, 2) OpenCV pixel coordinates in an image of ``image_size`` (w, h).
    :param points3d: (P, 3) map points.
    :param ransac_seed: seed of the first run; run k uses ``ransac_seed * runs + k``, so
        that the same inputs and seed give the same pose and two seeds share no draw.
    """
    p2 = np.asarray(points2d, np.float64).reshape(-1, 2)
    p3 = np.asarray(points3d, np.float64).reshape(-1, 3)
    if len(p2) < max(MIN_CORRESPONDENCES, min_inliers):
        return PnPResult(False, f'too few 2D-3D matches for a pose ({len(p2)})')
    runs = max(1, int(runs))
    result = None
    for k in range(runs):
        seed = int(ransac_seed) * runs + k
        if known_focal_px is not None:
            trial = _absolute_pose(p2, p3, image_size, float(known_focal_px), max_error_px,
                                   False, seed)
            trial.focal_source = 'known' if trial.ok else ''
        else:
            trial = _pose_with_fov_check(p2, p3, image_size, initial_focal_px, max_error_px,
                                         fov_range_deg, seed)
        if result is None or (trial.ok and (not result.ok
                                            or trial.num_inliers > result.num_inliers)):
            result = trial
    if result.ok and result.num_inliers < min_inliers:
        return PnPResult(False, f'camera pose has too few inliers ({result.num_inliers} < '
                         f'{min_inliers})', num_inliers=result.num_inliers,
                         focal_px=result.focal_px, focal_source=result.focal_source)
    return result


def _pose_with_fov_check(p2: np.ndarray, p3: np.ndarray, image_size: Tuple[int, int],
                         initial_focal_px: float, max_error_px: float,
                         fov_range_deg: Tuple[float, float], seed: int) -> PnPResult:
    """One LO-RANSAC run with the focal free; again with it fixed when its FOV is implausible."""
    w, _ = image_size
    result = _absolute_pose(p2, p3, image_size, initial_focal_px, max_error_px, True, seed)
    result.focal_source = 'estimated' if result.ok else ''
    if result.ok:
        fov = np.degrees(2.0 * np.arctan(w / (2.0 * result.focal_px)))
        if not fov_range_deg[0] <= fov <= fov_range_deg[1]:
            LOG.debug('focal %.0f px (fov %.0f deg) outside %s: fixing it at %.0f px',
                      result.focal_px, fov, fov_range_deg, initial_focal_px)
            result = _absolute_pose(p2, p3, image_size, initial_focal_px, max_error_px, False,
                                    seed)
            result.focal_source = 'fallback' if result.ok else ''
    return result


def _absolute_pose(p2: np.ndarray, p3: np.ndarray, image_size: Tuple[int, int],
                   focal_px: float, max_error_px: float, estimate_focal: bool,
                   ransac_seed: int = 0) -> PnPResult:
    """Run pycolmap's LO-RANSAC + refinement once (focal estimated and refined, or fixed)."""
    from unav_ros.colmap import pycolmap
    w, h = image_size
    camera = pycolmap.Camera(model='SIMPLE_PINHOLE', width=int(w), height=int(h),
                             params=[float(focal_px), w / 2.0, h / 2.0])
    estimation = pycolmap.AbsolutePoseEstimationOptions()
    estimation.estimate_focal_length = estimate_focal
    estimation.ransac.max_error = float(max_error_px)
    estimation.ransac.random_seed = int(ransac_seed)
    refinement = pycolmap.AbsolutePoseRefinementOptions()
    refinement.refine_focal_length = estimate_focal
    refinement.refine_extra_params = False
    try:
        out = pycolmap.estimate_and_refine_absolute_pose(p2 + 0.5, p3, camera, estimation,
                                                         refinement, return_covariance=True)
    except (RuntimeError, ValueError) as exc:  # pycolmap reports bad input this way
        LOG.debug('absolute pose failed: %s', exc)
        out = None
    if out is None:
        return PnPResult(False, 'no consistent camera pose (PnP failed)')
    focal = float(camera.params[0])
    if not focal > 0:
        return PnPResult(False, f'implausible focal length {focal:.0f} px')
    inliers = np.asarray(out['inlier_mask'], bool)
    cam_from_world = out['cam_from_world']
    R_cw = np.asarray(cam_from_world.rotation.matrix(), np.float64)
    t = np.asarray(cam_from_world.translation, np.float64)
    cam_to_world = np.concatenate([R_cw.T, (-R_cw.T @ t)[:, None]], axis=1)
    cov = out.get('covariance')
    centre_cov = None if cov is None else centre_covariance(R_cw, t, np.asarray(cov))
    return PnPResult(True, '', cam_to_world, focal, int(inliers.sum()), inliers, centre_cov)


def centre_covariance(R_cw: np.ndarray, t: np.ndarray, pose_cov: np.ndarray) -> np.ndarray:
    """
    Propagate a 6x6 (rotation, translation) cam_from_world covariance to the centre.

    With c = -R^T t and a left rotation perturbation R' = exp([d]) R,
    dc = R^T (-[t]x d - dt), so J = R^T [-[t]x, -I].
    """
    tx = np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])
    J = R_cw.T @ np.concatenate([-tx, -np.eye(3)], axis=1)
    return J @ pose_cov[:6, :6] @ J.T
