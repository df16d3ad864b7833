"""
What the simulated traveller understands: every sentence of :mod:`unav_ros.navigation.wording`.

:func:`parse` turns one spoken sentence into a :class:`Heard`: its kind and the
actions a person would take. A sentence no rule matches raises
:class:`UnknownSentence`: the traveller never silently ignores what it hears.

Kinds and what the traveller does when the utterance ends:

==============  ===================================================  =====================
kind            sentence (``wording`` function)                      action
==============  ===================================================  =====================
``walk``        Walk straight ahead N feet (turn_then_walk, 12)      walk N
``turn_walk``   Turn left to 9 o'clock, then walk N feet; Turn       turn, then walk N
                around, then walk N feet (turn_then_walk)
``look_ahead``  In N feet, turn left (look_ahead)                    keep walking >= N,
                                                                     then turn and wait
``route_start`` Route to X, N feet. <step> (route_start)             the step
``off_route``   You are off the route. New route: <step>             the step
``wrong_way``   You are going the wrong way. <step>                  the step
``arrived``     You have arrived at X[, on your left at 9 o'clock]   stop (trial ends)
``waiting``     Going to X. Waiting to see where you are             stand still
``lost``        I cannot see where you are. Please turn slowly.      stop, turn slowly
``camera``      The camera has stopped. Please stop walking ...      stop
``unknown``     I do not know X[. Did you mean ...?]                 stop (trial fails)
``unreachable`` I cannot find a route to X from here                 stop (trial fails)
``no_route``    There is no route. Choose a destination first        stop (trial fails)
``stopped``     Navigation stopped                                   stop (trial fails)
==============  ===================================================  =====================
"""

from dataclasses import dataclass
import re
from typing import Optional

from unav_ros.navigation.wording import FEET_PER_METER

#: Turn angle (deg, clockwise) of the short turns of a look-ahead ('slight right' ...).
SHORT_TURN_DEG = {'continue straight': 0.0, 'slight right': 30.0, 'turn right': 90.0,
                  'sharp right': 150.0, 'turn around': 180.0, 'slight left': -30.0,
                  'turn left': -90.0, 'sharp left': -150.0}
#: Kinds after which the traveller gives up: guidance cannot take it anywhere.
FAILING_KINDS = ('unknown', 'unreachable', 'no_route', 'stopped')
#: Kinds whose sentence ends with a turn-and-walk step.
STEP_KINDS = ('walk', 'turn_walk', 'route_start', 'off_route', 'wrong_way')
REPLAN_KINDS = ('off_route', 'wrong_way')

_DISTANCE = r'(?P<n>\d+) (?P<unit>foot|feet|meter|meters)'
_TURN = r'(?P<size>Slight|Turn|Sharp) (?P<side>left|right) to (?P<hour>\d{1,2}) o\'clock'
_RULES = [
    ('walk', re.compile(rf'^Walk straight ahead {_DISTANCE}$')),
    ('turn_walk', re.compile(rf'^(?:{_TURN}|(?P<around>Turn around)), then walk {_DISTANCE}$')),
    ('look_ahead', re.compile(rf'^In {_DISTANCE}, (?P<short>{"|".join(SHORT_TURN_DEG)})$')),
    ('route_start', re.compile(rf'^Route to (?P<name>.+), {_DISTANCE}\. (?P<step>.+)$')),
    ('off_route', re.compile(r'^You are off the route\. New route: (?P<step>.+)$')),
    ('wrong_way', re.compile(r'^You are going the wrong way\. (?P<step>.+)$')),
    ('arrived', re.compile(r'^You have arrived at (?P<name>.+?)'
                           r'(?:, (?:straight ahead|behind you|on your (?:left|right)) at '
                           r'(?P<hour>\d{1,2}) o\'clock)?$')),
    ('waiting', re.compile(r'^Going to (?P<name>.+)\. Waiting to see where you are$')),
    ('lost', re.compile(r'^I cannot see where you are\. Please turn slowly\.$')),
    ('camera', re.compile(r'^The camera has stopped\. Please stop walking and check the '
                          r'camera\.$')),
    ('unknown', re.compile(r'^I do not know (?P<name>.+?)(?:\. Did you mean .+\?)?$')),
    ('unreachable', re.compile(r'^I cannot find a route to (?P<name>.+) from here$')),
    ('no_route', re.compile(r'^There is no route\. Choose a destination first$')),
    ('stopped', re.compile(r'^Navigation stopped$')),
]


class UnknownSentence(ValueError):
    """A sentence the traveller's grammar does not cover."""


@dataclass(frozen=True)
class Heard:
    """
    One understood sentence.

    ``turn_deg``: the turn to make first (clockwise, 0 for none); ``walk_m``: the
    distance to walk after it (``None``: do not walk); ``ahead_m``: for a look-ahead,
    how far ahead the turn is; ``hour``: the clock hour spoken (the turn's, or the
    destination's on arrival).
    """

    kind: str
    text: str
    turn_deg: float = 0.0
    walk_m: Optional[float] = None
    ahead_m: Optional[float] = None
    hour: Optional[int] = None
    name: Optional[str] = None

    @property
    def has_step(self) -> bool:
        """Tell whether the sentence carries a turn-and-walk step (the traveller moves)."""
        return self.walk_m is not None


def hour_to_deg(hour: int) -> float:
    """Clockwise angle (deg, -150..180) of a clock hour relative to 12 o'clock."""
    if not 1 <= hour <= 12:
        raise UnknownSentence(f'no clock hour {hour}')
    deg = (hour % 12) * 30.0
    return deg - 360.0 if deg > 180.0 else deg


def _metres(match: 're.Match') -> float:
    n = float(match.group('n'))
    return n if match.group('unit').startswith('met') else n / FEET_PER_METER


def parse(text: str) -> Heard:
    """Understand one spoken sentence (the speech node's text, urgent marker stripped)."""
    text = ' '.join(text.lstrip('!').split())
    for kind, rule in _RULES:
        m = rule.match(text)
        if m is None:
            continue
        if kind in ('route_start', 'off_route', 'wrong_way'):
            step = parse(m.group('step'))
            if step.kind not in ('walk', 'turn_walk'):
                raise UnknownSentence(f'{kind} without a step: {text!r}')
            return Heard(kind, text, step.turn_deg, step.walk_m, hour=step.hour,
                         name=m.groupdict().get('name'))
        if kind == 'walk':
            return Heard(kind, text, 0.0, _metres(m), hour=12)
        if kind == 'turn_walk':
            if m.group('around'):
                return Heard(kind, text, 180.0, _metres(m), hour=6)
            hour = int(m.group('hour'))
            return Heard(kind, text, _checked_turn(m, hour, text), _metres(m), hour=hour)
        if kind == 'look_ahead':
            return Heard(kind, text, SHORT_TURN_DEG[m.group('short')], None, _metres(m))
        if kind == 'arrived':
            hour = m.group('hour')
            return Heard(kind, text, hour=int(hour) if hour else None, name=m.group('name'))
        return Heard(kind, text, name=m.groupdict().get('name'))
    raise UnknownSentence(f'the traveller does not understand {text!r}')


def _checked_turn(m: 're.Match', hour: int, text: str) -> float:
    """Return the hour's angle, checking that its words (slight/turn/sharp, side) fit it."""
    deg = hour_to_deg(hour)
    size = 'Slight' if abs(deg) == 30 else 'Sharp' if abs(deg) == 150 else 'Turn'
    side = 'right' if deg > 0 else 'left'
    if hour in (6, 12) or m.group('size') != size or m.group('side') != side:
        raise UnknownSentence(f"the words do not fit {hour} o'clock: {text!r}")
    return deg
