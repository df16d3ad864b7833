"""The tracker on crafted fix sequences: outliers, walls, gaps, kidnapping, look-alikes."""

import math

import numpy as np
import pytest

from unav_ros.tracking import Fix, Tracker, TrackerConfig, Walls

SIGMA = 0.1


def fix(t, x, y, yaw=0.0, sigma=SIGMA):
    return Fix(t, x, y, yaw, np.eye(2) * sigma ** 2, math.radians(3.0))


def walk(tracker, xs, y=0.0, t0=0.0, dt=0.5, seed=0, noise=0.05):
    """Feed fixes along a straight walk in +x; return the tracked poses."""
    rng = np.random.default_rng(seed)
    out = []
    for k, x in enumerate(xs):
        out.append(tracker.update(fix(t0 + k * dt, x + rng.normal(0, noise),
                                      y + rng.normal(0, noise))))
    return out


def test_a_single_outlier_does_not_move_the_track():
    t = Tracker()
    poses = walk(t, [0.5 * k for k in range(10)])
    assert poses[0].believed is False and poses[0].state == 'tentative'
    assert all(p.believed for p in poses[1:])
    wrong = t.update(fix(5.0, 5.0 + 10.0, 6.0))       # 11.7 m off, at 0.5 m/s walking
    assert wrong.event == 'outlier' and wrong.believed and wrong.mahalanobis2 > 100
    assert math.hypot(wrong.x_m - 5.0, wrong.y_m) < 0.5
    after = walk(t, [5.5, 6.0, 6.5], t0=5.5)
    assert all(p.event == 'fix' for p in after)
    assert math.hypot(after[-1].x_m - 6.5, after[-1].y_m) < 0.3
    assert t.counts['outliers'] == 1 and t.counts['relocalized'] == 0


def test_a_fix_beyond_a_wall_does_not_pull_the_track_through_it():
    """A look-alike fix 1.5 m away in the next room, precise enough to pass the gate."""
    def final_y(walls):
        t = Tracker(TrackerConfig(seed=3), walls)
        for k in range(6):
            t.update(fix(0.5 * k, 0.0, 0.0))
        pose = None
        for k in range(3):
            pose = t.update(fix(3.0 + 0.5 * k, 0.0, 1.5, sigma=0.8))
        return pose

    wall = Walls(np.array([[[-20.0, 1.0], [20.0, 1.0]]]))
    walled, open_floor = final_y(wall), final_y(None)
    assert walled.event == 'fix' and open_floor.event == 'fix'   # both took the fixes
    assert walled.y_m < 1.0, walled                  # the track stayed in its corridor
    assert open_floor.y_m > walled.y_m + 0.2, (open_floor, walled)


def test_a_gap_grows_the_uncertainty_then_a_far_fix_is_taken():
    t = Tracker()
    walk(t, [0.5 * k for k in range(6)])             # 1 m/s along x until t = 2.5 s
    sigma_before = t.predict(2.5).sigma_m
    later = t.predict(5.5)
    assert later is not None and later.sigma_m > 3 * sigma_before
    back = t.update(fix(6.0, 6.0, 0.0))              # walked on 3.5 m during the gap
    assert back.event == 'fix' and back.believed
    assert math.hypot(back.x_m - 6.0, back.y_m) < 0.5


def test_a_track_without_fixes_is_dropped_after_lost_after_s():
    t = Tracker(TrackerConfig(lost_after_s=4.0))
    walk(t, [0.0, 0.0, 0.0])
    assert t.predict(4.5) is not None
    assert t.predict(6.0) is None and t.state == 'none'
    assert t.counts['dropped'] == 1
    restart = t.update(fix(6.5, 3.0, 0.0))
    assert restart.event == 'start' and not restart.believed


def test_a_kidnapped_traveller_is_relocalized_by_agreeing_fixes():
    cfg = TrackerConfig()
    t = Tracker(cfg)
    walk(t, [0.5 * k for k in range(10)])            # to (4.5, 0) at t = 4.5 s
    poses = walk(t, [15.0 + 0.5 * k for k in range(9)], y=10.0, t0=5.0, seed=1)
    events = [p.event for p in poses]
    # relocalize_fixes agreeing outliers that span relocalize_min_s: at 2 Hz, the 5th
    n = max(cfg.relocalize_fixes, int(round(cfg.relocalize_min_s / 0.5)) + 1)
    assert n == 5
    assert events[:n - 1] == ['outlier'] * (n - 1)
    assert events[n - 1] == 'relocalized'
    assert all(e == 'fix' for e in events[n:])
    assert all(p.believed for p in poses)
    last = poses[-1]
    assert math.hypot(last.x_m - 19.0, last.y_m - 10.0) < 0.3
    # time from the jump to the first pose at the new place
    first_there = next(p for p in poses if math.hypot(p.x_m - 15, p.y_m - 10) < 3)
    assert first_there.stamp_s - 5.0 <= cfg.relocalize_min_s + 1e-9


def test_outliers_scattered_over_look_alike_places_do_not_relocalize():
    """Precise wrong fixes alternating between places 4 m apart: no walk joins them."""
    t = Tracker()
    walk(t, [0.0] * 8)                                   # standing at the origin
    places = [(12.0, 3.0), (16.0, 3.0)]
    events = [t.update(fix(4.0 + 0.5 * k, *places[k % 2])).event for k in range(10)]
    assert 'relocalized' not in events and t.counts['relocalized'] == 0, events
    assert events[:4] == ['outlier'] * 4


@pytest.mark.parametrize('after_s, moves', [(0.5, False), (3.0, True)])
def test_a_precise_fix_moves_the_track_no_further_than_a_walk(after_s, moves):
    """
    A precise fix 3 m from a standing traveller, taken even by a wide gate.

    Half a second later no one has walked there (2 m/s plus a fix sigma: 1.2 m) and
    no particle is near it: an unexplained fix, an outlier; the track stays. Three
    seconds later someone could have: the track follows.
    """
    for seed in (0, 1, 2):
        t = Tracker(TrackerConfig(gate_chi2=1000.0, seed=seed))
        walk(t, [0.0] * 8, noise=0.02)                   # standing at the origin until 3.5 s
        pose = t.update(fix(3.5 + after_s, 3.0, 0.0, sigma=0.05))
        assert pose.event == ('fix' if moves else 'outlier')
        assert t.counts['unexplained'] == int(not moves)
        if moves:
            assert pose.x_m > 2.0, (seed, pose)
        else:
            assert math.hypot(pose.x_m, pose.y_m) < 0.5, (seed, pose)


def test_fixes_no_particle_explains_are_outliers_until_the_track_reaches_them():
    """
    Precise fixes 3 m from every particle, each passed by the (wide) gate.

    Weighing at the likelihood floor and injecting within walking reach move nothing,
    so before they were taken and the track stayed where no fix put it for as long
    as they came (a hard-building walk: 6 s, the track 4-5 m off). As outliers the
    track keeps predicting, its cloud grows until it reaches them, and they are taken.
    """
    for seed in (0, 1, 2):
        t = Tracker(TrackerConfig(gate_chi2=1000.0, seed=seed))
        walk(t, [0.0] * 8, noise=0.02)                   # standing at the origin until 3.5 s
        poses = [t.update(fix(4.0 + 0.5 * k, 3.0, 0.0, sigma=0.05)) for k in range(6)]
        events = [p.event for p in poses]
        assert events[0] == 'outlier' and t.counts['unexplained'] >= 1, (seed, events)
        assert math.hypot(poses[-1].x_m - 3.0, poses[-1].y_m) < 0.3, (seed, events, poses[-1])


def test_fixes_alternating_between_look_alike_places_are_never_believed():
    t = Tracker()
    for k in range(8):
        x, y = (0.0, 0.0) if k % 2 == 0 else (20.0, 0.0)
        pose = t.update(fix(0.5 * k, x, y))
        assert not pose.believed, (k, pose)
    confirmed = [t.update(fix(4.0 + 0.5 * k, 0.1, 0.0)) for k in range(2)]
    assert [p.believed for p in confirmed] == [False, True]
    assert math.hypot(confirmed[-1].x_m, confirmed[-1].y_m) < 0.3


def test_a_stopped_traveller_stays_put_and_stands_still():
    """Noisy fixes of a traveller standing still: no drift, the walking speed goes to ~0."""
    for seed in (7, 8, 9):
        t = Tracker(TrackerConfig(seed=seed))
        rng = np.random.default_rng(seed)
        raw, tracked, speeds = [], [], []
        for k in range(40):
            z = rng.normal(0.0, 0.15, 2)
            raw.append(z)
            pose = t.update(fix(0.5 * k, *z, sigma=0.15))
            tracked.append((pose.x_m, pose.y_m))
            speeds.append(float(np.linalg.norm(pose.velocity)))
        raw, tracked = np.array(raw[5:]), np.array(tracked[5:])
        assert np.linalg.norm(tracked.mean(axis=0)) < 0.1
        assert np.linalg.norm(tracked, axis=1).mean() <= np.linalg.norm(raw, axis=1).mean()
        assert np.median(speeds[5:]) < 0.3, speeds


def test_the_heading_follows_a_turn():
    t = Tracker()
    for k in range(12):
        yaw = 0.0 if k < 6 else math.pi / 2              # a 90 deg turn at 3 s
        pose = t.update(fix(0.5 * k, 0.0, 0.0, yaw=yaw))
    assert abs(pose.yaw - math.pi / 2) < math.radians(3.0)


def test_a_clock_going_back_resets_the_track():
    t = Tracker()
    walk(t, [0.0, 0.5, 1.0], t0=10.0)
    pose = t.update(fix(2.0, 1.0, 0.0))
    assert pose.event == 'start' and t.counts['dropped'] == 1


@pytest.mark.parametrize('bad', [{'particles': 3}, {'max_speed_mps': 0.0},
                                 {'gate_chi2': float('nan')}, {'confirm_fixes': 0},
                                 {'relocalize_fixes': 0}, {'lost_after_s': -1.0},
                                 {'relocalize_min_s': -1.0},
                                 {'likelihood_floor_chi2': 0.0}])
def test_bad_options_are_named(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        Tracker(TrackerConfig(**bad))


def test_reconfigure_takes_new_thresholds_but_not_a_new_particle_count():
    """A shorter lost_after_s drops a running track sooner; particles and seed need a restart."""
    t = Tracker(TrackerConfig(lost_after_s=6.0))
    walk(t, [0.0, 0.0, 0.0])
    t.reconfigure(TrackerConfig(lost_after_s=2.0))
    assert t.predict(4.0) is None and t.counts['dropped'] == 1
    for bad, match in (({'particles': 100}, 'particles needs a restart'),
                       ({'seed': 1}, 'seed needs a restart'),
                       ({'gate_chi2': -1.0}, 'gate_chi2 must be')):
        with pytest.raises(ValueError, match=match):
            t.reconfigure(TrackerConfig(lost_after_s=2.0, **bad))
    assert t.config.lost_after_s == 2.0 and t.config.particles == 500


def strong_walk(tracker, xs, y=0.0, t0=0.0, inliers=500):
    """Like :func:`walk`, with PnP fixes on ``inliers`` inliers."""
    out = []
    for k, x in enumerate(xs):
        f = fix(t0 + 0.5 * k, x, y)
        f.inliers = inliers
        out.append(tracker.update(f))
    return out


def test_weak_agreeing_outliers_do_not_relocalize_strong_ones_do():
    # a traveller stopped nose to a wall: the same wrong place, 8 m away, on few inliers
    t = Tracker()
    strong_walk(t, [0.5 * k for k in range(12)] + [5.5] * 6)   # walks, then stands
    wrong = []
    for k in range(8):   # 4 s of agreeing weak outliers (40 inliers against a median 500)
        f = fix(9.0 + 0.5 * k, 5.5 + 8.0, 0.0)
        f.inliers = 40
        wrong.append(t.update(f))
    # the track waits where the traveller stopped (the cloud grows: no fix is accepted)
    assert all(p.event == 'outlier' for p in wrong[:6]), [p.event for p in wrong]
    assert max(abs(p.x_m - 5.5) for p in wrong) < 1.5, [p.x_m for p in wrong]
    assert t.counts['weak_outliers'] >= 6 and t.counts['relocalized'] == 0
    # the same jump on strong fixes (a kidnapping): the track is there within 2.5 s
    jump = strong_walk(t, [20.0 + 0.5 * k for k in range(6)], t0=13.0)
    assert jump[-1].believed and math.hypot(jump[-1].x_m - 22.5, jump[-1].y_m) < 0.5


def test_a_weak_fix_is_used_only_close_to_the_track_and_never_confirms_one():
    t = Tracker()
    strong_walk(t, [0.0] * 10)   # standing at the origin
    f = fix(5.0, 1.7, 0.0)       # 1.7 m off: inside the gate, outside the weak gate
    f.inliers = 40
    weak = t.update(f)
    strong = Tracker()
    strong_walk(strong, [0.0] * 10)
    g = fix(5.0, 1.7, 0.0)
    g.inliers = 500
    pulled = strong.update(g)
    assert TrackerConfig().weak_gate_chi2 < weak.mahalanobis2 < TrackerConfig().gate_chi2
    assert weak.event == 'outlier' and abs(weak.x_m) < 0.2, weak
    assert pulled.event == 'fix' and pulled.x_m > 0.5, pulled
    # after a drop, weak fixes alone never make a believed track
    t.reset()
    for k in range(6):
        f = fix(20.0 + 0.5 * k, 3.0, 0.0)
        f.inliers = 40
        assert not t.update(f).believed
    assert strong_walk(t, [3.0, 3.0], t0=23.0)[-1].believed
