"""
Does a query pose explain its candidates' verified matches? Epipolar support, per candidate.

A candidate's matches pass verification when one fundamental matrix fits them. Level
cameras at one height see the building's horizontal structure on the same image rows,
so wrong matches that keep their row fit the fundamental matrix of a sideways step and
pass (small synthetic building, seed 0: a photo's three accepted candidates, 4, 8 and
18 m away, with 191, 134 and 103 verified matches). PnP on their pooled landmarks then
finds a pose that only one of them, or none, explains.

Once PnP gives a pose, every reference view's pose is known too, so the fundamental
matrix between the query and each candidate follows from the two poses; a match agrees
with the pose when its Sampson distance under that matrix is within ``max_px``. A
candidate supports the pose when at least ``share`` of its matches agree. This uses all
verified matches, not only the few with a landmark, and costs one small matrix
product per candidate.
"""

from typing import Sequence

import numpy as np

from unav_ros.mapping.triangulation import fundamental_from_poses, sampson_distance


def epipolar_support(cam_to_world: np.ndarray, K_query: np.ndarray,
                     query_keypoints: np.ndarray, matches: Sequence[np.ndarray],
                     ref_keypoints: Sequence[np.ndarray], ref_K: Sequence[np.ndarray],
                     ref_poses: Sequence[np.ndarray], max_px: float) -> np.ndarray:
    """
    Count, per candidate, the verified matches that agree with the query pose.

    :param cam_to_world: the query's 3x4 ``[R | c]`` (OpenCV camera, map frame).
    :param matches: per candidate, (M_j, 2) rows (query keypoint, reference keypoint).
    :param ref_keypoints: per candidate, its keypoints (N_j, 2).
    :param ref_K: per candidate, its 3x3 camera matrix; ``ref_poses`` its 3x4 pose.
    :returns: (J,) counts of matches within ``max_px`` (Sampson distance).
    """
    counts = np.zeros(len(matches), np.int64)
    for j, (m, kps, K, pose) in enumerate(zip(matches, ref_keypoints, ref_K, ref_poses)):
        m = np.asarray(m, np.int64).reshape(-1, 2)
        if not len(m):
            continue
        F = fundamental_from_poses(K_query, cam_to_world, K, pose)
        d = sampson_distance(F, query_keypoints[m[:, 0]], np.asarray(kps)[m[:, 1]])
        counts[j] = int(np.count_nonzero(d <= max_px))
    return counts


def supporting(match_counts: Sequence[int], agree_counts: Sequence[int],
               share: float) -> np.ndarray:
    """Return a mask of the candidates with at least ``share`` of their matches agreeing."""
    m = np.asarray(match_counts, np.float64)
    a = np.asarray(agree_counts, np.float64)
    return (m > 0) & (a >= share * m)


def supported_share(match_counts: Sequence[int], agree_counts: Sequence[int],
                    share: float, among: Sequence[int]) -> float:
    """Return the share of the matches of candidates ``among`` held by supporting ones."""
    idx = np.asarray(list(among), np.int64)
    m = np.asarray(match_counts, np.float64)[idx]
    if not len(idx) or m.sum() <= 0:
        return 0.0
    ok = supporting(m, np.asarray(agree_counts, np.float64)[idx], share)
    return float(m[ok].sum() / m.sum())
