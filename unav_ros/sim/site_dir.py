"""A generated site on disk: loading ``site.json`` and rendering new views of it."""

import csv
from dataclasses import dataclass, field
import json
import logging
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import numpy as np

from unav_ros.geometry import FloorPlanFrame
from unav_ros.sim import render
from unav_ros.sim.layout import generate_layout, Layout
from unav_ros.sim.options import SimOptions
from unav_ros.sim.slam_frame import SlamFrame
from unav_ros.sim.textures import build_world
from unav_ros.sim.version import code_version

LOG = logging.getLogger(__name__)

SITE_FORMAT = 'unav_sim_site'
_INT_COLUMNS = ('point', 'width', 'height')
SITE_FORMAT_VERSION = 1


class SiteError(ValueError):
    """A site directory or its ``site.json`` is missing or malformed."""


@dataclass
class Site:
    """A loaded synthetic site: ground truth in metres and floor-plan pixels."""

    root: Path
    meta: Dict[str, Any]
    seed: int
    size: str
    meters_per_pixel: float
    floorplan_width_px: int
    floorplan_height_px: int
    wall_height_m: float
    walls_m: np.ndarray  # (N, 2, 2) end points, floor-frame metres
    walls_px: np.ndarray  # (N, 2, 2) end points, floor-plan pixels
    walls_z_m: np.ndarray  # (N, 2) bottom, top heights (lintels above doors start at the door top)
    doors: List[Dict[str, Any]]
    destinations: List[Dict[str, Any]]
    T: np.ndarray  # (2, 3) Eq. 1: SLAM (x, z, 1) -> floor-plan pixels
    slam: SlamFrame
    options: Dict[str, Any] = field(default_factory=dict)  # SimOptions fields; {} = defaults
    config: str = 'default'  # name of the sim configuration ('custom' for overrides)
    _world: Optional[render.World] = field(default=None, repr=False)
    _layout: Optional[Layout] = field(default=None, repr=False)

    @property
    def frame(self) -> FloorPlanFrame:
        """Floor-plan pixel <-> metre conversion."""
        return FloorPlanFrame(self.meters_per_pixel, self.floorplan_height_px)

    @property
    def floorplan_path(self) -> Path:
        """Path of the floor-plan PNG."""
        return self.root / self.meta['floorplan']

    def path(self, key: str, item: str) -> Path:
        """Absolute path of a file named in ``site.json``, e.g. ('mapping', 'poses')."""
        return self.root / self.meta[key][item]

    @property
    def full_height_walls_px(self) -> np.ndarray:
        """(M, 2, 2) pixel end points of the walls that reach the floor (what a plan shows)."""
        return self.walls_px[self.walls_z_m[:, 0] <= 0.0]

    def table(self, key: str) -> List[Dict[str, Any]]:
        """
        Rows of the CSV of ``key`` ('mapping', 'queries' or 'walk'), numbers converted.

        Each row also gets ``path``: the image file's absolute path.
        """
        csv_key = {'mapping': 'poses', 'queries': 'csv', 'walk': 'csv'}.get(key)
        if csv_key is None:
            raise KeyError(f'no table {key!r}; use mapping, queries or walk')
        path = self.path(key, csv_key)
        rows = []
        with open(path, newline='') as f:
            for row in csv.DictReader(f):
                out: Dict[str, Any] = {}
                for k, v in row.items():
                    try:
                        out[k] = int(v) if k in _INT_COLUMNS else float(v)
                    except ValueError:
                        out[k] = v
                image = out.get('image', out.get('name'))
                out['path'] = path.parent / image
                rows.append(out)
        return rows

    def space_at(self, x_m: float, y_m: float) -> int:
        """Return the id of the space (room or corridor) holding a floor point, -1 for none."""
        for space in self.meta.get('spaces', []):
            for x0, y0, x1, y1 in space['rects_m']:
                if x0 <= x_m <= x1 and y0 <= y_m <= y1:
                    return int(space['id'])
        return -1

    def lookalike_of(self, space: int) -> int:
        """Return the space painted like ``space`` (a look-alike room pair), -1 for none."""
        for a, b in self.meta.get('lookalike_rooms', []):
            if space in (a, b):
                return int(b if space == a else a)
        return -1

    def destination(self, name: str) -> Dict[str, Any]:
        """Return the destination called ``name``."""
        for d in self.destinations:
            if d['name'] == name:
                return d
        raise KeyError(f'no destination {name!r} in {self.root}')

    @property
    def layout(self) -> Layout:
        """Return the generator layout, rebuilt from the seed and checked against site.json."""
        if self._layout is None:
            layout = generate_layout(self.seed, self.size)
            walls = np.array([[w.p0, w.p1] for w in layout.walls])
            if walls.shape != self.walls_m.shape or not np.allclose(walls, self.walls_m,
                                                                    atol=1e-6):
                raise SiteError(f'{self.root / "site.json"}: walls differ from what this version '
                                'of unav_ros.sim generates for this seed; regenerate the site')
            self._layout = layout
        return self._layout

    @property
    def sim_options(self) -> SimOptions:
        """Return the :class:`SimOptions` the site was made with (defaults for old sites)."""
        return SimOptions.from_dict(self.options)

    @property
    def world(self) -> render.World:
        """Textured 3D world, built on first use (a few seconds)."""
        if self._world is None:
            if self.meta.get('code_version') != code_version():
                LOG.warning('%s was generated by sim code %s, this is %s: new renders may '
                            'differ from the stored images', self.root,
                            self.meta.get('code_version'), code_version())
            self._world = build_world(self.layout, self.seed, self.sim_options)
        return self._world

    def render_perspective(self, x_px: float, y_px: float, heading_deg: float,
                           fov_deg: float = 60.0, width: int = 640, height: int = 360,
                           camera_height_m: float = 1.5, pitch_deg: float = 0.0,
                           roll_deg: float = 0.0, K: Optional[np.ndarray] = None) -> np.ndarray:
        """BGR pinhole view at a floor-plan position and heading (see :mod:`unav_ros.cameras`)."""
        xy = self.frame.px_to_m([x_px, y_px])
        return render.render_perspective_m(self.world, xy, camera_height_m, heading_deg,
                                           fov_deg, width, height, pitch_deg, roll_deg, K)

    def render_panorama(self, x_px: float, y_px: float, yaw_deg: float = 0.0,
                        width: int = 2048, height: int = 1024,
                        camera_height_m: float = 1.6) -> np.ndarray:
        """BGR equirectangular panorama whose centre column looks along ``yaw_deg``."""
        xy = self.frame.px_to_m([x_px, y_px])
        return render.render_panorama_m(self.world, xy, camera_height_m, yaw_deg, width, height)


def _matrix(meta: Dict[str, Any], key: str, shape) -> np.ndarray:
    try:
        m = np.asarray(meta[key], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as exc:
        raise SiteError(f'site.json: {key!r} is missing or not numeric') from exc
    if m.shape != shape or not np.all(np.isfinite(m)):
        raise SiteError(f'site.json: {key!r} must be a finite {shape} matrix, got {m.shape}')
    return m


def load_site(path: Union[str, Path]) -> Site:
    """
    Load a site directory (or its ``site.json``) written by :func:`generate_site`.

    Raises :class:`SiteError` (one line naming the file and the problem) when
    the directory, ``site.json`` or one of its fields is missing or malformed.
    """
    path = Path(path)
    json_path = path if path.suffix == '.json' else path / 'site.json'
    if not json_path.is_file():
        raise SiteError(f'{json_path}: no such file (not a generated site?)')
    try:
        meta = json.loads(json_path.read_text())
    except (OSError, ValueError) as exc:
        raise SiteError(f'{json_path}: cannot read JSON: {exc}') from exc
    if meta.get('format') != SITE_FORMAT or meta.get('format_version') != SITE_FORMAT_VERSION:
        raise SiteError(f'{json_path}: not a {SITE_FORMAT} v{SITE_FORMAT_VERSION} file '
                        f'(format={meta.get("format")!r}, version={meta.get("format_version")!r})')
    try:
        walls = meta['walls']
        walls_m = np.array([[[w['x0_m'], w['y0_m']], [w['x1_m'], w['y1_m']]] for w in walls],
                           np.float64).reshape(-1, 2, 2)
        walls_px = np.array([[[w['x0_px'], w['y0_px']], [w['x1_px'], w['y1_px']]] for w in walls],
                            np.float64).reshape(-1, 2, 2)
        walls_z = np.array([[w['z0_m'], w['z1_m']] for w in walls], np.float64).reshape(-1, 2)
        sf = meta['slam_frame']
        try:
            SimOptions.from_dict(meta.get('options'))
        except ValueError as exc:
            raise SiteError(f'{json_path}: bad "options": {exc}') from exc
        slam = SlamFrame(float(sf['scale']),
                         np.asarray(sf['R_slam_from_floor'], np.float64).reshape(3, 3),
                         np.asarray(sf['origin_floor_m'], np.float64).reshape(3))
        return Site(
            root=json_path.parent, meta=meta, seed=int(meta['seed']), size=str(meta['size']),
            meters_per_pixel=float(meta['meters_per_pixel']),
            floorplan_width_px=int(meta['floorplan_width_px']),
            floorplan_height_px=int(meta['floorplan_height_px']),
            wall_height_m=float(meta['wall_height_m']),
            walls_m=walls_m, walls_px=walls_px, walls_z_m=walls_z,
            doors=list(meta['doors']), destinations=list(meta['destinations']),
            T=_matrix(meta, 'T', (2, 3)), slam=slam,
            options=dict(meta.get('options') or {}), config=str(meta.get('config', 'default')))
    except SiteError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise SiteError(f'{json_path}: malformed field: {exc!r}') from exc


def render_perspective(site: Site, x_px: float, y_px: float, heading_deg: float,
                       fov_deg: float = 60.0, width: int = 640, height: int = 360,
                       camera_height_m: float = 1.5, pitch_deg: float = 0.0,
                       roll_deg: float = 0.0, K: Optional[np.ndarray] = None) -> np.ndarray:
    """BGR pinhole view of ``site``; see :meth:`Site.render_perspective`."""
    return site.render_perspective(x_px, y_px, heading_deg, fov_deg, width, height,
                                   camera_height_m, pitch_deg, roll_deg, K)


def render_panorama(site: Site, x_px: float, y_px: float, yaw_deg: float = 0.0,
                    width: int = 2048, height: int = 1024,
                    camera_height_m: float = 1.6) -> np.ndarray:
    """BGR equirectangular panorama of ``site``; see :meth:`Site.render_panorama`."""
    return site.render_panorama(x_px, y_px, yaw_deg, width, height, camera_height_m)
