"""
Query-to-candidate matching: the cheap matcher first, the learned one only where it falls short.

:class:`MatcherCascade` matches a query's features to a batch of retrieved candidate
views and verifies the matches geometrically (m_j = what RANSAC keeps). Every
candidate gets the cheap matcher (``LocalizerConfig.matcher``, mutual nearest
neighbours). When the best verified count of the photo so far is below
``cascade_min_matches``, the learned matcher (``cascade_matcher``: by default the one
that linked the map's landmarks, LighterGlue for XFeat) also matches the best-ranked
candidates of the batch that it has not matched yet, at most ``cascade_k`` calls per
photo: a latency budget. A candidate keeps whichever matcher's verified matches are
more. :class:`CascadeLog` records, per matched candidate, which matcher's matches
count and how many learned calls ran.

``cascade_k = 0`` is the cheap matcher alone (the behaviour before the cascade);
``matcher = 'lighterglue'`` with ``cascade_k = 0`` is the learned matcher alone.
"""

from dataclasses import dataclass, field
import logging
import time
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from unav_ros.models.base import Features, Matcher

LOG = logging.getLogger(__name__)

# (query keypoints (M, 2), reference keypoints (M, 2)) -> inlier mask (M,)
Verifier = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass
class CascadeLog:
    """
    What the cascade did for one photo.

    ``matchers`` has one matcher name per matched candidate, in matching order (the
    one whose verified matches count); ``learned_calls`` counts learned-matcher calls;
    ``best`` is the largest verified count so far.
    """

    matchers: List[str] = field(default_factory=list)
    learned_calls: int = 0
    best: int = 0


class MatcherCascade:
    """
    Cheap matcher on every candidate, learned matcher on the top ones of a short photo.

    :param cheap: the matcher every candidate gets.
    :param learned: the fallback matcher (None: the cheap one alone).
    :param budget: at most this many learned calls per photo (0: never).
    :param min_matches: the learned matcher runs while the photo's best verified
        count is below this.
    """

    def __init__(self, cheap: Matcher, learned: Optional[Matcher] = None, budget: int = 0,
                 min_matches: int = 0) -> None:
        self.cheap = cheap
        self.learned = learned if budget > 0 else None
        self.budget = int(budget) if learned is not None else 0
        self.min_matches = int(min_matches)

    @property
    def enabled(self) -> bool:
        """Tell whether the learned matcher can run at all."""
        return self.learned is not None and self.budget > 0

    def match(self, feats: Features, refs: Sequence[Features], verify: Verifier,
              log: CascadeLog, timings: Optional[Dict[str, float]] = None
              ) -> List[np.ndarray]:
        """
        Return, per reference, the (m_j, 2) verified matches (query index, reference index).

        ``log`` carries the photo's state across batches (escalation matches further
        candidates in later calls); ``timings`` gets 'match', 'verify' and, when the
        learned matcher ran, 'cascade' (its matching and verification) in ms.
        """
        timings = {} if timings is None else timings
        start = time.perf_counter()
        raw = self.cheap.match_batch([(feats, ref) for ref in refs])
        start = _add(timings, 'match', start)
        out = [_verified(feats, ref, m.indices, verify) for ref, m in zip(refs, raw)]
        _add(timings, 'verify', start)
        names = [self.cheap.name] * len(refs)
        log.best = max([log.best] + [len(m) for m in out])
        left = self.budget - log.learned_calls
        if self.enabled and left > 0 and log.best < self.min_matches and len(refs):
            chosen = list(range(min(left, len(refs))))  # refs come in retrieval order
            start = time.perf_counter()
            learned = self.learned.match_batch([(feats, refs[j]) for j in chosen])
            for j, m in zip(chosen, learned):
                idx = _verified(feats, refs[j], m.indices, verify)
                if len(idx) > len(out[j]):
                    out[j], names[j] = idx, self.learned.name
            _add(timings, 'cascade', start)
            log.learned_calls += len(chosen)
            log.best = max([log.best] + [len(m) for m in out])
            LOG.debug('cascade: %s on %d candidate(s), best verified count now %d',
                      self.learned.name, len(chosen), log.best)
        log.matchers.extend(names)
        return out


def _verified(feats: Features, ref: Features, idx: np.ndarray, verify: Verifier) -> np.ndarray:
    keep = verify(feats.keypoints[idx[:, 0]], ref.keypoints[idx[:, 1]])
    return idx[keep]


def _add(timings: Dict[str, float], name: str, start: float) -> float:
    """Add the milliseconds since ``start`` to ``timings[name]``; return the time now."""
    now = time.perf_counter()
    timings[name] = timings.get(name, 0.0) + (now - start) * 1000.0
    return now
