"""
Destinations: named places, each tied to a reference view (as the paper).

Input (JSON): a list, ``{"destinations": [...]}`` or a synthetic ``site.json``; each
entry ``{"name", "x_px", "y_px"}`` and optionally ``"view"`` (a view name). Without a
view, the destination is tied to the nearest mapping frame that sees the point
without a boundary in between, and to that frame's view looking most directly at it;
its stored position is that reference view's position.
"""

import json
import math
from pathlib import Path
from typing import Dict, List, Sequence

import numpy as np

from unav_ros.geometry import heading_difference_deg
from unav_ros.mapfile import Destination, Views
from unav_ros.navigation.segments import segments_intersect


class DestinationError(ValueError):
    """A destination file or entry cannot be used; the message names it."""


def read_destinations(path: Path) -> List[Dict]:
    """Return the raw destination entries of a JSON file (checked)."""
    try:
        raw = json.loads(Path(path).read_text(encoding='utf-8'))
    except FileNotFoundError:
        raise DestinationError(f'{path}: missing') from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DestinationError(f'{path}: not valid JSON ({exc})') from None
    entries = raw.get('destinations') if isinstance(raw, dict) else raw
    if not isinstance(entries, list):
        raise DestinationError(f'{path}: expected a list of destinations or '
                               f'{{"destinations": [...]}}')
    out = []
    for i, d in enumerate(entries):
        try:
            entry = {'name': str(d['name']), 'x_px': float(d['x_px']), 'y_px': float(d['y_px'])}
        except (KeyError, TypeError, ValueError):
            raise DestinationError(f'{path}: destination {i} needs name, x_px, y_px: {d}') \
                from None
        if d.get('view'):
            entry['view'] = str(d['view'])
        out.append(entry)
    return out


def tie_to_views(entries: Sequence[Dict], views: Views,
                 boundaries_px: np.ndarray) -> List[Destination]:
    """Tie each destination to a reference view (see the module docstring)."""
    frames = sorted(set(views.frames))
    rows_of = {f: [i for i, fr in enumerate(views.frames) if fr == f] for f in frames}
    centres = np.array([views.positions_px[rows_of[f][0]] for f in frames]).reshape(-1, 2)
    walls = np.asarray(boundaries_px, np.float64).reshape(-1, 2, 2)
    out = []
    for entry in entries:
        if 'view' in entry:
            try:
                row = views.index(entry['view'])
            except KeyError:
                raise DestinationError(f'destination {entry["name"]!r}: view '
                                       f'{entry["view"]!r} is not in the map') from None
        else:
            row = _nearest_visible_view(entry, frames, rows_of, centres, views, walls)
        x, y = (float(v) for v in views.positions_px[row])
        out.append(Destination(entry['name'], x, y, views.names[row]))
    return out


def _sees(centres: np.ndarray, point: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """Whether the segment from each centre (F, 2) to ``point`` crosses no wall."""
    f, w = len(centres), len(walls)
    if w == 0:
        return np.ones(f, bool)
    hit = segments_intersect(np.repeat(centres, w, axis=0), np.tile(point, (f * w, 1)),
                             np.tile(walls[:, 0], (f, 1)), np.tile(walls[:, 1], (f, 1)))
    return ~hit.reshape(f, w).any(axis=1)


def nearest_visible(point_px, centres_px: np.ndarray, walls_px: np.ndarray) -> int:
    """Index of the centre nearest ``point_px`` with no wall in between; -1 if none sees it."""
    centres = np.asarray(centres_px, np.float64).reshape(-1, 2)
    if not len(centres):
        return -1
    point = np.asarray(point_px, np.float64)
    order = np.argsort(np.linalg.norm(centres - point, axis=1))
    clear = _sees(centres[order], point, np.asarray(walls_px, np.float64).reshape(-1, 2, 2))
    return int(order[np.argmax(clear)]) if clear.any() else -1


def _nearest_visible_view(entry: Dict, frames: List[str], rows_of: Dict[str, List[int]],
                          centres: np.ndarray, views: Views, walls: np.ndarray) -> int:
    if not len(centres):
        raise DestinationError(f'destination {entry["name"]!r}: the map has no views')
    point = np.array([entry['x_px'], entry['y_px']])
    k = nearest_visible(point, centres, walls)
    if k < 0:
        raise DestinationError(f'destination {entry["name"]!r} at ({point[0]:.0f}, '
                               f'{point[1]:.0f}) px: no mapping frame sees it without a wall '
                               f'in between; give its "view"')
    frame = frames[k]
    rows = rows_of[frame]
    dx, dy = point - views.positions_px[rows[0]]
    bearing = math.degrees(math.atan2(dy, dx)) if math.hypot(dx, dy) > 1e-9 else 0.0
    diff = [heading_difference_deg(views.headings_deg[r], bearing) for r in rows]
    return rows[int(np.argmin(diff))]
