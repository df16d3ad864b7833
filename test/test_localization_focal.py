"""The focal length learned once: the learner's rule, its store, and calibrated PnP."""

import csv
import json
import logging
import math
import os

import numpy as np
import pytest
from test_localization_pnp import rotation_error_deg, synthetic_view

from unav_ros.localization.focal import (
    FocalLearner, FocalObservation, FocalStoreError, load_focal, load_focals, remove_focal,
    save_focal)
from unav_ros.localization.pnp import estimate_pose
from unav_ros.localization.query_image import focal_from_fov

W = 640
TRUE_F = focal_from_fov(W, 70.0)


def fix(focal_px, inliers=200, pnp=True, source='estimated', width=W):
    """Return a free-focal observation."""
    return FocalObservation(focal_px, width, inliers, pnp, source)


def calibrated(ok=True, matched=True, inliers=200, **check):
    """Return an observation of a frame localized with the known focal length."""
    return FocalObservation(TRUE_F if ok else None, W, inliers if ok else 0, ok,
                            'known' if ok else '', matched, **check)


def test_learns_the_median_of_confident_fixes_only():
    """Learns the median of confident fixes only."""
    learner = FocalLearner(fixes=5, min_inliers=30)
    noisy = [TRUE_F * s for s in (0.97, 1.02, 1.0, 1.6, 0.99)]  # one dolly-zoom outlier
    ignored = [fix(900.0, inliers=10), fix(900.0, pnp=False), fix(900.0, source='fallback'),
               fix(None), fix(float('nan'))]
    events = []
    for obs in ignored[:2] + [fix(noisy[0])] + ignored[2:] + [fix(f) for f in noisy[1:]]:
        assert not learner.known
        events.append(learner.add(obs))
    assert events[-1] == 'learned' and events.count('learned') == 1
    assert learner.known
    assert learner.focal_ratio == pytest.approx(np.median(noisy) / W)
    assert abs(learner.focal_px(W) - TRUE_F) / TRUE_F < 0.02
    # scale-free: the same camera at half resolution
    assert learner.focal_px(W // 2) == pytest.approx(learner.focal_px(W) / 2)
    # half-resolution fixes count the same
    other = FocalLearner(fixes=3)
    for f in (TRUE_F / 2, TRUE_F / 2 * 1.01, TRUE_F / 2 * 0.99):
        other.add(fix(f, width=W // 2))
    assert other.focal_ratio == pytest.approx(TRUE_F / W)


def test_resets_when_only_a_free_focal_finds_the_pose():
    """Resets after frames in a row that a free focal length poses and the known one cannot."""
    learner = FocalLearner(fixes=3, reset_failures=3, check_every=0,
                           focal_ratio=TRUE_F / W)

    def free_only():
        return calibrated(ok=False, checked=True, check_focal_px=TRUE_F * 1.05,
                          check_inliers=120)

    assert learner.add(free_only()) == ''
    assert learner.add(free_only()) == ''
    assert learner.add(calibrated()) == ''  # a calibrated pose clears the count
    assert learner.add(free_only()) == ''
    assert learner.add(calibrated(ok=False, matched=False)) == ''  # no match: neutral
    for _ in range(5):   # neither focal length finds a pose (facing a wall): neutral
        assert learner.add(calibrated(ok=False, checked=True)) == ''
    assert learner.add(free_only()) == ''
    assert learner.known
    assert learner.add(free_only()) == 'reset'
    assert not learner.known and 'in a row' in learner.last_reset_reason
    # learning starts again from scratch
    assert [learner.add(fix(TRUE_F)) for _ in range(3)] == ['', '', 'learned']


def test_periodic_free_checks_reset_only_when_they_disagree():
    """Periodic free checks reset only when they disagree."""
    learner = FocalLearner(fixes=5, check_every=4, max_disagreement=0.1,
                           focal_ratio=TRUE_F / W)
    due = []
    for i in range(12):
        due.append(learner.check_due())
        if due[-1]:
            assert learner.add(calibrated(checked=True, check_focal_px=TRUE_F * 1.05,
                                          check_inliers=150)) == ''
        else:
            assert learner.add(calibrated()) == ''
    assert due == [False, False, False, True] * 3
    assert learner.known  # three checks 5 % off: within 10 %
    wrong = FocalLearner(fixes=5, check_every=1, max_disagreement=0.1,
                         focal_ratio=TRUE_F / W)
    events = [wrong.add(calibrated(checked=True, check_focal_px=TRUE_F * 1.3,
                                   check_inliers=150, inliers=100)) for _ in range(3)]
    assert events == ['', '', 'reset'] and not wrong.known
    # a free focal 30 % off that explains no more inliers than the known one (the
    # dolly-zoom ambiguity) is not evidence against it
    ambiguous = FocalLearner(fixes=5, check_every=1, max_disagreement=0.1,
                             focal_ratio=TRUE_F / W)
    for _ in range(6):
        assert ambiguous.add(calibrated(checked=True, check_focal_px=TRUE_F * 1.3,
                                        check_inliers=150, inliers=140)) == ''
    assert ambiguous.known
    # a check that found no pose, or too few inliers, is not evidence
    weak = FocalLearner(fixes=5, check_every=1, focal_ratio=TRUE_F / W)
    for _ in range(6):
        assert weak.add(calibrated(checked=True, check_focal_px=TRUE_F * 2,
                                   check_inliers=5)) == ''
        assert weak.add(calibrated(checked=True)) == ''
    assert weak.known


def test_bad_arguments_and_values_are_refused():
    """Bad arguments and values are refused."""
    with pytest.raises(ValueError):
        FocalLearner(fixes=0)
    with pytest.raises(ValueError):
        FocalLearner(focal_ratio=-1.0)
    with pytest.raises(ValueError):
        FocalLearner(focal_ratio=100.0)  # FOV 0.6 deg


def test_store_round_trip_keeps_other_cameras(tmp_path):
    """Store round trip keeps other cameras."""
    path = tmp_path / 'sub' / 'focals.json'
    assert load_focals(path) == {} and load_focal(path, 'cam') is None
    save_focal(path, 'backpack_camera', 0.714, fixes=10)
    save_focal(path, 'head_camera', 0.5)
    store = load_focals(path)
    assert set(store) == {'backpack_camera', 'head_camera'}
    assert store['backpack_camera']['focal_ratio'] == pytest.approx(0.714)
    assert store['backpack_camera']['fixes'] == 10
    assert store['head_camera']['fov_deg'] == pytest.approx(90.0)
    save_focal(path, 'head_camera', 0.6)
    assert load_focal(path, 'head_camera') == pytest.approx(0.6)
    assert load_focal(path, 'backpack_camera') == pytest.approx(0.714)
    assert remove_focal(path, 'head_camera') and not remove_focal(path, 'head_camera')
    assert set(load_focals(path)) == {'backpack_camera'}
    assert [p.name for p in path.parent.iterdir()] == ['focals.json']  # no temp files
    with pytest.raises(ValueError):
        save_focal(path, 'cam', float('nan'))


def test_damaged_store_warns_or_raises_and_is_never_half_written(
        tmp_path, caplog, monkeypatch):
    """Damaged store warns or raises and is never half written."""
    path = tmp_path / 'focals.json'
    path.write_text('{"cameras": {"a": {"focal_ratio": 0.7}')  # truncated
    with caplog.at_level(logging.WARNING):
        assert load_focals(path) == {}
    assert 'damaged' in caplog.text
    with pytest.raises(FocalStoreError, match='damaged'):
        load_focals(path, strict=True)
    path.write_text(json.dumps({'cameras': {'a': {'focal_ratio': 'x'}, 'b': [1],
                                            'c': {'focal_ratio': 0.7}}}))
    assert set(load_focals(path)) == {'c'}
    with pytest.raises(FocalStoreError, match="'a'"):
        load_focals(path, strict=True)
    path.write_text('[1, 2]')
    assert load_focals(path) == {}
    save_focal(path, 'a', 0.7)  # a damaged store is replaced
    assert load_focal(path, 'a') == pytest.approx(0.7)
    before = path.read_text()

    def fail(*_):
        raise OSError('disk full')
    monkeypatch.setattr(os, 'replace', fail)
    with pytest.raises(OSError):
        save_focal(path, 'b', 0.8)
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ['focals.json']


def test_a_provisional_focal_needs_two_agreeing_samples():
    """While learning, the median of the samples is provisional once two agree with it."""
    learner = FocalLearner(fixes=10, max_disagreement=0.15)
    assert learner.provisional() is None
    learner.add(fix(TRUE_F))
    assert learner.provisional() is None                     # one sample says little
    learner.add(fix(TRUE_F * 1.6))                           # a dolly-zoom estimate
    assert learner.provisional() is None                     # two that disagree: nothing
    learner.add(fix(TRUE_F * 1.02))
    assert learner.provisional() == pytest.approx(TRUE_F * 1.02 / W)
    learner.add(fix(TRUE_F * 0.4, source='fallback'))        # never a sample
    assert len(learner.samples) == 3
    learner.set_known(TRUE_F / W)
    assert learner.provisional() is None                     # known: no provisional one


def test_the_free_focal_range_narrows_to_the_provisional_focal_while_learning():
    """The localizer's free-focal PnP falls back to the provisional focal beyond 15 %."""
    from types import SimpleNamespace

    from unav_ros.localization import Localizer, LocalizerConfig
    from unav_ros.localization.focal import fov_deg_of
    cfg = LocalizerConfig(focal_learn_fixes=10)
    learner = FocalLearner(fixes=10, max_disagreement=cfg.focal_max_disagreement)
    state = SimpleNamespace(config=cfg, focal_learner=learner, _known_focal=None)
    default = (focal_from_fov(W, cfg.initial_fov_deg), (cfg.min_fov_deg, cfg.max_fov_deg))
    assert Localizer._free_focal_range(state, W) == default
    for f in (TRUE_F, TRUE_F * 1.01):
        learner.add(fix(f))
    initial, (lo, hi) = Localizer._free_focal_range(state, W)
    ratio = learner.provisional()
    assert initial == pytest.approx(ratio * W)
    assert lo < fov_deg_of(ratio) < hi
    assert fov_deg_of(ratio * 1.14) > lo and fov_deg_of(ratio * 1.16) < lo
    assert fov_deg_of(ratio * 0.86) < hi and fov_deg_of(ratio * 0.84) > hi
    p2, p3, pose, f = synthetic_view(70.0, seed=3)
    res = estimate_pose(p2, p3, (W, 360), initial, fov_range_deg=(lo, hi))
    assert res.ok and abs(res.focal_px - f) / f < 0.15
    wrong = estimate_pose(p2, p3, (W, 360), initial * 1.5, fov_range_deg=(lo * 0.6, lo * 0.7))
    assert wrong.focal_source == 'fallback' and wrong.focal_px == pytest.approx(initial * 1.5)
    state._known_focal = ratio                               # learned: calibrated PnP instead
    assert Localizer._free_focal_range(state, W) == default
    state.focal_learner = None
    assert Localizer._free_focal_range(state, W) == default


@pytest.mark.parametrize('fov_deg', [50.0, 70.0, 90.0])
def test_calibrated_pnp_keeps_the_known_focal_and_recovers_the_pose(fov_deg):
    """Calibrated PnP keeps the known focal and recovers the pose."""
    p2, p3, pose, f = synthetic_view(fov_deg, seed=int(fov_deg) + 1)
    res = estimate_pose(p2, p3, (640, 360), initial_focal_px=focal_from_fov(640, 65.0),
                        known_focal_px=f)
    assert res.ok, res.reason
    assert res.focal_source == 'known' and res.focal_px == pytest.approx(f)
    assert np.linalg.norm(res.cam_to_world[:, 3] - pose[:, 3]) < 0.05
    assert rotation_error_deg(res.cam_to_world[:, :3], pose[:, :3]) < 0.3
    assert res.num_inliers > 0.7 * 200
    free = estimate_pose(p2, p3, (640, 360), initial_focal_px=focal_from_fov(640, 65.0))
    assert free.focal_source == 'estimated' and free.focal_px != pytest.approx(f, abs=1e-6)
    # a focal 30 % off cannot explain the same points as well
    wrong = estimate_pose(p2, p3, (640, 360), focal_from_fov(640, 65.0), known_focal_px=f * 1.3)
    assert not wrong.ok or wrong.num_inliers < res.num_inliers


def _walk(site, every=30):
    with (site / 'walk' / 'walk.csv').open() as f:
        return list(csv.DictReader(f))[::every]


def test_localizer_learns_then_runs_calibrated(small_site, small_map):
    """Localizer learns then runs calibrated."""
    from unav_ros.localization import Localizer, LocalizerConfig
    rows = _walk(small_site)
    true_ratio = 0.5 / math.tan(math.radians(float(rows[0]['fov_deg'])) / 2.0)
    loc = Localizer.from_map_dir(small_map, LocalizerConfig(focal_learn_fixes=2,
                                                            pnp_min_inliers=20,
                                                            pnp_weak_min_inliers=15))
    assert loc.known_focal is None and loc.focal_learner is not None
    events, results = [], []
    for row in rows:
        res = loc.localize(small_site / 'walk' / row['image'])
        events.append(res.focal_event)
        results.append(res)
        if res.focal_event == 'learned':
            break
    assert 'learned' in events, [(r.ok, r.num_inliers, r.focal_source) for r in results]
    assert all(r.focal_source != 'known' for r in results)
    assert abs(loc.known_focal - true_ratio) / true_ratio < 0.1
    loc.known_focal = true_ratio  # e.g. loaded from the store
    res = loc.localize(small_site / 'walk' / rows[0]['image'])
    assert res.ok and res.focal_source == 'known' and res.image_size == (640, 360)
    assert res.focal_px == pytest.approx(true_ratio * 640)
    err = math.hypot(res.x_m - float(rows[0]['x_m']), res.y_m - float(rows[0]['y_m']))
    assert err < 0.5
    assert res.to_json()['focal_source'] == 'known'
    with pytest.raises(ValueError):
        loc.known_focal = 0.0
    loc.known_focal = None
    assert loc.localize(small_site / 'walk' / rows[0]['image']).focal_source != 'known'
