"""
Every sentence the navigation speaks, in one place so it can be translated.

Directions are clock positions relative to the traveller's heading (12 o'clock
straight ahead, 3 o'clock to the right); distances are spoken in feet by
default or in meters. Urgent prompts (route start, re-plan, arrival, lost
localization) carry :data:`URGENT_PREFIX`, which the speech node strips: they go
ahead of queued navigation prompts and a newer prompt never replaces them
(:mod:`unav_ros.speech.prompt_queue`).
"""

from typing import Optional, Sequence

URGENT_PREFIX = '!'
UNITS = ('feet', 'meters')
FEET_PER_METER = 1.0 / 0.3048


def check_units(units: str) -> str:
    """Return ``units`` if it is 'feet' or 'meters'; raise ValueError otherwise."""
    if units not in UNITS:
        raise ValueError(f'units must be one of {UNITS}, got {units!r}')
    return units


def urgent(text: str) -> str:
    """Mark a sentence as urgent for the speech node."""
    return URGENT_PREFIX + text


def spoken_distance(distance_m: float, units: str = 'feet') -> str:
    """
    Say a distance, rounded the way a person would say it.

    Feet: to the foot below 50 ft, to 5 ft below 200 ft, else to 10 ft.
    Meters: to the meter below 50 m, else to 5 m. Never less than one unit.
    """
    check_units(units)
    if units == 'feet':
        value = distance_m * FEET_PER_METER
        step = 1 if value < 49.5 else 5 if value < 197.5 else 10
        n = max(1, int(round(value / step)) * step)
        return f'{n} foot' if n == 1 else f'{n} feet'
    step = 1 if distance_m < 49.5 else 5
    n = max(1, int(round(distance_m / step)) * step)
    return f'{n} meter' if n == 1 else f'{n} meters'


def _oclock(hour: int) -> str:
    return f"{hour} o'clock"


def _turn_kind(hour: int) -> str:
    """Return 'straight', 'around', or '<slight|turn|sharp> <left|right>' for a clock hour."""
    if hour == 12:
        return 'straight'
    if hour == 6:
        return 'around'
    side = 'right' if hour < 6 else 'left'
    size = 'slight' if hour in (1, 11) else 'sharp' if hour in (5, 7) else 'turn'
    return f'{size} {side}'


def turn(hour: int) -> str:
    """Say the turn towards a clock position ('Turn right to 2 o'clock', 'Turn around')."""
    kind = _turn_kind(hour)
    if kind == 'straight':
        return "Go straight ahead at 12 o'clock"
    if kind == 'around':
        return 'Turn around'
    return f'{kind.capitalize()} to {_oclock(hour)}'


def turn_then_walk(hour: int, distance_m: float, units: str = 'feet') -> str:
    """Say a turn and the walk after it ('Turn right to 2 o'clock, then walk 24 feet')."""
    if hour == 12:
        return f'Walk straight ahead {spoken_distance(distance_m, units)}'
    return f'{turn(hour)}, then walk {spoken_distance(distance_m, units)}'


def short_turn(hour: int) -> str:
    """Say a turn in a few words, for look-ahead ('turn left', 'slight right')."""
    kind = _turn_kind(hour)
    return {'straight': 'continue straight', 'around': 'turn around'}.get(kind, kind)


def look_ahead(distance_m: float, hour: int, units: str = 'feet') -> str:
    """Warn of a turn coming up ('In 10 feet, turn left')."""
    return f'In {spoken_distance(distance_m, units)}, {short_turn(hour)}'


def arrived(name: str, hour: Optional[int] = None) -> str:
    """Announce arrival, with the destination's side and clock position when known."""
    if hour is None:
        return f'You have arrived at {name}'
    if hour == 12:
        where = 'straight ahead'
    elif hour == 6:
        where = 'behind you'
    else:
        where = 'on your right' if hour < 6 else 'on your left'
    return f'You have arrived at {name}, {where} at {_oclock(hour)}'


def route_start(name: str, distance_m: float, first_step: str, units: str = 'feet') -> str:
    """Start a route: its destination, its length and the first step."""
    return f'Route to {name}, {spoken_distance(distance_m, units)}. {first_step}'


def off_route(first_step: str) -> str:
    """Say that the traveller left the route, with the first step of the new route."""
    return f'You are off the route. New route: {first_step}'


def wrong_way(first_step: str) -> str:
    """Say that the traveller is walking away from the destination, with the new first step."""
    return f'You are going the wrong way. {first_step}'


def waiting_for_position(name: str) -> str:
    """Say that a route was asked for but the traveller's position is not known yet."""
    return f'Going to {name}. Waiting to see where you are'


def localization_lost() -> str:
    """Ask the traveller to help the camera after repeated localization failures."""
    return 'I cannot see where you are. Please turn slowly.'


def camera_stopped() -> str:
    """Say that no camera images arrive (unplugged, covered or broken camera)."""
    return 'The camera has stopped. Please stop walking and check the camera.'


def unknown_destination(name: str, suggestions: Sequence[str] = ()) -> str:
    """Say that a destination name is unknown, offering close matches."""
    if not suggestions:
        return f'I do not know {name}'
    return f'I do not know {name}. Did you mean {_or_list(suggestions)}?'


def unreachable(name: str) -> str:
    """Say that no route leads to a destination from here."""
    return f'I cannot find a route to {name} from here'


def no_route() -> str:
    """Say that there is no route to describe."""
    return 'There is no route. Choose a destination first'


def navigation_stopped() -> str:
    """Confirm that navigation was cancelled."""
    return 'Navigation stopped'


def _or_list(items: Sequence[str]) -> str:
    items = list(items)
    return items[0] if len(items) == 1 else ', '.join(items[:-1]) + ' or ' + items[-1]
