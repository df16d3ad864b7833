"""
Repeatability: ``unav bench synthetic`` end to end, RANSAC seeds, the pose bins.

The bench runs on the quick ORB test map (the session's ``small_site`` and
``small_map``, linked into the bench's cache) and rebuilds that map from scratch:
the rebuilt map must hold the same landmarks and give the same per-query results.
"""

import json
import math
import os

import numpy as np
import pytest

from unav_ros.bench.synthetic import compare_records, parse_case, row_figures
from unav_ros.cli import main
from unav_ros.evaluation.metrics import pose_shares, Sample
from unav_ros.localization import Localizer
from unav_ros.localization.config import LocalizerConfig
from unav_ros.localization.verification import verify_matches


@pytest.fixture
def bench_cache(tmp_path, small_site, small_map):
    """Return a bench cache that already holds the session's small site and ORB map."""
    (tmp_path / 'sim').mkdir()
    (tmp_path / 'maps').mkdir()
    os.symlink(small_site, tmp_path / 'sim' / small_site.name)
    os.symlink(small_map, tmp_path / 'maps' / small_map.name)
    return tmp_path


def test_bench_rebuilds_the_same_map_and_results(bench_cache, capsys):
    """A second build from scratch: identical landmarks, identical answers per query."""
    out = bench_cache / 'rows.json'
    code = main(['bench', 'synthetic', '--quick', '--cache', str(bench_cache), '--limit', '6',
                 '--perturbations', 'base,ransac2', '--rebuild', '--no-check',
                 '--json', str(out)])
    text = capsys.readouterr().out
    assert 'rebuilt in' in text and 'identical map' in text, text
    assert 'rebuilt vs base: 0 queries differ' in text, text
    assert code == 0
    rows = json.loads(out.read_text())['rows']
    assert [r['case'] for r in rows] == ['base', 'ransac2', 'rebuilt']
    base, rebuilt = rows[0]['queries'], rows[2]['queries']
    assert len(base) == 6 and base == rebuilt
    assert sum(q['ok'] for q in base) >= 4  # the ORB map localizes most of them


def test_same_seed_same_result_and_seeds_are_used(small_site, small_map):
    """Each seed gives one result, whichever localizer instance runs it and how often."""
    images = [small_site / 'queries' / f'q0{i}_1.jpg' for i in range(4)]
    answers = {}
    for seed in (0, 7, 0, 7):
        loc = Localizer.from_map_dir(small_map, LocalizerConfig(ransac_seed=seed))
        got = [(r.ok, r.x_px, r.y_px, r.heading_deg, r.num_inliers)
               for r in map(loc.localize, images)]
        assert answers.setdefault(seed, got) == got, seed
    assert sum(a[0] for a in answers[0]) >= 3


def test_verification_seed_keeps_the_mask_aligned():
    """A shuffled RANSAC draw still marks the same pairs: the mask maps back to the input."""
    rng = np.random.default_rng(3)
    p0 = rng.uniform(0, 600, (200, 2))
    p1 = p0 + np.array([12.0, -4.0])  # a pure translation: every pair is consistent
    outliers = rng.choice(200, 40, replace=False)
    p1[outliers] = rng.uniform(0, 600, (40, 2))
    for seed in (0, 1, 5):
        keep = verify_matches(p0, p1, 'homography', 3.0, 0.999, seed)
        assert keep.sum() >= 155 and not keep[outliers].any(), seed


def test_pose_shares_count_failures_as_misses():
    """The benchmark bins: both position and heading must be inside; failures are misses."""
    def sample(err_m, err_deg, ok=True):
        return Sample('k', 'p', 0.0, 0.0, 90.0, ok, '', err_m, 0.0, 90.0 + err_deg)
    samples = [sample(0.1, 1.0), sample(0.1, 3.0), sample(0.4, 4.0), sample(0.9, 9.0),
               sample(0.0, 0.0, ok=False)]
    shares = pose_shares(samples)
    assert shares == {'0.25m_2deg': 0.2, '0.5m_5deg': 0.6, '1m_10deg': 0.8}
    fig = row_figures(samples)
    assert fig['success'] == '4/5' and fig['within_1m'] == '4/5' and fig['targets'] == 'MISSED'
    assert math.isclose(fig['median_m'], 0.25)


def test_cases_and_record_comparison():
    """Perturbation names parse to kind and number; unknown ones are a clear error."""
    assert parse_case('ransac2') == ('ransac', 2.0)
    assert parse_case('jitter1') == ('jitter', 1.0)
    assert parse_case('threads2') == ('threads', 2.0)
    assert parse_case('base') == ('base', 0.0)
    with pytest.raises(ValueError, match='unknown perturbation'):
        parse_case('wobble')
    a = [{'image': 'a', 'ok': True, 'x_m': 1.0, 'y_m': 2.0, 'heading_deg': 3.0, 'inliers': 40}]
    b = [dict(a[0], x_m=1.0000001)]
    assert compare_records(a, a) == [] and compare_records(a, b) == ['a']
