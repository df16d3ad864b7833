"""Prior-guided localization: the gate and ranking, and the Localizer with and without a prior."""

import csv
import math

import numpy as np
import pytest

from unav_ros.localization.prior import gate_views, Prior, rank_candidates, yaw_difference


def test_gate_keeps_near_views_facing_the_predicted_way():
    """Gate keeps near views facing the predicted way."""
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [3.4, 0.0], [3.6, 0.0], [0.0, -2.0], [20.0, 5.0],
                   [0.5, 0.5]])
    yaws = np.array([0.0, 0.5, 0.0, 0.0, -0.4, 0.0, math.pi])
    prior = Prior(0.0, 0.0, 0.0, sigma_m=0.5, sigma_yaw=0.1)
    # radius 3 * 0.5 + 2 = 3.5 m, heading within 60 deg + 0.3 rad
    assert gate_views(prior, xy, yaws, 3.0, 2.0, 60.0).tolist() == [0, 1, 2, 4]
    # no heading: every near view, whichever way it faces
    assert gate_views(Prior(0.0, 0.0, None, 0.5), xy, yaws, 3.0, 2.0, 60.0).tolist() == \
        [0, 1, 2, 4, 6]
    # a bigger sigma widens the gate
    assert 3 in gate_views(Prior(0.0, 0.0, 0.0, sigma_m=1.0), xy, yaws, 3.0, 2.0, 60.0)
    # far from every view: nothing
    assert len(gate_views(Prior(100.0, 100.0, 0.0), xy, yaws, 3.0, 2.0, 60.0)) == 0
    assert yaw_difference(np.array([math.pi - 0.1]), -math.pi + 0.1)[0] == pytest.approx(0.2)


def test_rank_orders_the_gated_views_by_descriptor_distance():
    """Rank orders the gated views by descriptor distance."""
    rows = np.array([4, 7, 9, 12])
    assert rank_candidates(rows, np.array([0.5, 0.1, 0.3, 0.1]), 3).tolist() == [7, 12, 9]
    assert rank_candidates(rows, np.array([0.5, 0.1, 0.3, 0.1]), 10).tolist() == [7, 12, 9, 4]


def test_prior_values_are_checked_and_built_from_a_result():
    """Prior values are checked and built from a result."""
    from unav_ros.localization import LocalizationResult
    with pytest.raises(ValueError, match='sigma_m'):
        Prior(0.0, 0.0, 0.0, sigma_m=0.0)
    with pytest.raises(ValueError, match='x_m'):
        Prior(float('nan'), 0.0)
    assert Prior.from_result(LocalizationResult.failure('dark')) is None
    assert Prior.from_result(None) is None
    res = LocalizationResult(True, x_m=1.0, y_m=2.0, yaw=0.3)
    assert Prior.from_result(res, 0.7) == Prior(1.0, 2.0, 0.3, 0.7, math.radians(15.0))


@pytest.fixture(scope='module')
def walk(small_site):
    """Return (site, four walk rows spread over the walk)."""
    with (small_site / 'walk' / 'walk.csv').open() as f:
        rows = list(csv.DictReader(f))
    return small_site, rows[10::30]


@pytest.fixture(scope='module')
def localizer(small_map):
    """
    Return a localizer on the ORB test map, guided poses taken on one view.

    ORB photos pass the location rule on one candidate view (the others have fewer
    than ``min_matches``), so with the default ``prior_min_views`` (2) the unguided
    search would check every guided pose (tested below).
    """
    from unav_ros.localization import Localizer, LocalizerConfig
    return Localizer.from_map_dir(small_map, LocalizerConfig(prior_min_views=1))


def _error(res, row):
    return math.hypot(res.x_m - float(row['x_m']), res.y_m - float(row['y_m']))


def _truth_prior(row, dx=0.0, dy=0.0):
    from unav_ros.geometry import heading_to_yaw
    return Prior(float(row['x_m']) + dx, float(row['y_m']) + dy,
                 heading_to_yaw(float(row['heading_deg'])), 0.5, math.radians(15.0))


def test_no_prior_gives_the_unguided_candidates(walk, localizer):
    """No prior gives the unguided candidates."""
    from unav_ros.localization.query_image import prepare_query
    site, rows = walk
    cfg = localizer.config
    for row in rows[:2]:
        path = site / 'walk' / row['image']
        res = localizer.localize(path, prior=None)
        assert res.ok and res.guided == '' and not res.prior_used
        assert res.to_json()['guided'] == '' and res.to_json()['prior_used'] is False
        query, _ = prepare_query(str(path), localizer.max_side, cfg.min_image_side,
                                 cfg.min_mean_intensity, cfg.max_mean_intensity,
                                 cfg.min_contrast)
        feats = localizer.extractor.extract(query.image)
        top, _ = localizer.index.search(localizer.global_model.describe(query.image, feats),
                                        cfg.k_max)
        names = [localizer.map.views.names[int(r)] for r in top]
        assert [n for n, _ in res.candidates] == names[:len(res.candidates)]
        again = localizer.localize(path)
        assert again.candidates == res.candidates
        assert (again.x_m, again.y_m) == (res.x_m, res.y_m)


def test_prior_near_the_truth_matches_fewer_nearby_views(walk, localizer):
    """Prior near the truth matches fewer nearby views."""
    site, rows = walk
    cfg = localizer.config
    xy_m, yaws = localizer._view_poses()
    index = {name: i for i, name in enumerate(localizer.map.views.names)}
    guided_count = 0
    plain_errors, guided_errors = [], []
    for row in rows:
        path = site / 'walk' / row['image']
        plain = localizer.localize(path)
        prior = _truth_prior(row, 0.3, -0.2)
        res = localizer.localize(path, prior)
        assert res.ok
        gate = cfg.prior_sigmas * prior.sigma_m + cfg.prior_margin_m
        rows_used = [index[n] for n, _ in res.candidates]
        if not res.prior_used:  # a fallback answers as the unguided search does
            assert res.guided.startswith('fallback') and res.candidates == plain.candidates
        if res.prior_used:
            guided_count += 1
            assert len(res.candidates) <= cfg.prior_k_max < len(plain.candidates)
            d = np.hypot(*(xy_m[rows_used] - [prior.x_m, prior.y_m]).T)
            assert np.all(d <= gate + 1e-9)  # far views dropped
            assert np.all(yaw_difference(yaws[rows_used], prior.yaw)
                          <= math.radians(cfg.prior_max_yaw_deg) + 3 * prior.sigma_yaw)
            # the nearest views the unguided search found useful are kept
            near = [n for n, m in plain.candidates[:cfg.prior_top_k]
                    if m > cfg.fallback_matches
                    and np.hypot(*(xy_m[index[n]] - [prior.x_m, prior.y_m])) <= gate - 0.5
                    and yaw_difference(yaws[[index[n]]], prior.yaw)[0] <= math.radians(45)]
            assert set(near) <= {n for n, _ in res.candidates}
            # fewer candidates, fewer points for PnP: not much worse (ORB map)
            assert _error(res, row) < max(1.5, _error(plain, row) + 1.0)
            plain_errors.append(_error(plain, row))
            guided_errors.append(_error(res, row))
    assert guided_count >= len(rows) // 2  # the others fell back (checked below)
    assert np.median(guided_errors) <= np.median(plain_errors) + 0.5


def test_wrong_prior_falls_back_to_the_unguided_search(walk, localizer):
    """Wrong prior falls back to the unguided search."""
    site, rows = walk
    row = rows[1]
    path = site / 'walk' / row['image']
    plain = localizer.localize(path)
    xy_m, _ = localizer._view_poses()
    # the view farthest from the truth: a real place in the map, but the wrong one
    far = xy_m[np.argmax(np.hypot(*(xy_m - [float(row['x_m']), float(row['y_m'])]).T))]
    wrong = localizer.localize(path, Prior(float(far[0]), float(far[1]), 0.0, 0.5))
    assert wrong.guided.startswith('fallback') and not wrong.prior_used
    assert wrong.ok and (wrong.x_m, wrong.y_m) == (plain.x_m, plain.y_m)
    assert wrong.candidates == plain.candidates
    assert _error(wrong, row) == pytest.approx(_error(plain, row))
    off_map = localizer.localize(path, Prior(1e4, 1e4, None, 0.5))
    assert off_map.guided == 'fallback: no view near the prior'
    assert (off_map.x_m, off_map.y_m) == (plain.x_m, plain.y_m)


def test_a_guided_pose_on_too_few_views_is_checked_by_the_unguided_search(walk, localizer):
    """With fewer than prior_min_views views the unguided pose wins only with more inliers."""
    from dataclasses import replace
    site, rows = walk
    config = localizer.config
    seen = set()
    for row in rows:
        path = site / 'walk' / row['image']
        plain = localizer.localize(path)
        guided = localizer.localize(path, _truth_prior(row))
        if not guided.prior_used:
            continue
        try:
            localizer.config = replace(config, prior_min_views=len(guided.accepted) + 1)
            checked = localizer.localize(path, _truth_prior(row))
        finally:
            localizer.config = config
        if plain.position_source == 'pnp' and plain.num_inliers > guided.num_inliers:
            seen.add('unguided')
            assert checked.guided.startswith('fallback: the unguided search found more')
            assert checked.candidates == plain.candidates
            assert (checked.x_m, checked.y_m) == (plain.x_m, plain.y_m)
        else:
            seen.add('guided')
            assert checked.prior_used and checked.candidates == guided.candidates
            assert (checked.x_m, checked.y_m) == (guided.x_m, guided.y_m)
        assert checked.timings_ms['total'] > 0
    assert seen, 'no guided answer to check'


def test_the_second_opinion_keeps_the_pose_with_more_inliers(localizer):
    """Crafted results: the unguided PnP pose replaces the guided one only with more inliers."""
    from unav_ros.localization import LocalizationResult
    guided = LocalizationResult(True, x_m=1.0, y_m=2.0, num_inliers=120, accepted=['a'],
                                position_source='pnp')
    for inliers, source, wins in ((121, 'pnp', True), (120, 'pnp', False),
                                  (500, 'weighted', False), (40, 'pnp', False)):
        unguided = LocalizationResult(True, x_m=9.0, y_m=9.0, num_inliers=inliers,
                                      position_source=source)
        res, state, why = localizer._second_opinion((guided, 'g'), (unguided, 'u'))
        assert (res is unguided, state) == ((True, 'u') if wins else (False, 'g'))
        assert why.startswith('fallback: the unguided') if wins else why == 'guided'
    failed = LocalizationResult.failure('no pose')
    assert localizer._second_opinion((guided, 'g'), (failed, None))[0] is guided
