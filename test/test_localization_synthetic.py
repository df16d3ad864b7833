"""
Accuracy on the synthetic building against exact ground truth: the issue's targets.

The small site's queries are photos at unseen test points (at least 0.5 m from
every mapping panorama, 1.3-4 m in practice), FOV 50-90 deg not told to the
localizer, 640x360 and 640x480, with exposure, blur and noise. ``accuracy_map`` is
the default-models map (preset ``default``: XFeat, a view every 30 degrees, co-visible
pairs; ``$UNAV_TEST_PRESET`` names another).
Targets (issue 6): success >= 95 %, position median <= 0.3 m and p90 <= 1.0 m,
heading median <= 2 deg. The p90 target is asserted by its nearest-rank definition:
at least 90 % of all queries (failures count as misses), i.e. 27 of 30, localized
within 1.0 m.

Measured margin (``unav bench synthetic --seeds 0``, issue 23): with the best of three
LO-RANSAC runs and weak poses kept as a last resort, 28 of 30 within 1 m on the base
case and on every perturbation (two extractor threads, RANSAC seeds 1-3, 1 cm landmark
jitter; 29 with seed 3), median 0.04-0.07 m, heading median 0.18-0.46 deg, all 30
localized: one query above the 27 needed. Before (one run, no weak poses) the same
table gave 25-28 of 30 and failed on four of its six rows; the build CI measured (26)
is its base row, not noise of the build. The base case misses two "dolly zoom" photos
of one far wall (q05_2 1.17 m, q09_2 2.10 m: every FOV from 45 to 95 deg explains
their matches about as well, so the focal length and the distance to the wall cannot be
told); q09_2 misses in every row (1.7-2.1 m), q05_2 in two more (0.46-1.09 m), and
single rows add q07_0 (3.2 m, RANSAC seed 1) and q04_0 (1.33 m, jitter).

With the landmarks of the floor plan (issue 22, on by default) the base case gives
30 of 30 within 1 m (max 0.96 m), median 0.018 m, p90 0.37 m, heading median 0.11 deg.
On preset ``default`` with the pose support check: 30 localized, 29 of 30 within 1 m
(q07_2 2.69 m), median 0.011 m, p90 0.10 m, heading median 0.09 deg; a fresh build gave
the same per-query results (digest c2fd96a3249e9e9f).
"""

import csv
import hashlib
import json
import math

import numpy as np
import pytest

from unav_ros.geometry import heading_difference_deg
from unav_ros.localization import Localizer


@pytest.fixture(scope='module')
def query_errors(small_site, accuracy_map):
    """Localize every query; return per-query errors of the published, PnP and average."""
    return _localize_queries(small_site, accuracy_map)


def _localize_queries(small_site, accuracy_map, config=None):
    mpp = json.loads((small_site / 'site.json').read_text())['meters_per_pixel']
    loc = Localizer.from_map_dir(accuracy_map, config)
    rows = list(csv.DictReader((small_site / 'queries' / 'queries.csv').open()))
    out = []
    for row in rows:
        res = loc.localize(small_site / 'queries' / row['image'])
        truth = (float(row['x_px']), float(row['y_px']))

        def err(p):
            return math.hypot(p[0] - truth[0], p[1] - truth[1]) * mpp if p else math.nan

        out.append({
            'image': row['image'], 'answer': (res.ok, res.x_px, res.y_px, res.heading_deg),
            'ok': res.ok, 'reason': res.reason, 'source': res.position_source,
            'inliers': res.num_inliers, 'hypotheses': res.hypotheses,
            'published': err((res.x_px, res.y_px)) if res.ok else math.nan,
            'pnp': err(res.pnp_px), 'weighted': err(res.weighted_px),
            'heading': (heading_difference_deg(res.heading_deg, float(row['heading_deg']))
                        if res.ok else math.nan)})
    # what a second build or a second machine can compare (see test_bench_synthetic.py)
    digest = hashlib.sha256(repr([q['answer'] for q in out]).encode()).hexdigest()[:16]
    print(f'accuracy map {accuracy_map.name}: {len(loc.map.landmarks_xyz)} landmarks, '
          f'{len(loc.map.views)} views; per-query results digest {digest}')
    return out


def test_synthetic_building_accuracy(query_errors):
    """Success, position and heading meet the issue's targets on unseen test points."""
    ok = [q for q in query_errors if q['ok']]
    pos = np.array([q['published'] for q in ok])
    heading = np.array([q['heading'] for q in ok])
    print(f'synthetic (accuracy_map): {len(ok)}/{len(query_errors)} localized; position '
          f'median {np.median(pos):.3f} m, p90 {np.percentile(pos, 90):.3f} m, max '
          f'{pos.max():.2f} m; heading median {np.median(heading):.2f} deg; sources '
          f'{[q["source"] for q in ok].count("pnp")} pnp; failures: '
          f'{[q["reason"] for q in query_errors if not q["ok"]]}')
    assert len(ok) >= 0.95 * len(query_errors)
    assert np.median(pos) <= 0.3
    within = sum(q['ok'] and q['published'] <= 1.0 for q in query_errors)
    print(f'{within}/{len(query_errors)} within 1.0 m')
    assert within >= 0.9 * len(query_errors)  # p90 <= 1.0 m, nearest rank (see top)
    assert np.median(heading) <= 2.0


def test_pnp_beats_the_weighted_average(query_errors):
    """Where PnP gives a pose, it is closer to the truth than the paper's weighted average."""
    both = [q for q in query_errors if q['ok'] and math.isfinite(q['pnp'])]
    pnp = np.array([q['pnp'] for q in both])
    weighted = np.array([q['weighted'] for q in both])
    print(f'{len(both)} queries with both: PnP median {np.median(pnp):.3f} m, weighted '
          f'average median {np.median(weighted):.3f} m')
    assert len(both) >= 20
    assert np.median(pnp) < 0.2 * np.median(weighted)


def test_weak_poses_fill_in_where_they_agree(small_site, accuracy_map):
    """
    A pose from too few inliers, published because it agrees with the weighted average.

    With the landmarks of the floor plan every PnP pose of seed 0 has 30 inliers or
    more (before them q07_1 had 29: published from the weighted average 1.39 m off,
    its PnP pose was 0.03 m off; now the fewest are 55). So the rule is asserted with
    ``pnp_min_inliers`` raised to 200: poses of 15-199 inliers are weak then.
    """
    from unav_ros.localization import LocalizerConfig
    strict = _localize_queries(small_site, accuracy_map, LocalizerConfig(pnp_min_inliers=200))
    weak = [q for q in strict if q['ok'] and q['source'] == 'pnp' and q['inliers'] < 200]
    print('weak poses:', [(q['image'], q['inliers'], round(q['published'], 2)) for q in weak])
    assert weak and all(q['inliers'] >= 15 for q in weak)
    assert np.median([q['published'] for q in weak]) < 0.5


def test_pose_support_replaces_poses_the_candidates_do_not_explain(small_site, accuracy_map,
                                                                   query_errors):
    """
    A pooled pose its candidates' matches do not support gives way to one they do.

    Measured on this map (seed 0, preset default): q00_0's three accepted candidates,
    4-18 m from it, pass verification with 103-191 row-keeping wrong matches; their pooled
    pose is 8.8 m off and explains the matches of one of them. With the support check the
    next candidates are matched, one of them supports its own pose, and the answer is
    0.04 m off; q01_0 goes from 18.4 to 0.10 m (27 -> 29 of 30 within 1 m; on preset
    accurate q00_0 9.1 -> 0.02 m). Asserted: every query the check doubted ends no
    farther than 0.05 m beyond the pooled pose, at least one doubted pose moves from over
    1 m to within 0.25 m, and no other answer changes.
    """
    from unav_ros.localization import LocalizerConfig
    pooled = _localize_queries(small_site, accuracy_map, LocalizerConfig(pose_support_share=0))
    doubted, mended = [], []
    for on, off in zip(query_errors, pooled):
        if not on['hypotheses']:
            assert on['answer'] == off['answer'], on['image']
            continue
        doubted.append(on['image'])
        assert on['published'] <= off['published'] + 0.05, on['image']
        if off['published'] > 1.0 and on['published'] <= 0.25:
            mended.append(on['image'])
    print(f'doubted {doubted}; mended {mended}')
    assert mended
