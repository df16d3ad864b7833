"""
The editor's state and operations, free of HTTP: what each request does to the map.

An :class:`EditorSession` holds the loaded map (reloaded after every save), the
mapping frames and the paths of the edit files. Every method takes the request's
decoded JSON, checks it (:mod:`unav_ros.editor.validation`) and returns JSON-ready
values; map changes go through :mod:`unav_ros.mapfile` and the mapping pipeline's
:func:`~unav_ros.mapping.pipeline.rebuild_navigation`.
"""

from collections import OrderedDict
import logging
import math
from pathlib import Path
import threading
from typing import Any, Dict, List, Optional, Tuple

import cv2
import numpy as np

from unav_ros import mapfile
from unav_ros.editor import validation as check
from unav_ros.editor.alignment import fit_pairs, Pair, PanoramaGeometry, read_pairs, write_pairs
from unav_ros.editor.edits import (boundary_edits, destinations_json, matched,
                                   unreachable_destinations, write_json)
from unav_ros.editor.validation import RequestError
from unav_ros.geometry import apply_floorplan_transform
from unav_ros.mapfile import Destination, MapError
from unav_ros.mapping.boundaries import BoundaryError, extract_boundaries
from unav_ros.mapping.destinations import DestinationError
from unav_ros.mapping.frames import FrameError, FrameSource
from unav_ros.mapping.pipeline import MappingError, rebuild_navigation
from unav_ros.mapping.registration import RegistrationError

LOG = logging.getLogger(__name__)

EDIT_FILES = {'boundary_edits': 'boundary_edits.json', 'destinations': 'destinations.json',
              'correspondences': 'correspondences.csv'}
MAX_LANDMARK_DOTS = 3000
NADIR_ROW_FRACTION = 0.85  # a click this low in a panorama (floor below the camera): its centre
STAGE_ERRORS = (MapError, MappingError, BoundaryError, DestinationError, RegistrationError,
                FrameError)


def _finite(value: float) -> Optional[float]:
    """Return ``value`` as a float, or None when it is NaN (no T yet) or infinite."""
    value = float(value)
    return value if math.isfinite(value) else None


class EditorError(ValueError):
    """The editor cannot start on these inputs; the message names the file and the fault."""


class EditorSession:
    """
    One map being edited.

    :param map_dir: the map directory (must have a floor plan).
    :param frames_dir: the mapping frames (image folder or video), or None.
    :param edits_dir: where the edit files go (default ``MAPDIR/edits``).
    :raises EditorError: the map or the frames cannot be used.
    """

    def __init__(self, map_dir: Path, frames_dir: Optional[Path] = None,
                 edits_dir: Optional[Path] = None):
        self.map_dir = Path(map_dir)
        self.edits_dir = Path(edits_dir) if edits_dir is not None else self.map_dir / 'edits'
        self.paths = {k: self.edits_dir / v for k, v in EDIT_FILES.items()}
        self._lock = threading.Lock()
        self._frame_cache: 'OrderedDict[str, bytes]' = OrderedDict()
        self._frame_sizes: Dict[str, Tuple[int, int]] = {}
        self._extracted: Optional[np.ndarray] = None
        try:
            self._reload()
        except MapError as exc:
            raise EditorError(str(exc)) from None
        if self.data.floorplan_path is None or not self.data.floorplan_size:
            raise EditorError(f'{self.map_dir}: the map has no floor plan; the editor needs one')
        self.frames: Dict[str, Any] = {}
        self._source: Optional[FrameSource] = None
        if frames_dir is not None:
            try:
                self._source = FrameSource(Path(frames_dir))
            except FrameError as exc:
                raise EditorError(str(exc)) from None
            self.frames = {ref.name: ref for ref in self._source.refs}
        try:
            self.saved_pairs = self._restore_pairs()
        except ValueError as exc:
            raise EditorError(str(exc)) from None

    # --- state ---------------------------------------------------------------------------------

    def _reload(self) -> None:
        data = mapfile.load_map(self.map_dir, with_features=True)
        config = data.info.get('build_config') or {}
        self.config = {
            'theta_deg': float(config.get('theta_deg', 20.0)),
            'clearance_m': float(data.graph.graph.get('clearance_m',
                                                      config.get('clearance_m', 0.25))),
            'max_edge_m': config.get('max_edge_m', 12.0),
            'wall_threshold': config.get('wall_threshold'),
            'min_wall_px': int(config.get('min_wall_px', 8))}
        self.geometry = PanoramaGeometry(data, self.config['theta_deg'])
        n = len(data.landmarks_xyz)
        self._dot_rows = np.unique(np.linspace(0, n - 1, min(n, MAX_LANDMARK_DOTS)).astype(
            np.int64)) if n else np.zeros(0, np.int64)
        self._first_view = {}
        for name, frame in zip(data.views.names, data.views.frames):
            self._first_view.setdefault(frame, name)
        self.data = data

    @property
    def size(self) -> Tuple[int, int]:
        """Return the floor plan's (width, height) in pixels."""
        w, h = self.data.floorplan_size
        return int(w), int(h)

    def floorplan_png(self) -> bytes:
        """Return the floor-plan image (PNG bytes)."""
        return Path(self.data.floorplan_path).read_bytes()

    def map_state(self) -> Dict:
        """Return everything both pages draw: floor plan, positions, boundaries, graph."""
        data = self.data
        node_of = self._destination_nodes(data.destinations)
        return {
            'site': data.site, 'floor': data.floor, 'meters_per_pixel': data.meters_per_pixel,
            'floorplan_size': list(self.size),
            'T': None if data.T is None else np.asarray(data.T).tolist(),
            'reference_positions': [
                {'id': frame, 'x_px': x, 'y_px': y, 'view': self._first_view[frame]}
                for frame, (x, y) in data.reference_positions_px().items()],
            'boundaries': np.asarray(data.boundaries_px).round(3).tolist(),
            'destinations': [{'name': d.name, 'view': d.view, 'node': node_of[d.name],
                              'x_px': _finite(d.x_px), 'y_px': _finite(d.y_px)}
                             for d in data.destinations],
            'graph': {'nodes': len(data.graph), 'edges': [
                [str(u), str(v)] for u, v in data.graph.edges()]},
            'unreachable': unreachable_destinations(data.graph, node_of),
            'frames': self.frame_list(),
            'pairs': self.saved_pairs,
            'edit_files': {k: str(v) for k, v in self.paths.items()},
            'limits': {'name_max_chars': check.NAME_MAX_CHARS,
                       'max_segments': check.MAX_SEGMENTS}}

    def _destination_nodes(self, destinations: List[Destination]) -> Dict[str, str]:
        return {d.name: self.data.graph_node(d.view) for d in destinations}

    def frame_list(self) -> List[Dict]:
        """Return the map's mapping frames: name, whether an image and a panorama exist."""
        names = list(dict.fromkeys(self.data.views.frames))
        return [{'name': f, 'image': f in self.frames, 'panorama': f in self.geometry.rotations}
                for f in names]

    # --- frames --------------------------------------------------------------------------------

    def _frame_name(self, value: Any) -> str:
        return check.known(value, 'frame', self.frames, 'mapping frame with an image')

    def frame_jpeg(self, name: Any) -> bytes:
        """Return a mapping frame as JPEG bytes (a few are cached)."""
        name = self._frame_name(name)
        with self._lock:
            if name in self._frame_cache:
                self._frame_cache.move_to_end(name)
                return self._frame_cache[name]
        try:
            _, image = next(iter(self._source.read([self.frames[name]])))
        except FrameError as exc:
            raise RequestError(str(exc), 500) from None
        ok, buf = cv2.imencode('.jpg', image, [cv2.IMWRITE_JPEG_QUALITY, 90])
        if not ok:
            raise RequestError(f'frame {name}: cannot be encoded as JPEG', 500)
        with self._lock:
            self._frame_sizes[name] = (image.shape[1], image.shape[0])
            self._frame_cache[name] = buf.tobytes()
            while len(self._frame_cache) > 8:
                self._frame_cache.popitem(last=False)
            return self._frame_cache[name]

    def frame_size(self, name: str) -> Tuple[int, int]:
        """Return a frame image's (width, height)."""
        if name not in self._frame_sizes:
            self.frame_jpeg(name)
        return self._frame_sizes[name]

    def frame_landmarks(self, name: Any) -> Dict:
        """Return the frame's size and its observed landmarks as ``[id, u, v]`` pixels."""
        name = self._frame_name(name)
        w, h = self.frame_size(name)
        ids, uv = self.geometry.landmarks_in_panorama(name, w, h)
        return {'frame': name, 'width': w, 'height': h,
                'panorama': name in self.geometry.rotations,
                'landmarks': [[int(i), round(float(u), 1), round(float(v), 1)]
                              for i, (u, v) in zip(ids, uv)]}

    def pick(self, body: Any) -> Dict:
        """
        Return the 3D point of a click ``{frame, u, v}`` on a panorama.

        It is the observed landmark nearest the click or, for a click on the floor
        straight below the camera (no landmark near), the frame's camera centre.
        """
        body = check.require_object(body, 'request', ('frame', 'u', 'v'))
        name = self._frame_name(body['frame'])
        w, h = self.frame_size(name)
        u = check.number(body['u'], 'u', 0.0, float(w))
        v = check.number(body['v'], 'v', 0.0, float(h))
        if name not in self.geometry.rotations:
            raise RequestError(f'frame {name}: its views are not panorama slices; use its '
                               f'camera centre', 409)
        hit = self.geometry.pick(name, u, v, w, h, max(10.0, 0.015 * w))
        if hit is None and v >= NADIR_ROW_FRACTION * h:
            return {'source': 'camera', 'frame': name,
                    'xyz': self.geometry.centres[name].tolist(), 'u': u, 'v': v,
                    'distance_px': 0.0}
        if hit is None:
            raise RequestError(f'frame {name}: no landmark near ({u:.0f}, {v:.0f}); click '
                               f'closer to a yellow dot, or on the floor below the camera '
                               f'for its centre', 404)
        lm, dist = hit
        uv = self.geometry.project(name, self.data.landmarks_xyz[lm], w, h)[0]
        return {'source': 'landmark', 'id': lm, 'frame': name,
                'xyz': np.asarray(self.data.landmarks_xyz[lm]).tolist(),
                'u': float(uv[0]), 'v': float(uv[1]), 'distance_px': dist}

    # --- alignment -----------------------------------------------------------------------------

    def _pairs(self, raw: Any) -> List[Pair]:
        out = []
        n_landmarks = len(self.data.landmarks_xyz)
        for i, item in enumerate(check.require_list(raw, 'pairs', check.MAX_PAIRS)):
            where = f'pairs[{i}]'
            if not isinstance(item, dict):
                raise RequestError(f'{where}: expected a JSON object')
            source = check.choice(item.get('source'), f'{where}.source', ('landmark', 'camera'))
            if source == 'landmark':
                check.require_object(item, where, ('source', 'id', 'x_px', 'y_px'))
                lm = check.integer(item['id'], f'{where}.id', 0, n_landmarks - 1)
                xyz, frame = self.data.landmarks_xyz[lm], None
            else:
                check.require_object(item, where, ('source', 'frame', 'x_px', 'y_px'))
                frame = check.known(item['frame'], f'{where}.frame', self.geometry.centres,
                                    'mapping frame')
                xyz, lm = self.geometry.centres[frame], None
            x, y = check.point_px([item['x_px'], item['y_px']], f'{where}.(x_px, y_px)',
                                  self.size)
            out.append(Pair(np.asarray(xyz, np.float64), x, y, lm, frame))
        return out

    def _restore_pairs(self) -> List[Dict]:
        kept = []
        for i, entry in enumerate(read_pairs(self.paths['correspondences'])):
            try:
                kept.append(self._pairs([entry])[0].to_json())
            except RequestError as exc:
                LOG.warning('%s: pair %d dropped: %s', self.paths['correspondences'], i + 1,
                            exc)
        return kept

    def fit(self, body: Any) -> Dict:
        """Fit T to ``{pairs}``; return residuals and the projected reference dots."""
        body = check.require_object(body, 'request', ('pairs',))
        pairs = self._pairs(body['pairs'])
        return self._fit_json(pairs)

    def _fit_json(self, pairs: List[Pair]) -> Dict:
        fit = fit_pairs(pairs, self.data.meters_per_pixel)
        out = fit.to_json()
        out['labels'] = [p.label for p in pairs]
        T = fit.T if fit.T is not None else self.data.T
        out['dots_from'] = 'fit' if fit.T is not None else ('map' if T is not None else None)
        if T is None:
            out['reference_px'], out['landmarks_px'] = [], []
            return out
        frames = list(self.geometry.centres)
        ref = apply_floorplan_transform(T, np.array([self.geometry.centres[f] for f in frames]))
        lms = apply_floorplan_transform(T, self.data.landmarks_xyz[self._dot_rows]) \
            if len(self._dot_rows) else np.zeros((0, 2))
        out['reference_px'] = [[f, round(float(x), 2), round(float(y), 2)]
                               for f, (x, y) in zip(frames, ref)]
        out['landmarks_px'] = np.round(lms, 2).tolist()
        return out

    def save_alignment(self, body: Any) -> Dict:
        """Write the pair file and T (``{pairs}``, >= 3 pairs) into the map."""
        body = check.require_object(body, 'request', ('pairs',))
        pairs = self._pairs(body['pairs'])
        fit = fit_pairs(pairs, self.data.meters_per_pixel)
        if fit.T is None:
            raise RequestError(f'cannot save: {fit.error}', 409)
        with self._lock:
            write_pairs(self.paths['correspondences'], pairs)
            try:
                mapfile.save_transform(self.map_dir, fit.T, fit.residuals_px)
            except MapError as exc:
                raise RequestError(str(exc), 409) from None
            self._reload()
            self.saved_pairs = [p.to_json() for p in pairs]
        LOG.info('saved T (rmse %.2f px over %d pairs) and %s', fit.to_json()['rmse_px'],
                 len(pairs), self.paths['correspondences'])
        out = self._fit_json(pairs)
        out.update(saved=str(self.paths['correspondences']), dependent_stages=['graph'],
                   map=self.map_state())
        return out

    def rerun_dependent_stages(self, body: Any) -> Dict:
        """Re-run the stages that depend on T (destinations re-tied, navigable graph)."""
        check.require_object(body, 'request', ())
        with self._lock:
            before = self._unreachable()
            try:
                summary = rebuild_navigation(self.map_dir, extract_boundaries=False,
                                             clearance_m=self.config['clearance_m'],
                                             max_edge_m=self.config['max_edge_m'])
            except STAGE_ERRORS as exc:
                raise RequestError(str(exc), 409) from None
            self._reload()
        return self._after_rebuild(summary, before)

    # --- boundaries and destinations -----------------------------------------------------------

    def _unreachable(self) -> List[str]:
        return unreachable_destinations(self.data.graph,
                                        self._destination_nodes(self.data.destinations))

    def _after_rebuild(self, summary: Dict, before: List[str]) -> Dict:
        state = self.map_state()
        return {'summary': summary, 'map': state,
                'newly_unreachable': sorted(set(state['unreachable']) - set(before))}

    def _destinations(self, raw: Any) -> List[Destination]:
        views = self.data.views
        out, seen = [], set()
        for i, item in enumerate(check.require_list(raw, 'destinations',
                                                    check.MAX_DESTINATIONS)):
            where = f'destinations[{i}]'
            check.require_object(item, where, ('name', 'view'))
            name = check.name(item['name'], f'{where}.name')
            if name.casefold() in seen:
                raise RequestError(f'{where}.name: {name!r} is used twice')
            seen.add(name.casefold())
            view = check.known(item['view'], f'{where}.view', set(views.names), 'view')
            x, y = (float(v) for v in views.positions_px[views.index(view)])
            out.append(Destination(name, x, y, view))
        return out

    def extracted_boundaries(self) -> np.ndarray:
        """Return the segments extracted from the floor plan (as ``unav map`` does)."""
        if self._extracted is None:
            image = cv2.imread(str(self.data.floorplan_path), cv2.IMREAD_COLOR)
            if image is None:
                raise RequestError(f'{self.data.floorplan_path}: cannot be read', 500)
            self._extracted = extract_boundaries(image, self.config['wall_threshold'],
                                                 self.config['min_wall_px'],
                                                 self.data.meters_per_pixel)
        return self._extracted

    def save_edits(self, body: Any) -> Dict:
        """
        Save ``{boundaries, destinations}`` and rebuild the graph.

        Writes the boundary edit file (relative to the extracted segments) and the
        destination file, then re-runs boundaries, destinations and the graph from them.
        """
        body = check.require_object(body, 'request', ('boundaries', 'destinations'))
        segs = np.array(check.segments_px(body['boundaries'], 'boundaries', self.size),
                        np.float64).reshape(-1, 2, 2)
        dests = self._destinations(body['destinations'])
        with self._lock:
            edits = boundary_edits(self.extracted_boundaries(), segs)
            write_json(self.paths['boundary_edits'], edits)
            write_json(self.paths['destinations'], destinations_json(dests))
            before = self._unreachable()
            try:
                summary = rebuild_navigation(
                    self.map_dir, boundary_edits=self.paths['boundary_edits'],
                    destinations=self.paths['destinations'], extract_boundaries=True,
                    clearance_m=self.config['clearance_m'], max_edge_m=self.config['max_edge_m'],
                    wall_threshold=self.config['wall_threshold'],
                    min_wall_px=self.config['min_wall_px'])
            except STAGE_ERRORS as exc:
                raise RequestError(str(exc), 409) from None
            self._reload()
        differ = int((~matched(self.data.boundaries_px, segs, 0.5)).sum())
        if differ:
            LOG.warning('%d rebuilt boundary segments differ from the edited ones', differ)
        out = self._after_rebuild(summary, before)
        out.update(edits={'add': len(edits['add']), 'remove': len(edits['remove'])},
                   boundaries_differ=differ)
        return out
