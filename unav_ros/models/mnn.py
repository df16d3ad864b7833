"""Mutual-nearest-neighbour matching: the cheap matcher for any descriptor."""

from typing import Optional, Tuple

import numpy as np

from unav_ros.models.base import Features, Matcher, Matches, ModelError


def mutual_nearest_neighbours(desc0: np.ndarray, desc1: np.ndarray,
                              max_distance: Optional[float] = None,
                              ratio: Optional[float] = None) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return (indices (M, 2) int64, squared L2 distances (M,)) of mutual nearest neighbours.

    ``max_distance`` bounds the (not squared) L2 distance; ``ratio`` is Lowe's
    test on the first and second neighbour distances of image 0's descriptors.
    """
    if len(desc0) == 0 or len(desc1) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.float32)
    if desc0.shape[1] != desc1.shape[1]:
        raise ModelError(f'descriptor sizes differ: {desc0.shape[1]} vs {desc1.shape[1]}')
    d0 = np.asarray(desc0, np.float32)
    d1 = np.asarray(desc1, np.float32)
    sq0 = np.einsum('ij,ij->i', d0, d0)
    sq1 = np.einsum('ij,ij->i', d1, d1)
    # argmin_j |a - b_j|^2 = argmax_j (a.b_j - |b_j|^2 / 2). The reverse direction is a second
    # product reduced along rows: a column-wise argmax of the first is several times slower.
    affinity01 = d0 @ d1.T
    affinity01 -= 0.5 * sq1[None]
    rows = np.arange(len(d0))
    nn01 = affinity01.argmax(axis=1)
    affinity10 = d1 @ d0.T
    affinity10 -= 0.5 * sq0[None]
    nn10 = affinity10.argmax(axis=1)
    idx0 = np.nonzero(nn10[nn01] == rows)[0]
    idx1 = nn01[idx0]
    best = np.maximum(sq0[idx0] - 2.0 * affinity01[idx0, idx1], 0.0)
    keep = np.ones(len(idx0), bool)
    if max_distance is not None:
        keep &= best <= float(max_distance) ** 2
    if ratio is not None and len(d1) > 1:
        # second neighbour: mask the first and take the row maximum again (cheaper than a
        # partition of every row)
        candidates = affinity01[idx0]
        candidates[np.arange(len(idx0)), idx1] = -np.inf
        second = np.maximum(sq0[idx0] - 2.0 * candidates.max(axis=1), 0.0)
        keep &= best <= (float(ratio) ** 2) * second
    return np.stack([idx0[keep], idx1[keep]], axis=1).astype(np.int64), best[keep]


class MutualNNMatcher(Matcher):
    """Mutual nearest neighbours by L2 distance; score = cosine similarity of the pair."""

    runtime_label = 'numpy'
    name = 'mnn'
    default_conf = {'max_distance': None, 'ratio_threshold': None}

    def match(self, features0: Features, features1: Features) -> Matches:
        """Match two feature sets."""
        indices, _ = mutual_nearest_neighbours(features0.descriptors, features1.descriptors,
                                               self.conf['max_distance'],
                                               self.conf['ratio_threshold'])
        a = features0.descriptors[indices[:, 0]]
        b = features1.descriptors[indices[:, 1]]
        cos = np.einsum('ij,ij->i', a, b) / np.maximum(
            np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-12)
        return Matches(indices, cos)
