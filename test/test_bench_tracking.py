"""unav bench tracking's scoring, on crafted fix records (no localization needed)."""

import math

import numpy as np

from unav_ros.bench import tracking as bt


def straight_walk(x0, y0, n, noise=0.02, seed=0, wrong=()):
    """Return the records of a walk along +x at 1 m/s, 2 Hz; frames in ``wrong`` 6 m off."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        gx, gy = x0 + 0.5 * k, y0
        fx, fy = gx + rng.normal(0, noise), gy + rng.normal(0, noise)
        if k in wrong:
            fy += 6.0
        out.append({'t': 0.5 * k, 'gt': [gx, gy, 0.0], 'ok': True, 'fix': [fx, fy, 0.0],
                    'cov': (np.eye(2) * 0.05 ** 2).tolist(), 'source': 'pnp'})
    return out


def test_score_counts_errors_and_jumps_against_the_truth():
    records = straight_walk(0.0, 0.0, 10, noise=0.0, wrong=(5,))
    raw = [r['fix'] for r in records]
    s = bt.score(records, raw)
    assert len(s['pos']) == 10 and max(s['pos']) == 6.0
    assert s['jumps'] == 2           # there and back, while the truth moved 0.5 m
    row = bt.summarize([s])
    assert row['over_1m'] == 1 and row['max_m'] == 6.0 and row['coverage'] == 1.0
    assert row['within_0.25m_2deg'] == 0.9


def test_the_tracker_removes_the_outlier_and_its_jumps():
    records = straight_walk(0.0, 0.0, 20, wrong=(8,))
    tracked = bt.summarize([bt.score(records, bt.track_records(records, None))])
    raw = bt.summarize([bt.score(records, [r['fix'] for r in records])])
    assert raw['jumps'] == 2 and tracked['jumps'] == 0
    assert tracked['max_m'] < 0.5 and tracked['poses'] == 19   # the first waits for a second


def test_kidnapping_splices_far_walks_and_times_the_recovery():
    walks = [straight_walk(0.0, 0.0, 16, seed=1), straight_walk(0.0, 20.0, 16, seed=2)]
    [k, back] = bt.kidnap(walks, None)
    assert k['jump_m'] >= bt.KIDNAP_M and back['jump_m'] >= bt.KIDNAP_M
    assert 0.0 < k['relocalized_s'] <= 2.5 and 0.0 < back['relocalized_s'] <= 2.5
    # agreeing fixes over relocalize_min_s (2 s): the fifth at 2 Hz
    assert math.isclose(k['relocalized_s'], 2.0)
