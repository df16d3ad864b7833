"""
Options of the synthetic building (:class:`SimOptions`) and its named configurations.

``SimOptions()`` reproduces the original building exactly (the same random
streams, the same images); every other value makes it harder in one way that
real buildings are hard. ``CONFIGS['hard']`` turns them all on: plain painted
walls, furniture, lighting that differs between the mapping walk and the
traveller's photos, one to three panoramas per room, photos 1-3 m from the
nearest panorama, look-alike rooms and an architect-style floor plan.
New randomness is drawn from generators of their own (``[seed, constant]``),
never from the original streams.
"""

from dataclasses import asdict, dataclass, fields, replace
import math
from typing import Any, Dict, Mapping, Optional, Tuple

PLAN_STYLES = ('clean', 'architect')


@dataclass(frozen=True)
class SimOptions:
    """
    What makes the synthetic building easy or hard; the defaults are the original building.

    Fields (unit; default):

    * ``plain_wall_share``: share (0-1, by length) of the wall sides painted
      plain: one flat paint colour with very faint noise and gradient, a
      skirting board and door frames, no posters, boards, windows or signs
      (1; 0).
    * ``furniture_per_room``: (min, max) number of furniture boxes in each
      room: low cabinets 0.75-0.95 m high and tall wardrobes / shelves
      1.8-2.0 m high, against the walls, clear of the walking graph, the
      doors, the destinations, the panoramas and the test points (count;
      (0, 0)).
    * ``query_gain_range``: (min, max) exposure gain of each query photo
      relative to the panoramas (factor; (0.75, 1.25)).
    * ``query_noise_range``: (min, max) sensor noise sigma of each query photo
      (grey levels; (1.0, 4.0)).
    * ``white_balance``: the blue and red channel gains of each query photo
      (and of the walk, with ``walk_lighting``) are drawn from
      ``[1 - white_balance, 1 + white_balance]``, green 1 (factor; 0 = none).
    * ``walk_lighting``: degrade the traveller's walk frames too: one exposure
      gain, white balance and noise sigma for the whole walk, drawn from the
      query ranges, fresh noise per frame (bool; False = clean renders).
    * ``pano_spacing_m``: distance between corridor panoramas of the mapping
      walk (m; None = the size's default, 3.5 small, 1.5 medium).
    * ``room_panoramas``: (min, max) panoramas in each room (count; None =
      two, where a person stands and across the room). Up to 3: the stand
      point, the far point, a free point in the room.
    * ``query_min_pano_m``: least distance from a test point to every
      panorama (m; 0.5).
    * ``query_max_pano_m``: greatest distance from a test point to its nearest
      panorama (m; None = no limit).
    * ``lookalike_pairs``: number of room pairs whose walls, floor and ceiling
      share one texture seed (rooms of the same size first), so that they look
      alike (pairs; 0).
    * ``plan_style``: the floor plan's drawing style, 'clean' or 'architect'
      (see :func:`unav_ros.sim.floorplan.draw_floorplan`; 'clean').
    """

    plain_wall_share: float = 0.0
    furniture_per_room: Tuple[int, int] = (0, 0)
    query_gain_range: Tuple[float, float] = (0.75, 1.25)
    query_noise_range: Tuple[float, float] = (1.0, 4.0)
    white_balance: float = 0.0
    walk_lighting: bool = False
    pano_spacing_m: Optional[float] = None
    room_panoramas: Optional[Tuple[int, int]] = None
    query_min_pano_m: float = 0.5
    query_max_pano_m: Optional[float] = None
    lookalike_pairs: int = 0
    plan_style: str = 'clean'

    def __post_init__(self):
        """Check every value; raise ``ValueError`` naming the field."""
        def number(name, lo=0.0, hi=math.inf, value=None):
            v = getattr(self, name) if value is None else value
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or not lo <= v <= hi:
                raise ValueError(f'{name} must be a number in [{lo}, {hi}], got {v!r}')

        def pair(name, lo, hi, integer=False):
            v = getattr(self, name)
            if not isinstance(v, tuple) or len(v) != 2:
                raise ValueError(f'{name} must be a (min, max) pair, got {v!r}')
            for x in v:
                if integer and (isinstance(x, bool) or not isinstance(x, int)):
                    raise ValueError(f'{name} must be two integers, got {v!r}')
                number(name, lo, hi, x)
            if v[0] > v[1]:
                raise ValueError(f'{name}: min {v[0]} is above max {v[1]}')

        number('plain_wall_share', 0.0, 1.0)
        pair('furniture_per_room', 0, 6, integer=True)
        pair('query_gain_range', 0.05, 4.0)
        pair('query_noise_range', 0.0, 50.0)
        number('white_balance', 0.0, 0.9)
        if not isinstance(self.walk_lighting, bool):
            raise ValueError(f'walk_lighting must be True or False, got {self.walk_lighting!r}')
        if self.pano_spacing_m is not None:
            number('pano_spacing_m', 0.5, 100.0)
        if self.room_panoramas is not None:
            pair('room_panoramas', 1, 3, integer=True)
        number('query_min_pano_m', 0.0, 20.0)
        if self.query_max_pano_m is not None:
            number('query_max_pano_m', 0.0, 50.0)
            if self.query_max_pano_m <= self.query_min_pano_m:
                raise ValueError(f'query_max_pano_m ({self.query_max_pano_m}) must be above '
                                 f'query_min_pano_m ({self.query_min_pano_m})')
        if isinstance(self.lookalike_pairs, bool) or not isinstance(self.lookalike_pairs, int) \
                or not 0 <= self.lookalike_pairs <= 50:
            raise ValueError(f'lookalike_pairs must be an integer in [0, 50], '
                             f'got {self.lookalike_pairs!r}')
        if self.plan_style not in PLAN_STYLES:
            raise ValueError(f'plan_style must be one of {PLAN_STYLES}, got {self.plan_style!r}')

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready dict of every field (pairs as lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, values: Optional[Mapping[str, Any]]) -> 'SimOptions':
        """Options from :meth:`to_dict` output (missing keys: defaults; unknown: ValueError)."""
        return with_overrides(cls(), values or {})


CONFIGS: Dict[str, SimOptions] = {
    'default': SimOptions(),
    'hard': SimOptions(
        plain_wall_share=0.6,
        furniture_per_room=(1, 3),
        query_gain_range=(0.55, 1.45),
        query_noise_range=(2.0, 6.0),
        white_balance=0.2,
        walk_lighting=True,
        pano_spacing_m=7.0,
        room_panoramas=(1, 3),
        query_min_pano_m=1.0,
        query_max_pano_m=3.0,
        lookalike_pairs=2,
        plan_style='architect',
    ),
}


def _coerce(name: str, value: Any) -> Any:
    """Convert a JSON / command-line value to the field's type (pairs from lists or 'a,b')."""
    pair_fields = ('furniture_per_room', 'query_gain_range', 'query_noise_range',
                   'room_panoramas')
    if value is None:
        return None
    if name in pair_fields:
        if isinstance(value, str):
            value = [v.strip() for v in value.split(',')]
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            raise ValueError(f'{name} must be a (min, max) pair, got {value!r}')
        integer = name in ('furniture_per_room', 'room_panoramas')
        try:
            return tuple(int(v) if integer else float(v) for v in value)
        except (TypeError, ValueError):
            raise ValueError(f'{name} must be two {"integers" if integer else "numbers"}, '
                             f'got {value!r}') from None
    if isinstance(value, str) and name not in ('plan_style',):
        text = value.strip().lower()
        if name == 'walk_lighting':
            if text in ('1', 'true', 'yes', 'on'):
                return True
            if text in ('0', 'false', 'no', 'off'):
                return False
            raise ValueError(f'walk_lighting must be true or false, got {value!r}')
        if text in ('none', ''):
            return None
        try:
            return int(text) if name == 'lookalike_pairs' else float(text)
        except ValueError:
            raise ValueError(f'{name} must be a number, got {value!r}') from None
    return value


def with_overrides(base: SimOptions, overrides: Mapping[str, Any]) -> SimOptions:
    """Return ``base`` with the fields in ``overrides`` replaced (values converted; checked)."""
    names = {f.name for f in fields(SimOptions)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f'unknown sim option(s) {unknown}; options are {sorted(names)}')
    values = {k: _coerce(k, v) for k, v in overrides.items()}
    return replace(base, **values)


def make_options(config: str = 'default',
                 overrides: Optional[Mapping[str, Any]] = None) -> SimOptions:
    """
    Return the options of the named configuration (``CONFIGS``) with ``overrides`` applied.

    Overrides whose value is ``None`` are ignored (unset command-line flags);
    raises ``ValueError`` for an unknown configuration, an unknown option or a
    bad value.
    """
    if config not in CONFIGS:
        raise ValueError(f'unknown sim config {config!r}; choose from {sorted(CONFIGS)}')
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    return with_overrides(CONFIGS[config], given)
