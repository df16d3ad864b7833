"""``unav bench``: the models benchmark runs and prints median/p90; accuracy helpers."""

import json

import numpy as np
import pytest

from unav_ros.bench.common import format_table, time_calls
from unav_ros.bench.pose_accuracy import (epipolar_summary, estimate_relative_pose,
                                          POSE_METHODS, rotation_angle_deg, sampson_errors_px,
                                          scale_intrinsics)
from unav_ros.cli import main


def test_bench_models_prints_a_row_per_case_and_size(tmp_path, capsys):
    """A cheap case end to end through the real CLI, with the JSON written."""
    out = tmp_path / 'bench.json'
    assert main(['bench', 'models', '--only', 'orb', '--sizes', '640x360', '--repeat', '2',
                 '--warmup', '0', '--no-isolate', '--json', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'median_ms' in text and 'p90_ms' in text and 'orb' in text
    rows = json.loads(out.read_text())['rows']
    assert [(r['model'], r['size']) for r in rows] == [('orb', '640x360')]
    assert 0 < rows[0]['median_ms'] <= rows[0]['p90_ms'] and rows[0]['keypoints'] > 100


def test_bench_rejects_unknown_size(capsys):
    """An unknown size is one clear message and exit code 2."""
    assert main(['bench', 'models', '--sizes', '10x10']) == 2
    assert 'unknown size' in capsys.readouterr().err


def test_time_calls_and_table():
    """Timing statistics come from the timed calls; the table aligns columns."""
    calls = []
    stats = time_calls(lambda: calls.append(1), repeat=5, warmup=2)
    assert len(calls) == 7 and stats['runs'] == 5 and stats['median_ms'] <= stats['p90_ms']
    table = format_table([{'a': 1.234, 'b': 'x'}, {'a': float('inf'), 'b': None}], ['a', 'b'])
    assert table.splitlines()[2].startswith('1.2') and 'inf' in table


def _synthetic_views(rng, K):
    points = rng.uniform([-2, -2, 3], [2, 2, 6], (300, 3))
    a = np.radians(17.0)
    R = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    t = np.array([0.6, 0.05, 0.1])
    x0 = points @ K.T
    cam1 = points @ R.T + t
    x1 = cam1 @ K.T
    return x0[:, :2] / x0[:, 2:], x1[:, :2] / x1[:, 2:], R, t


def test_relative_pose_and_sampson_error_on_exact_geometry():
    """Exact correspondences: the pose is recovered and Sampson errors are ~0 px."""
    rng = np.random.default_rng(0)
    K = np.array([[500.0, 0, 320], [0, 500, 180], [0, 0, 1]])
    p0, p1, R, t = _synthetic_views(rng, K)
    for method in POSE_METHODS:
        R_est, t_est, inliers = estimate_relative_pose(p0, p1, K, K, method=method)
        assert rotation_angle_deg(R_est.T @ R) < 0.1 and inliers > 290, method
        assert np.degrees(np.arccos(np.clip(t_est @ t / np.linalg.norm(t_est) /
                                            np.linalg.norm(t), -1, 1))) < 1.0, method
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, 7.0 * t  # the scale of t must not matter
    errors = sampson_errors_px(p0, p1, K, np.zeros(4), T)
    assert errors.max() < 1e-3
    shifted = sampson_errors_px(p0, p1 + [0, 3.0], K, np.zeros(4), T)
    assert np.median(shifted) > 0.5  # off-epipolar matches are measured as such
    summary = epipolar_summary(errors, [300])
    assert summary['within_1px'] == 1.0 and summary['matches_per_pair'] == 300


def test_scale_intrinsics_maps_pixel_centres():
    """Halving an image halves f and maps the principal point with the pixel-centre rule."""
    K = np.array([[100.0, 0, 50], [0, 100, 40], [0, 0, 1]])
    K2 = scale_intrinsics(K, 0.5, 0.5)
    assert K2[0, 0] == 50 and K2[0, 2] == 24.75 and K2[1, 2] == 19.75


def test_a_broken_benchmark_does_not_break_the_others(monkeypatch, capsys):
    """A benchmark whose module cannot be imported reports it; the others still run."""
    import unav_ros.bench.cli as bench_cli
    monkeypatch.setitem(bench_cli.BENCHMARKS, 'broken', ('unav_ros.bench.no_such_module', 'x'))
    assert main(['bench', 'broken']) == 1
    assert 'no_such_module' in capsys.readouterr().err
    assert main(['bench', 'models', '--sizes', '10x10']) == 2


def test_bench_accuracy_prints_the_15_pair_table(capsys):
    """The accuracy benchmark runs end to end (ORB, 320 px: cheap) and tabulates 15 pairs."""
    from unav_ros.bench.common import DEV_DATA
    if not (DEV_DATA / 'scannet_pairs').is_dir():
        pytest.skip(f'test data missing: {DEV_DATA}')
    assert main(['bench', 'accuracy', '--combos', 'orb+mnn', '--no-fox', '--width', '320']) == 0
    out = capsys.readouterr().out
    table = out[out.index('ScanNet relative rotation'):].splitlines()
    assert sum(line.startswith('scene0') for line in table) == 15
    assert any(line.startswith('within 10 deg') for line in table)
    assert main(['bench', 'accuracy', '--combos', 'nope+mnn']) == 2
