"""
Retrieval of reference views by global descriptor (UNav Eq. 2: Euclidean distance).

``exact`` compares the query with every view (one matrix-vector product);
``ivf`` (inverted file) clusters the views with k-means once and compares the
query only with the views of its ``probe`` nearest clusters, for maps past
~100k views. Both rank by squared Euclidean distance, smallest first.
"""

import logging
import math
from typing import Optional, Tuple

import numpy as np

from unav_ros.models.kmeans import kmeans, squared_distances

LOG = logging.getLogger(__name__)


class GlobalIndex:
    """Nearest reference views of a query descriptor; ``add`` appends views (map evolution)."""

    def __init__(self, descriptors: np.ndarray, method: str = 'exact', lists: int = 0,
                 probe: int = 8, seed: int = 0) -> None:
        """
        Index (N, D) descriptors.

        :param method: 'exact' or 'ivf'.
        :param lists: number of k-means cells for 'ivf' (0: about sqrt(N)).
        :param probe: cells searched per query for 'ivf'.
        """
        if method not in ('exact', 'ivf'):
            raise ValueError(f'retrieval method must be exact or ivf, got {method!r}')
        self.descriptors = np.ascontiguousarray(descriptors, np.float32)
        if self.descriptors.ndim != 2:
            raise ValueError(f'descriptors must be (N, D), got shape {self.descriptors.shape}')
        self.method = method
        self.probe = int(probe)
        self._sq_norms = np.einsum('ij,ij->i', self.descriptors, self.descriptors)
        self.centroids: Optional[np.ndarray] = None
        if method == 'ivf' and len(self.descriptors):
            self._build_ivf(int(lists) or max(1, int(round(math.sqrt(len(self.descriptors))))),
                            seed)

    def __len__(self) -> int:
        return len(self.descriptors)

    def _build_ivf(self, lists: int, seed: int) -> None:
        lists = min(lists, len(self.descriptors))
        sample = self.descriptors
        if len(sample) > 128 * lists:
            rng = np.random.default_rng(seed)
            sample = sample[rng.choice(len(sample), 128 * lists, replace=False)]
        self.centroids = kmeans(sample, lists, iterations=20, seed=seed)
        self._labels = np.zeros(0, np.int64)
        self._assign(np.arange(len(self.descriptors)))
        LOG.info('retrieval: IVF index of %d views in %d cells', len(self), lists)

    def _assign(self, rows: np.ndarray) -> None:
        labels = np.empty(0, np.int64) if not len(rows) else squared_distances(
            self.descriptors[rows], self.centroids).argmin(axis=1)
        self._labels = np.concatenate([self._labels, labels])
        order = np.argsort(self._labels, kind='stable')
        bounds = np.searchsorted(self._labels[order], np.arange(len(self.centroids) + 1))
        self._cells = [order[bounds[c]:bounds[c + 1]] for c in range(len(self.centroids))]

    def add(self, descriptors: np.ndarray) -> None:
        """Append views (their rows follow the existing ones)."""
        new = np.ascontiguousarray(descriptors, np.float32).reshape(-1, self.descriptors.shape[1])
        start = len(self.descriptors)
        self.descriptors = np.concatenate([self.descriptors, new])
        self._sq_norms = np.concatenate([self._sq_norms, np.einsum('ij,ij->i', new, new)])
        if self.centroids is not None:
            self._assign(np.arange(start, len(self.descriptors)))

    def distances(self, query: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Return the squared distances of the query to the views ``rows`` (exact)."""
        q = np.asarray(query, np.float32).reshape(-1)
        rows = np.asarray(rows, np.int64)
        dist = self._sq_norms[rows] - 2.0 * (self.descriptors[rows] @ q) + float(q @ q)
        return np.maximum(dist, 0.0).astype(np.float32)

    def search(self, query: np.ndarray, k: int) -> Tuple[np.ndarray, np.ndarray]:
        """Return (rows, squared distances) of the k nearest views, nearest first."""
        q = np.asarray(query, np.float32).reshape(-1)
        if q.shape[0] != self.descriptors.shape[1]:
            raise ValueError(f'query descriptor has {q.shape[0]} dimensions, the map '
                             f'{self.descriptors.shape[1]}')
        if self.centroids is None:
            rows = None
            dist = self._sq_norms - 2.0 * (self.descriptors @ q)
        else:
            cell_dist = squared_distances(q[None], self.centroids)[0]
            cells = np.argsort(cell_dist)[:self.probe]
            rows = np.concatenate([self._cells[c] for c in cells])
            dist = self._sq_norms[rows] - 2.0 * (self.descriptors[rows] @ q)
        k = min(int(k), len(dist))
        if k <= 0:
            return np.zeros(0, np.int64), np.zeros(0, np.float32)
        top = np.argpartition(dist, k - 1)[:k] if k < len(dist) else np.arange(len(dist))
        top = top[np.argsort(dist[top], kind='stable')]
        sq = np.maximum(dist[top] + float(q @ q), 0.0)
        chosen = top if rows is None else rows[top]
        return chosen.astype(np.int64), sq.astype(np.float32)
