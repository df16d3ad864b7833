"""
Accuracy of extractor + matcher pairs on real images with known poses.

* ScanNet pairs (``scannet_pairs/pairs_with_gt.txt``, SuperGlue's sample
  set): essential matrix from the matches with the given intrinsics, relative
  rotation error against ground truth, per pair.
* Fox (instant-ngp's phone photos, COLMAP poses): Sampson epipolar error of
  the matches between neighbouring frames, in pixels, under the given poses.
"""

from dataclasses import dataclass
import json
import logging
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from unav_ros.models import Extractor, Features, Matcher

LOG = logging.getLogger(__name__)


@dataclass
class ScanNetPair:
    """One ScanNet image pair with intrinsics (for the original size) and T_0to1."""

    name0: str
    name1: str
    K0: np.ndarray
    K1: np.ndarray
    T_0to1: np.ndarray


def read_scannet_pairs(folder: Path) -> List[ScanNetPair]:
    """Parse ``pairs_with_gt.txt``: name0 name1 rot0 rot1 K0(9) K1(9) T_0to1(16)."""
    pairs = []
    path = Path(folder) / 'pairs_with_gt.txt'
    for line_no, line in enumerate(path.read_text().splitlines(), 1):
        fields = line.split()
        if not fields:
            continue
        if len(fields) != 38:
            raise ValueError(f'{path}:{line_no}: expected 38 fields, got {len(fields)}')
        values = np.array(fields[4:], dtype=np.float64)
        pairs.append(ScanNetPair(fields[0], fields[1], values[:9].reshape(3, 3),
                                 values[9:18].reshape(3, 3), values[18:].reshape(4, 4)))
    return pairs


def load_resized(path: Path, width: int) -> Tuple[np.ndarray, float, float]:
    """Read an image and resize it to ``width``; return it and the (sx, sy) scale factors."""
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError(f'cannot read image {path}')
    h, w = image.shape[:2]
    height = int(round(h * width / w))
    resized = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
    return resized, width / w, height / h


def scale_intrinsics(K: np.ndarray, sx: float, sy: float) -> np.ndarray:
    """Return K for an image resized by (sx, sy) (pixel-centre convention)."""
    S = np.diag([sx, sy, 1.0])
    K = S @ K
    K[0, 2] += 0.5 * sx - 0.5
    K[1, 2] += 0.5 * sy - 0.5
    return K


def rotation_angle_deg(R: np.ndarray) -> float:
    """Return the rotation angle of a 3x3 rotation matrix in degrees."""
    cos = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.degrees(np.arccos(cos)))


POSE_METHODS = ('pycolmap', 'opencv', 'magsac')


def estimate_relative_pose(pts0: np.ndarray, pts1: np.ndarray, K0: np.ndarray, K1: np.ndarray,
                           threshold_px: float = 2.0, method: str = 'pycolmap'
                           ) -> Optional[Tuple[np.ndarray, np.ndarray, int]]:
    """
    Return (R, t, inliers) of camera 1 relative to camera 0, or None if it cannot.

    'pycolmap' (default): ``pycolmap.estimate_essential_matrix``, LO-RANSAC on the
    5-point solver with the error threshold in pixels. 'opencv': SuperGlue's
    evaluation protocol, ``cv2.findEssentialMat`` RANSAC on normalised coordinates
    (threshold divided by the mean focal length), then ``cv2.recoverPose``. 'magsac':
    the same with OpenCV's MAGSAC++ (``cv2.USAC_MAGSAC``) in place of RANSAC.
    On the ScanNet pairs (``unav bench accuracy --pose-method``) LO-RANSAC at 2 px
    took XFeat + mutual NN from 1/15 to 4/15 within 10 deg; for the learned matchers
    the two methods differ by about as much as RANSAC's sampling noise (+-1-2 pairs).
    MAGSAC++ at 1 px took XFeat + LighterGlue (rotation search) from 5/15 to 7/15 but
    XFeat + mutual NN from 6/15 to 4/15: no method wins for every matcher.
    """
    if method not in POSE_METHODS:
        raise ValueError(f'unknown pose method {method!r} (one of {", ".join(POSE_METHODS)})')
    if len(pts0) < 5:
        return None
    if method == 'pycolmap':
        return _relative_pose_pycolmap(pts0, pts1, K0, K1, threshold_px)
    n0 = cv2.undistortPoints(pts0.reshape(-1, 1, 2).astype(np.float64), K0, None).reshape(-1, 2)
    n1 = cv2.undistortPoints(pts1.reshape(-1, 1, 2).astype(np.float64), K1, None).reshape(-1, 2)
    focal = np.mean([K0[0, 0], K0[1, 1], K1[0, 0], K1[1, 1]])
    try:
        estimator = {'method': cv2.USAC_MAGSAC, 'maxIters': 10000} if method == 'magsac' \
            else {'method': cv2.RANSAC}
        E, mask = cv2.findEssentialMat(n0, n1, np.eye(3), prob=0.99999,
                                       threshold=threshold_px / focal, **estimator)
    except cv2.error:  # degenerate samples (e.g. all points nearly identical)
        return None
    if E is None:
        return None
    best = None
    for i in range(0, E.shape[0], 3):  # several solutions: keep the one most points support
        count, R, t, _ = cv2.recoverPose(E[i:i + 3], n0, n1, np.eye(3), mask=mask.copy())
        if best is None or count > best[2]:
            best = (R, t.ravel(), int(count))
    return best


def _relative_pose_pycolmap(pts0: np.ndarray, pts1: np.ndarray, K0: np.ndarray, K1: np.ndarray,
                            threshold_px: float) -> Optional[Tuple[np.ndarray, np.ndarray, int]]:
    from unav_ros.colmap import pycolmap

    def camera(K: np.ndarray) -> 'pycolmap.Camera':
        # OpenCV pixel centres sit at integers, COLMAP's at +0.5
        return pycolmap.Camera(model='PINHOLE', width=int(2 * K[0, 2] + 2),
                               height=int(2 * K[1, 2] + 2),
                               params=[K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5])
    options = pycolmap.RANSACOptions()
    options.max_error = float(threshold_px)
    options.random_seed = 0
    try:
        out = pycolmap.estimate_essential_matrix(np.asarray(pts0, np.float64) + 0.5,
                                                 np.asarray(pts1, np.float64) + 0.5,
                                                 camera(K0), camera(K1), options)
    except (RuntimeError, ValueError):
        return None
    if out is None:
        return None
    rigid = out['cam2_from_cam1']
    return (np.asarray(rigid.rotation.matrix(), np.float64),
            np.asarray(rigid.translation, np.float64), int(out['num_inliers']))


def rotate_image(image: np.ndarray, angle_deg: float) -> Tuple[np.ndarray, np.ndarray]:
    """
    Rotate an image counter-clockwise by ``angle_deg`` on a canvas that holds all of it.

    :returns: the rotated image and the 2x3 affine from original to rotated pixels.
    """
    h, w = image.shape[:2]
    M = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), float(angle_deg), 1.0)
    c, s = abs(M[0, 0]), abs(M[0, 1])
    nw, nh = int(round(h * s + w * c)), int(round(h * c + w * s))
    M[0, 2] += (nw - w) / 2.0
    M[1, 2] += (nh - h) / 2.0
    return cv2.warpAffine(image, M, (nw, nh)), M


def scannet_rotation_errors(folder: Path, extractor: Extractor, matcher: Matcher,
                            width: int = 640, pose_method: str = 'pycolmap',
                            threshold_px: float = 2.0,
                            rotations_deg: Sequence[float] = (0.0,)) -> List[Dict[str, float]]:
    """
    Return per pair: name, matches, inliers, rotation error (deg; inf if no pose).

    With several ``rotations_deg``, the second image is also matched rotated in the
    image plane by each angle (its keypoints mapped back), and the pose with the most
    inliers wins (``rotation_deg`` says which): the hand-held ScanNet pairs are rolled
    against each other by up to 171 deg, which descriptors that are not rotation
    invariant cannot match.
    """
    rows = []
    for pair in read_scannet_pairs(folder):
        im0, sx0, sy0 = load_resized(Path(folder) / pair.name0, width)
        im1, sx1, sy1 = load_resized(Path(folder) / pair.name1, width)
        K0 = scale_intrinsics(pair.K0, sx0, sy0)
        K1 = scale_intrinsics(pair.K1, sx1, sy1)
        f0 = extractor.extract(im0)
        best = {'matches': 0, 'inliers': 0, 'rotation_error_deg': float('inf'),
                'rotation_deg': 0.0}
        for angle in rotations_deg:
            rotated, M = rotate_image(im1, angle) if angle else (im1, None)
            f1 = extractor.extract(rotated)
            m = matcher.match(f0, f1)
            pts1 = f1.keypoints[m.indices[:, 1]].astype(np.float64)
            if M is not None:
                inv = cv2.invertAffineTransform(M)
                pts1 = pts1 @ inv[:, :2].T + inv[:, 2]
            pose = estimate_relative_pose(f0.keypoints[m.indices[:, 0]], pts1, K0, K1,
                                          threshold_px, pose_method)
            if pose is not None and (pose[2] > best['inliers'] or not best['matches']):
                best = {'matches': len(m), 'inliers': pose[2], 'rotation_deg': float(angle),
                        'rotation_error_deg': rotation_angle_deg(pose[0].T @ pair.T_0to1[:3, :3])}
            elif not best['matches']:
                best['matches'] = len(m)
        rows.append({'pair': pair.name0.split('_frame')[0], **best})
    return rows


def read_fox(folder: Path) -> Tuple[Dict[str, float], List[Tuple[Path, np.ndarray]]]:
    """
    Return the camera (fl_x, fl_y, cx, cy, k1, k2, p1, p2, w, h) and (image, w2c) of frames.

    Frames whose image is missing are skipped; order is by file name.
    World-to-camera in OpenCV axes: inv(c2w @ diag(1, -1, -1, 1)).
    """
    meta = json.loads((Path(folder) / 'transforms.json').read_text())
    camera = {k: float(meta[k]) for k in ('fl_x', 'fl_y', 'cx', 'cy', 'k1', 'k2', 'p1', 'p2',
                                          'w', 'h')}
    frames = []
    for frame in meta['frames']:
        path = Path(folder) / frame['file_path']
        if path.is_file():
            c2w = np.array(frame['transform_matrix'], dtype=np.float64)
            frames.append((path, np.linalg.inv(c2w @ np.diag([1.0, -1.0, -1.0, 1.0]))))
    frames.sort(key=lambda item: item[0].name)
    return camera, frames


def sampson_errors_px(pts0: np.ndarray, pts1: np.ndarray, K: np.ndarray, dist: np.ndarray,
                      T_0to1: np.ndarray) -> np.ndarray:
    """Return the Sampson epipolar error of each match, in pixels (normalised x focal)."""
    n0 = cv2.undistortPoints(pts0.reshape(-1, 1, 2).astype(np.float64), K, dist).reshape(-1, 2)
    n1 = cv2.undistortPoints(pts1.reshape(-1, 1, 2).astype(np.float64), K, dist).reshape(-1, 2)
    R, t = T_0to1[:3, :3], T_0to1[:3, 3]
    t = t / max(np.linalg.norm(t), 1e-12)
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    E = tx @ R
    x0 = np.column_stack([n0, np.ones(len(n0))])
    x1 = np.column_stack([n1, np.ones(len(n1))])
    Ex0 = x0 @ E.T
    Etx1 = x1 @ E
    num = np.einsum('ij,ij->i', x1, Ex0) ** 2
    den = Ex0[:, 0] ** 2 + Ex0[:, 1] ** 2 + Etx1[:, 0] ** 2 + Etx1[:, 1] ** 2
    focal = 0.5 * (K[0, 0] + K[1, 1])
    return np.sqrt(num / np.maximum(den, 1e-18)) * focal


def fox_epipolar_errors(folder: Path, extractor: Extractor, matcher: Matcher,
                        width: int = 360, step: int = 1,
                        max_pairs: Optional[int] = None) -> Dict[str, float]:
    """Sampson errors (px at ``width``) of matches between frames ``step`` apart."""
    camera, frames = read_fox(folder)
    pairs = list(zip(frames[:-step], frames[step:]))
    if max_pairs:
        pairs = pairs[:max_pairs]
    errors: List[np.ndarray] = []
    counts = []
    cache: Dict[Path, Tuple[Features, float, float]] = {}

    def features(path: Path) -> Tuple[Features, float, float]:
        if path not in cache:  # each frame is extracted once, also when in two pairs
            image, sx, sy = load_resized(path, width)
            if len(cache) > 4:
                cache.clear()
            cache[path] = (extractor.extract(image), sx, sy)
        return cache[path]

    dist = np.array([camera['k1'], camera['k2'], camera['p1'], camera['p2']])
    for (p0, w2c0), (p1, w2c1) in pairs:
        (f0, sx, sy), (f1, _, _) = features(p0), features(p1)
        K = scale_intrinsics(np.array([[camera['fl_x'], 0, camera['cx']],
                                       [0, camera['fl_y'], camera['cy']], [0, 0, 1]]), sx, sy)
        m = matcher.match(f0, f1)
        counts.append(len(m))
        if len(m):
            errors.append(sampson_errors_px(f0.keypoints[m.indices[:, 0]],
                                            f1.keypoints[m.indices[:, 1]], K, dist,
                                            w2c1 @ np.linalg.inv(w2c0)))
    e = np.concatenate(errors) if errors else np.zeros(0)
    return epipolar_summary(e, counts)


def epipolar_summary(errors: np.ndarray, counts: Sequence[int]) -> Dict[str, float]:
    """Summarise Sampson errors: median, p90, share under 1/2/5 px, matches per pair."""
    if len(errors) == 0:
        return {'pairs': len(counts), 'matches_per_pair': 0.0, 'median_px': float('inf'),
                'p90_px': float('inf'), 'within_1px': 0.0, 'within_2px': 0.0,
                'within_5px': 0.0}
    return {'pairs': len(counts), 'matches_per_pair': float(np.mean(counts)),
            'median_px': float(np.median(errors)), 'p90_px': float(np.percentile(errors, 90)),
            'within_1px': float((errors < 1).mean()), 'within_2px': float((errors < 2).mean()),
            'within_5px': float((errors < 5).mean())}
