"""Geometric verification of putative matches: m_j = the matches a RANSAC model keeps."""

import cv2
import numpy as np

_MIN_POINTS = {'fundamental': 8, 'homography': 4}


def verify_matches(points0: np.ndarray, points1: np.ndarray, method: str = 'fundamental',
                   threshold_px: float = 3.0, confidence: float = 0.999,
                   seed: int = 0) -> np.ndarray:
    """
    Return a boolean inlier mask of the matched point pairs (M, 2) and (M, 2).

    :param method: 'fundamental' (epipolar geometry, any scene), 'homography' (planar
        scenes or pure rotation) or 'none' (keep every match).
    :param threshold_px: RANSAC inlier distance in pixels.
    :param seed: 0 keeps the pairs in their order; another value shuffles them with that
        seed first, which gives OpenCV's USAC (whose own random state is fixed) a
        different, still repeatable, sequence of samples: a different RANSAC draw.
    """
    p0 = np.asarray(points0, np.float64).reshape(-1, 2)
    p1 = np.asarray(points1, np.float64).reshape(-1, 2)
    if method == 'none':
        return np.ones(len(p0), bool)
    if method not in _MIN_POINTS:
        raise ValueError(f'verification method must be fundamental, homography or none, '
                         f'got {method!r}')
    if len(p0) < _MIN_POINTS[method]:
        return np.zeros(len(p0), bool)
    if seed:
        order = np.random.default_rng(seed).permutation(len(p0))
        keep = np.zeros(len(p0), bool)
        keep[order] = verify_matches(p0[order], p1[order], method, threshold_px, confidence)
        return keep
    try:
        mask = _ransac(p0, p1, method, cv2.USAC_MAGSAC, threshold_px, confidence)
    except cv2.error:
        # USAC asserts on degenerate samples (repeated or collinear points: a frame
        # facing a blank wall); plain RANSAC copes, and a candidate it cannot verify
        # keeps no matches rather than failing the whole localization
        try:
            mask = _ransac(p0, p1, method, cv2.RANSAC, threshold_px, confidence)
        except cv2.error:
            mask = None
    if mask is None or len(mask) != len(p0):
        return np.zeros(len(p0), bool)
    return mask.reshape(-1).astype(bool)


def _ransac(p0: np.ndarray, p1: np.ndarray, method: str, flag: int, threshold_px: float,
            confidence: float):
    if method == 'fundamental':
        _, mask = cv2.findFundamentalMat(p0, p1, flag, threshold_px, confidence, 10000)
    else:
        _, mask = cv2.findHomography(p0, p1, flag, threshold_px, maxIters=10000,
                                     confidence=confidence)
    return mask
