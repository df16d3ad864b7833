"""The traveller's grammar covers every sentence navigation/wording.py can produce."""

import inspect

import pytest

from unav_ros.navigation import wording
from unav_ros.navigation.wording import FEET_PER_METER
from unav_ros.trials.grammar import hour_to_deg, parse, SHORT_TURN_DEG, UnknownSentence

HOURS = range(1, 13)
DISTANCES_M = (0.1, 0.3048, 0.9, 4.2, 15.24, 33.0, 61.0, 150.0)
NAMES = ('Room 101', 'Elevator', "Men's Restroom", 'Room 2.14, East Wing')
UNITS = ('feet', 'meters')


def _spoken_m(distance_m: float, units: str) -> float:
    """Return the distance as the sentence says it, in metres."""
    n = float(wording.spoken_distance(distance_m, units).split()[0])
    return n if units == 'meters' else n / FEET_PER_METER


def _steps():
    for hour in HOURS:
        for d in DISTANCES_M:
            for units in UNITS:
                yield hour, d, units, wording.turn_then_walk(hour, d, units)


def _all_sentences():
    """Every sentence kind of wording.py, with the function that made it."""
    for hour, d, units, step in _steps():
        yield 'turn_then_walk', step
        yield 'look_ahead', wording.look_ahead(d, hour, units)
        yield 'off_route', wording.off_route(step)
        yield 'wrong_way', wording.wrong_way(step)
        for name in NAMES:
            yield 'route_start', wording.route_start(name, d * 3, step, units)
    for name in NAMES:
        yield 'arrived', wording.arrived(name)
        for hour in HOURS:
            yield 'arrived', wording.arrived(name, hour)
        yield 'waiting_for_position', wording.waiting_for_position(name)
        yield 'unknown_destination', wording.unknown_destination(name)
        yield 'unknown_destination', wording.unknown_destination(name, ['Room 1'])
        yield 'unknown_destination', wording.unknown_destination(name, list(NAMES[:3]))
        yield 'unreachable', wording.unreachable(name)
    yield 'localization_lost', wording.localization_lost()
    yield 'camera_stopped', wording.camera_stopped()
    yield 'no_route', wording.no_route()
    yield 'navigation_stopped', wording.navigation_stopped()


# Helpers of wording.py that make parts of sentences, not sentences the planner speaks.
PARTS = {'check_units', 'urgent', 'spoken_distance', 'turn', 'short_turn'}


def test_every_sentence_function_of_wording_is_enumerated():
    public = {name for name, f in inspect.getmembers(wording, inspect.isfunction)
              if not name.startswith('_') and f.__module__ == wording.__name__}
    covered = {kind for kind, _ in _all_sentences()}
    assert public - PARTS == covered, 'a new wording function needs a grammar rule and a test'


def test_every_sentence_parses():
    count = 0
    for _, text in _all_sentences():
        heard = parse(text)
        assert heard.text == text
        assert parse(wording.urgent(text)).kind == heard.kind   # the '!' marker is harmless
        count += 1
    assert count > 1000


@pytest.mark.parametrize('units', UNITS)
def test_steps_carry_the_spoken_turn_and_distance(units):
    for hour, d, u, text in _steps():
        if u != units:
            continue
        heard = parse(text)
        assert heard.kind == ('walk' if hour == 12 else 'turn_walk')
        assert heard.turn_deg == pytest.approx(hour_to_deg(hour))
        assert heard.hour == hour
        assert heard.walk_m == pytest.approx(_spoken_m(d, units))
        for wrapped in (wording.off_route(text), wording.wrong_way(text),
                        wording.route_start('Room 101', 12.0, text, units)):
            inner = parse(wrapped)
            assert inner.has_step and inner.turn_deg == heard.turn_deg
            assert inner.walk_m == pytest.approx(heard.walk_m)


def test_look_ahead_arrival_and_status_sentences():
    for hour in HOURS:
        heard = parse(wording.look_ahead(4.0, hour))
        assert heard.kind == 'look_ahead' and not heard.has_step
        assert heard.ahead_m == pytest.approx(_spoken_m(4.0, 'feet'))
        assert heard.turn_deg == SHORT_TURN_DEG[wording.short_turn(hour)]
        assert abs(heard.turn_deg - hour_to_deg(hour)) <= 60.0
        arrived = parse(wording.arrived("Men's Restroom", hour))
        assert arrived.kind == 'arrived' and arrived.hour == hour
        assert arrived.name == "Men's Restroom"
    assert parse(wording.arrived('Room 2.14, East Wing')).name == 'Room 2.14, East Wing'
    assert parse(wording.localization_lost()).kind == 'lost'
    assert parse(wording.camera_stopped()).kind == 'camera'
    assert parse(wording.waiting_for_position('Elevator')).kind == 'waiting'
    assert parse(wording.unknown_destination('Lobby', ['Lab', 'Lift'])).kind == 'unknown'
    assert parse(wording.unreachable('Elevator')).kind == 'unreachable'
    assert parse(wording.no_route()).kind == 'no_route'
    assert parse(wording.navigation_stopped()).kind == 'stopped'


@pytest.mark.parametrize('text', [
    "Turn left to 3 o'clock, then walk 10 feet",      # words contradict the hour
    "Slight right to 2 o'clock, then walk 10 feet",
    'Walk straight ahead ten feet',
    'Route to Room 101, 20 feet. I cannot see where you are. Please turn slowly.',
    'Take the stairs',
    '',
])
def test_unknown_sentences_fail_loudly(text):
    with pytest.raises(UnknownSentence):
        parse(text)
