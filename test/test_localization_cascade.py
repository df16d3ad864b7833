"""The matcher cascade: the learned matcher runs only where the cheap one fell short."""

from pathlib import Path

import numpy as np
import pytest

from unav_ros.localization.cascade import CascadeLog, MatcherCascade
from unav_ros.localization.config import ConfigError, LocalizerConfig
from unav_ros.models.base import Features, Matcher, Matches


def _features(n: int, seed: int = 0) -> Features:
    rng = np.random.default_rng(seed)
    return Features(rng.uniform(0, 600, (n, 2)), rng.standard_normal((n, 8)),
                    np.ones(n), (640, 480))


class FixedMatcher(Matcher):
    """Matches keypoint i to keypoint i for the first ``count`` keypoints; counts its calls."""

    default_conf = {'count': 10}

    def __init__(self, name: str, count: int) -> None:
        self.name = name
        super().__init__({'count': count})
        self.calls = 0

    def match(self, features0: Features, features1: Features) -> Matches:
        """Match the first ``count`` keypoints one to one."""
        self.calls += 1
        n = min(self.conf['count'], len(features0), len(features1))
        return Matches(np.stack([np.arange(n), np.arange(n)], axis=1), np.ones(n))


class Counting:
    """Wraps a matcher and counts the pairs it is asked to match."""

    def __init__(self, inner) -> None:
        self.inner, self.name, self.calls = inner, inner.name, 0

    def match_batch(self, pairs):
        """Count, then match with the wrapped matcher."""
        self.calls += len(pairs)
        return self.inner.match_batch(pairs)


def keep_all(points0: np.ndarray, points1: np.ndarray) -> np.ndarray:
    """Keep every match (a verifier that rejects nothing)."""
    return np.ones(len(points0), bool)


def test_learned_matcher_skipped_when_the_cheap_one_suffices():
    cheap, learned = FixedMatcher('cheap', 80), FixedMatcher('learned', 200)
    cascade = MatcherCascade(cheap, learned, budget=3, min_matches=75)
    log = CascadeLog()
    refs = [_features(300, s) for s in range(1, 6)]
    out = cascade.match(_features(300), refs, keep_all, log)
    assert [len(m) for m in out] == [80] * 5
    assert learned.calls == 0 and log.learned_calls == 0
    assert log.matchers == ['cheap'] * 5 and log.best == 80


def test_learned_matcher_runs_on_the_top_candidates_within_its_budget():
    cheap, learned = FixedMatcher('cheap', 20), FixedMatcher('learned', 120)
    cascade = MatcherCascade(cheap, learned, budget=3, min_matches=75)
    log = CascadeLog()
    timings = {}
    out = cascade.match(_features(300), [_features(300, s) for s in range(1, 6)], keep_all,
                        log, timings)
    assert learned.calls == 3 and log.learned_calls == 3  # the first (best-ranked) three
    assert [len(m) for m in out] == [120, 120, 120, 20, 20]
    assert log.matchers == ['learned'] * 3 + ['cheap'] * 2
    assert set(timings) == {'match', 'verify', 'cascade'}
    # a later batch (K escalation) of the same photo: the budget is spent, and met anyway
    cascade.match(_features(300), [_features(300, 9)], keep_all, log)
    assert learned.calls == 3 and log.matchers[-1] == 'cheap'


def test_budget_carries_over_batches_and_the_better_matcher_wins():
    cheap, learned = FixedMatcher('cheap', 30), FixedMatcher('learned', 10)
    cascade = MatcherCascade(cheap, learned, budget=3, min_matches=75)
    log = CascadeLog()
    cascade.match(_features(300), [_features(300, 1), _features(300, 2)], keep_all, log)
    assert log.learned_calls == 2 and log.matchers == ['cheap', 'cheap']  # learned found less
    cascade.match(_features(300), [_features(300, 3), _features(300, 4)], keep_all, log)
    assert learned.calls == 3 and log.learned_calls == 3  # one call left for the second batch


def test_cascade_off_without_budget_or_learned_matcher():
    cheap, learned = FixedMatcher('cheap', 5), FixedMatcher('learned', 100)
    for cascade in (MatcherCascade(cheap, learned, budget=0, min_matches=75),
                    MatcherCascade(cheap, None, budget=3, min_matches=75)):
        log = CascadeLog()
        cascade.match(_features(50), [_features(50, 1)], keep_all, log)
        assert not cascade.enabled and log.learned_calls == 0
    assert learned.calls == 0


def test_verification_applies_to_the_learned_matches():
    cheap, learned = FixedMatcher('cheap', 10), FixedMatcher('learned', 100)
    cascade = MatcherCascade(cheap, learned, budget=1, min_matches=75)

    def keep_left(points0, points1):
        return points0[:, 0] < 300
    log = CascadeLog()
    feats = _features(300)
    out = cascade.match(feats, [_features(300, 1)], keep_left, log)
    assert len(out[0]) == int((feats.keypoints[:100, 0] < 300).sum())
    assert log.matchers == ['learned']


@pytest.mark.parametrize('bad', [{'cascade_k': -1}, {'cascade_min_matches': -5},
                                 {'cascade_matcher_conf': 'x'}])
def test_config_validates_the_cascade_options(bad):
    with pytest.raises(ConfigError):
        LocalizerConfig(**bad)


def test_config_default_and_from_dict():
    cfg = LocalizerConfig.from_dict({'cascade_k': 2, 'cascade_min_matches': 100,
                                     'cascade_matcher': 'lighterglue'})
    assert (cfg.cascade_k, cfg.cascade_min_matches, cfg.cascade_matcher) == (
        2, 100, 'lighterglue')
    assert 'cascade_k' in LocalizerConfig().to_dict()


def _query(site: Path) -> Path:
    return sorted((site / 'queries').glob('*.jpg'))[0]


def test_localizer_counts_learned_calls_on_a_map(small_site, small_map):
    """On the ORB test map: an uncapped mutual-NN matcher stands in for the learned one."""
    from unav_ros.localization.localizer import Localizer
    query = _query(small_site)
    base = {'cascade_k': 2, 'cascade_matcher': 'mnn',
            'cascade_matcher_conf': {'ratio_threshold': None}}
    short = Localizer.from_map_dir(small_map, LocalizerConfig(
        **base, cascade_min_matches=100000))  # the cheap matcher always falls short
    assert short.cascade.enabled
    short.cascade.learned = counted = Counting(short.cascade.learned)
    res = short.localize(query)
    assert counted.calls == 2 and res.learned_calls == 2
    assert len(res.matchers) == len(res.candidates)
    assert set(res.matchers) <= {'mnn'}  # both named mnn; the count tells them apart
    assert res.to_json()['learned_calls'] == 2 and len(res.to_json()['matchers']) == len(
        res.candidates)

    enough = Localizer.from_map_dir(small_map, LocalizerConfig(**base, cascade_min_matches=0))
    enough.cascade.learned = counted = Counting(enough.cascade.learned)
    res = enough.localize(query)
    assert counted.calls == 0 and res.learned_calls == 0
    assert len(res.matchers) == len(res.candidates) and set(res.matchers) == {'mnn'}


def test_localizer_default_and_map_matcher_leave_the_cascade_off(small_map):
    from unav_ros.localization.localizer import Localizer
    assert LocalizerConfig().cascade_k > 0  # on by default ...
    # ... but cascade_matcher '' on a map linked with the cheap matcher: nothing to fall
    # back on (this ORB map was linked with mutual NN)
    assert not Localizer.from_map_dir(small_map).cascade.enabled
    loc = Localizer.from_map_dir(small_map, LocalizerConfig(
        cascade_k=0, cascade_matcher='mnn'))  # cascade_k 0: the cheap matcher alone
    assert not loc.cascade.enabled and loc.cascade.learned is None


def test_localizer_takes_the_maps_learned_matcher_by_default(small_map):
    """A map whose landmarks LighterGlue linked gets it as the cascade's learned matcher."""
    from unav_ros.localization.localizer import Localizer
    from unav_ros.mapfile import load_map
    data = load_map(small_map, with_features=True)
    data.models['matcher'] = {'name': 'lighterglue',  # as a map records it: its full conf
                              'conf': {'filter_threshold': 0.1, 'num_threads': None}}
    loc = Localizer(data, LocalizerConfig())
    assert loc.matcher.name == 'mnn' and loc.cascade.enabled
    assert loc.cascade.learned.name == 'lighterglue' and loc.cascade.budget == 3
    assert loc.cascade.learned.conf['num_threads'] == LocalizerConfig().num_threads
