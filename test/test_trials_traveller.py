"""The simulated traveller on a crafted L-shaped corridor: turns, walks, walls, mistakes."""

import numpy as np
import pytest

from unav_ros.navigation import wording
from unav_ros.trials.grammar import parse
from unav_ros.trials.traveller import (Deviation, DONE, Traveller, TravellerConfig, TURN_SLOWLY,
                                       WAIT)

# A corridor 2 m wide from x=0 to x=10 along y in [0, 2], and a branch going north
# between x=8 and x=10 up to y=10 (map metres, y north).
WALLS = np.array([
    [[0, 0], [10, 0]], [[10, 0], [10, 10]], [[0, 2], [8, 2]], [[8, 2], [8, 10]],
    [[0, 0], [0, 2]], [[8, 10], [10, 10]],
], dtype=float)
EXACT = TravellerConfig(over_rotation_deg=0.0, slight_over_rotation_deg=0.0,
                        turn_spread_deg=0.0, drift_deg_per_sqrt_m=0.0, distance_spread=0.0)


def _walk(traveller: Traveller, seconds: float, t0: float = 0.0) -> float:
    t = t0
    for _ in range(int(round(seconds / 0.05))):
        traveller.step(0.05, t)
        t += 0.05
    return t


def _say(traveller: Traveller, text: str, t: float) -> None:
    traveller.hear(parse(text), t)


def test_turn_walk_arrive_script_gives_the_expected_true_path():
    tr = Traveller(WALLS, 1.0, 1.0, 0.0, EXACT)
    _say(tr, wording.turn_then_walk(12, 26 * 0.3048), 0.0)     # 'Walk straight ahead 26 feet'
    t = _walk(tr, 10.0)
    assert (tr.x_m, tr.y_m) == pytest.approx((1.0 + 26 * 0.3048, 1.0), abs=1e-6)
    assert tr.mode == WAIT
    _say(tr, wording.turn_then_walk(9, 20 * 0.3048), t)        # 'Turn left to 9 o'clock, ...'
    t = _walk(tr, 10.0, t)
    assert tr.heading_deg == pytest.approx(270.0)              # north on the floor plan
    assert (tr.x_m, tr.y_m) == pytest.approx((1.0 + 26 * 0.3048, 1.0 + 20 * 0.3048), abs=1e-6)
    assert tr.walked_m == pytest.approx(46 * 0.3048, abs=1e-6)
    _say(tr, wording.arrived('Lab', 3), t)
    assert tr.mode == DONE and not tr.failed and tr.collisions == []


def test_over_rotation_and_shorelining_along_the_corridor_wall():
    config = TravellerConfig(over_rotation_deg=17.0, turn_spread_deg=0.0,
                             drift_deg_per_sqrt_m=0.0, distance_spread=0.0)
    tr = Traveller(WALLS, 9.0, 1.0, 0.0, config)
    _say(tr, wording.turn_then_walk(9, 20 * 0.3048), 0.0)
    _walk(tr, 12.0)
    assert tr.collisions == []
    assert tr.x_m == pytest.approx(8.0 + config.radius_m, abs=0.02)   # trailing the wall
    assert 5.0 < tr.y_m < 7.5 and tr.walked_m == pytest.approx(20 * 0.3048, abs=0.05)
    assert tr.wall_clearance_m() >= config.radius_m - 1e-6


def test_walking_into_a_wall_stops_and_counts_a_collision():
    tr = Traveller(WALLS, 1.0, 1.0, 0.0, EXACT)
    _say(tr, wording.turn_then_walk(12, 15.0), 0.0)
    _walk(tr, 20.0)
    assert len(tr.collisions) == 1 and not tr.collisions[0].deviating
    assert tr.collisions[0].during.startswith('Walk straight ahead')
    assert tr.x_m == pytest.approx(10.0 - EXACT.radius_m, abs=0.06)
    assert tr.mode == WAIT
    hit = tr.collisions[0].t_s
    assert hit == pytest.approx(8.75, abs=0.06)
    assert not tr.wants_to_ask(hit + EXACT.ask_after_s - 0.5)
    assert tr.wants_to_ask(hit + EXACT.ask_after_s + 0.1)    # then asks what is next
    assert not tr.wants_to_ask(hit + EXACT.ask_after_s + 0.2)


def test_scripted_wrong_turn_and_walk_past():
    wrong = Traveller(WALLS, 9.0, 1.0, 0.0, EXACT, deviation=Deviation('wrong_turn', 0))
    _say(wrong, wording.turn_then_walk(9, 5.0), 3.0)
    _walk(wrong, 5.0, 3.0)
    assert wrong.heading_deg == pytest.approx(90.0)   # right (south) instead of left
    assert wrong.deviation.started_s == 3.0
    assert len(wrong.collisions) == 1 and wrong.collisions[0].deviating
    past = Traveller(WALLS, 5.0, 1.0, 0.0, EXACT, deviation=Deviation('walk_past', 0))
    _say(past, wording.turn_then_walk(9, 5.0), 0.0)
    _walk(past, 4.0)
    assert past.heading_deg == pytest.approx(0.0) and past.x_m > 8.5   # kept going east
    _say(past, wording.turn_then_walk(9, 5.0), 4.0)                   # the next turn: obeyed
    _walk(past, 9.0, 4.0)
    assert past.heading_deg == pytest.approx(270.0) and past.y_m > 5.0


def test_look_ahead_lost_waiting_and_failing_sentences():
    tr = Traveller(WALLS, 1.0, 1.0, 0.0, EXACT)
    _say(tr, wording.look_ahead(10 * 0.3048, 9), 0.0)    # 'In 10 feet, turn left'
    _walk(tr, 8.0)
    assert tr.x_m == pytest.approx(1.0 + 10 * 0.3048, abs=1e-6)
    assert tr.heading_deg == pytest.approx(270.0) and tr.mode == WAIT
    _say(tr, wording.localization_lost(), 8.0)
    assert tr.mode == TURN_SLOWLY
    h = tr.heading_deg
    _walk(tr, 1.0, 8.0)
    assert (tr.heading_deg - h) % 360 == pytest.approx(EXACT.slow_turn_dps, abs=1e-6)
    tr.notice_speech(9.0)                                # a sentence starts: stops to listen
    h = tr.heading_deg
    _walk(tr, 1.0, 9.0)
    assert tr.heading_deg == h and tr.mode == WAIT
    _say(tr, wording.waiting_for_position('Lab'), 9.0)
    assert tr.mode == WAIT
    x = tr.x_m
    _walk(tr, 2.0, 9.0)
    assert tr.x_m == x
    _say(tr, wording.unreachable('Lab'), 11.0)
    assert tr.mode == DONE and tr.failed


def test_a_look_ahead_heard_while_walking_ends_the_walk_where_it_says():
    tr = Traveller(WALLS, 1.0, 1.0, 0.0, EXACT)
    _say(tr, wording.turn_then_walk(12, 26 * 0.3048), 0.0)    # 'Walk straight ahead 26 feet'
    t = _walk(tr, 2.0)                                         # 2 m on, 5.9 m still to walk
    x = tr.x_m
    _say(tr, wording.look_ahead(10 * 0.3048, 9), t)           # 'In 10 feet, turn left'
    _walk(tr, 8.0, t)
    # the newest sentence wins: 10 feet from where it was heard, then the turn, not the
    # rest of the 26 feet first
    assert tr.x_m == pytest.approx(x + 10 * 0.3048, abs=1e-6)
    assert tr.heading_deg == pytest.approx(270.0) and tr.mode == WAIT


def test_config_is_checked():
    with pytest.raises(ValueError, match='pace_mps'):
        Traveller(WALLS, 1.0, 1.0, 0.0, TravellerConfig(pace_mps=0.0))
    with pytest.raises(ValueError, match='deviation'):
        Deviation('jump')


def test_a_collision_is_blamed_on_the_prompt_only_if_the_exact_step_collides():
    tr = Traveller(WALLS, 1.0, 1.0, 0.0, EXACT)
    _say(tr, wording.turn_then_walk(12, 15.0), 0.0)           # into the end wall
    _walk(tr, 20.0)
    assert [c.caused_by_prompt for c in tr.collisions] == [True]
    clumsy = TravellerConfig(over_rotation_deg=135.0, turn_spread_deg=0.0, shoreline_deg=30.0,
                             drift_deg_per_sqrt_m=0.0, distance_spread=0.0)
    tr = Traveller(WALLS, 9.0, 1.0, 0.0, clumsy)
    _say(tr, wording.turn_then_walk(9, 10 * 0.3048), 0.0)     # up the branch, if done right
    _walk(tr, 10.0)
    assert len(tr.collisions) == 1 and not tr.collisions[0].caused_by_prompt
