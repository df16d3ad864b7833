"""
The paper's map-density experiments (``unav eval density``): rebuild, re-evaluate, tabulate.

Maps are rebuilt with frame downsampling ``alpha`` (keep every alpha-th mapping
frame) and view downsampling ``beta`` (keep every beta-th view of a frame) by the
mapping pipeline (:func:`unav_ros.mapping.pipeline.build_map`), for Table 2
(each alpha, beta = 1), Table 3 (alpha = 1, each beta) and Table 4 (every pair).
Each map localizes the same queries; :mod:`unav_ros.evaluation.tables` turns the
per-point errors into the tables and their ``p`` statistic.

Map inputs (``inputs``) are one of:

* a synthetic site directory (``unav sim``; its ``site.json``): built as
  :func:`unav_ros.mapping.sim_maps.site_map_config` does; the dense map (1, 1) is
  :func:`~unav_ros.mapping.sim_maps.cached_map`'s with the same options (shared with
  other users of that cache, e.g. the test fixture ``small_map``);
* an existing map directory: rebuilt from the build options its manifest recorded
  (``info.build_config``; relative paths in it are taken from the current directory);
* a JSON file of :class:`~unav_ros.mapping.config.MapConfig` fields.

``map_options`` override build options (e.g. ``{"extractor": "orb"}``).
"""

from dataclasses import dataclass, field
import hashlib
import json
import logging
import os
from pathlib import Path
import shutil
import tempfile
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

from unav_ros.evaluation.errors import EvalError
from unav_ros.evaluation.evaluate import evaluate_queries
from unav_ros.evaluation.report import EvalReport
from unav_ros.evaluation.tables import (DEFAULT_TOLERANCE_DEG, DEFAULT_TOLERANCE_M,
                                        DirectionTable, RateTable)
from unav_ros.fileio import atomic_write_text
from unav_ros.localization import LocalizerConfig
from unav_ros.mapfile import MapError, read_manifest
from unav_ros.models import ModelError
from unav_ros.progress import StageProgress

LOG = logging.getLogger(__name__)
PathLike = Union[str, Path]
Combo = Tuple[int, int]
Progress = Optional[Callable[[str], None]]


def density_combos(alphas: Sequence[int], betas: Sequence[int],
                   grid: bool = True) -> List[Combo]:
    """Return the (alpha, beta) maps the tables need: Table 2 and 3 rows, then the grid."""
    combos = [(int(a), 1) for a in alphas] + [(1, int(b)) for b in betas]
    if grid:
        combos += [(int(a), int(b)) for a in alphas for b in betas]
    return list(dict.fromkeys(combos))


def is_site_dir(path: PathLike) -> bool:
    """Tell whether ``path`` is a synthetic site directory (``site.json`` of ``unav sim``)."""
    meta = Path(path) / 'site.json'
    if not meta.is_file():
        return False
    try:
        return json.loads(meta.read_text(encoding='utf-8')).get('format') == 'unav_sim_site'
    except (json.JSONDecodeError, AttributeError):
        return False


def site_queries_csv(inputs: PathLike) -> Optional[Path]:
    """Return a site's ``queries/queries.csv`` (None when ``inputs`` is no site)."""
    if not is_site_dir(inputs):
        return None
    meta = json.loads((Path(inputs) / 'site.json').read_text(encoding='utf-8'))
    return Path(inputs) / meta['queries']['dir'] / Path(meta['queries']['csv']).name


def recorded_build_options(inputs: PathLike) -> Dict[str, Any]:
    """
    Return the build options of a map directory or a MapConfig JSON file.

    :raises EvalError: neither, or the map did not record how it was built.
    """
    path = Path(inputs)
    if path.is_dir():
        try:
            options = read_manifest(path).get('info', {}).get('build_config')
        except MapError as exc:
            raise EvalError(f'{path}: not a site or map directory ({exc})') from None
        if not isinstance(options, dict):
            raise EvalError(f'{path}/map.json: no build options recorded (info.build_config)')
        return dict(options)
    try:
        options = json.loads(path.read_text(encoding='utf-8'))
    except (OSError, json.JSONDecodeError) as exc:
        raise EvalError(f'{path}: not a site directory, map directory or JSON build options '
                        f'({exc})') from None
    if not isinstance(options, dict):
        raise EvalError(f'{path}: expected a JSON object of map build options')
    return options


def build_density_map(inputs: PathLike, alpha: int, beta: int, root: PathLike,
                      map_options: Optional[Dict[str, Any]] = None) -> Path:
    """
    Return the map of ``inputs`` at (alpha, beta), built into ``root`` unless there.

    The dense map (1, 1) of a site is :func:`~unav_ros.mapping.sim_maps.cached_map`'s.
    Thinned maps are built without destinations (a sparse map may have no view of a
    room; localization does not need them), cached under a hash of their options.
    """
    options = dict(map_options or {})
    options.update({k: v for k, v in (('alpha', alpha), ('beta', beta)) if v != 1})
    from unav_ros.mapping import sim_maps
    if is_site_dir(inputs) and (alpha, beta) == (1, 1):
        return sim_maps.cached_map(inputs, root, **options)
    if is_site_dir(inputs):
        site = Path(inputs).resolve()
        key = [site.name, options, sim_maps.code_version()]

        def make_config(out: Path):
            return sim_maps.site_map_config(site, out, **options)
    else:
        values = {**recorded_build_options(inputs), **options, 'alpha': alpha, 'beta': beta}
        values.pop('out', None)
        key = [values, sim_maps.code_version()]

        def make_config(out: Path):
            from unav_ros.mapping.config import MapConfig
            try:
                return MapConfig(out=out, **values)
            except TypeError as exc:
                raise EvalError(f'{inputs}: bad build options: {exc}') from None
    digest = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()
    entry = Path(root) / f'map-density-a{alpha}-b{beta}-{digest[:12]}'
    if not (entry / 'map.json').is_file():
        _build_into(entry, make_config)
    return entry


def _build_into(entry: Path, make_config: Callable[[Path], Any]) -> None:
    """Build a map without destinations in a temporary sibling, then rename it to ``entry``."""
    from unav_ros.mapping.pipeline import build_map
    entry.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f'.{entry.name}.tmp-', dir=entry.parent))
    try:
        config = make_config(tmp / 'map')
        config.destinations = None
        config.cache = False   # built once into its cache entry; the work cache would be lost
        build_map(config, StageProgress(write=lambda line: LOG.info('%s: %s', entry.name, line)))
        try:
            os.replace(tmp / 'map', entry)
        except OSError:
            if not (entry / 'map.json').is_file():  # else another process built it first
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


@dataclass
class DensityResult:
    """
    Evaluations of the maps of each (alpha, beta) on the same queries, and the tables.

    ``failed`` holds the (alpha, beta) whose map could not be built (e.g. too few frames
    left), with the reason: all their test points count as not localized.
    """

    alphas: List[int]
    betas: List[int]
    reports: Dict[Combo, EvalReport]
    maps: Dict[Combo, str] = field(default_factory=dict)
    failed: Dict[Combo, str] = field(default_factory=dict)
    tolerance_m: float = DEFAULT_TOLERANCE_M
    tolerance_deg: float = DEFAULT_TOLERANCE_DEG

    def points(self) -> List[str]:
        """Return the test point ids (in query order)."""
        first = next(iter(self.reports.values()))
        return [row['point'] for row in first.points()]

    def _point_errors(self, combo: Combo, key: str) -> List[Optional[float]]:
        if combo not in self.reports:
            return [None] * len(self.points())
        rows = {row['point']: row[key] for row in self.reports[combo].points()}
        return [rows.get(p) for p in self.points()]

    def table2(self) -> RateTable:
        """Return Table 2: location error per test point for each alpha (beta = 1)."""
        return RateTable('Table 2: location error (m) per test point, frame downsampling '
                         'alpha (beta = 1)', 'alpha', list(self.alphas), self.points(),
                         [self._point_errors((a, 1), 'location_error_m') for a in self.alphas],
                         self.tolerance_m)

    def table3(self) -> RateTable:
        """Return Table 3: location error per test point for each beta (alpha = 1)."""
        return RateTable('Table 3: location error (m) per test point, view downsampling '
                         'beta (alpha = 1)', 'beta', list(self.betas), self.points(),
                         [self._point_errors((1, b), 'location_error_m') for b in self.betas],
                         self.tolerance_m)

    def table4(self) -> Optional[DirectionTable]:
        """Return Table 4: mean direction error per (alpha, beta); None without the grid."""
        done = set(self.reports) | set(self.failed)
        if not all((a, b) in done for a in self.alphas for b in self.betas):
            return None
        return DirectionTable('Table 4: mean direction error (deg) over the test points',
                              list(self.alphas), list(self.betas),
                              [[self._point_errors((a, b), 'direction_error_deg')
                                for b in self.betas] for a in self.alphas], self.tolerance_deg)

    def to_text(self) -> str:
        """Return the three tables as text."""
        tables = [self.table2(), self.table3(), self.table4()]
        return '\n\n'.join(t.to_text() for t in tables if t is not None)

    def to_json(self) -> Dict[str, Any]:
        """Return the tables, the maps and each map's summary as JSON-ready values."""
        t4 = self.table4()
        return {'alphas': self.alphas, 'betas': self.betas,
                'table2': self.table2().to_json(), 'table3': self.table3().to_json(),
                'table4': t4.to_json() if t4 is not None else None,
                'maps': {f'{a},{b}': m for (a, b), m in self.maps.items()},
                'failed': {f'{a},{b}': why for (a, b), why in self.failed.items()},
                'summaries': {f'{a},{b}': r.summary() for (a, b), r in self.reports.items()}}


def run_density(inputs: PathLike, alphas: Sequence[int], betas: Sequence[int],
                queries_csv: Optional[PathLike] = None, out_dir: Optional[PathLike] = None, *,
                map_root: Optional[PathLike] = None,
                map_options: Optional[Dict[str, Any]] = None,
                config: Optional[LocalizerConfig] = None, max_points: int = 0,
                per_point: int = 0, grid: bool = True, tolerance_m: float = DEFAULT_TOLERANCE_M,
                tolerance_deg: float = DEFAULT_TOLERANCE_DEG,
                progress: Progress = None) -> DensityResult:
    """
    Build the maps of every needed (alpha, beta), evaluate the queries on each, tabulate.

    :param queries_csv: the query set (default: a site's ``queries/queries.csv``).
    :param out_dir: write ``density.json``, ``tables.txt`` and each map's evaluation
        (``a{alpha}_b{beta}/``) there.
    :param map_root: where the maps are built and cached (default ``out_dir/maps``).
    :param grid: also build every (alpha, beta) pair for Table 4.
    :raises EvalError: bad rates, inputs, queries or maps.
    """
    alphas, betas = _rates('alpha', alphas), _rates('beta', betas)
    queries = Path(queries_csv) if queries_csv else site_queries_csv(inputs)
    if queries is None:
        raise EvalError(f'{inputs}: no query set; give --queries CSV')
    if not is_site_dir(inputs):
        recorded_build_options(inputs)  # fail now, not after the first builds
    root = map_root or (Path(out_dir) / 'maps' if out_dir is not None else None)
    if root is None:
        raise EvalError('run_density needs out_dir or map_root for the rebuilt maps')
    reports: Dict[Combo, EvalReport] = {}
    maps: Dict[Combo, str] = {}
    failed: Dict[Combo, str] = {}
    combos = density_combos(alphas, betas, grid)
    for k, (a, b) in enumerate(combos, 1):
        if progress:
            progress(f'map {k}/{len(combos)}: alpha {a}, beta {b}')
        try:
            map_dir = build_density_map(inputs, a, b, root, map_options)
        except ModelError as exc:
            raise EvalError(f'{inputs}: {exc}') from None
        except ValueError as exc:  # MappingError, MapError and the stage errors
            LOG.warning('no map for alpha=%d beta=%d: %s', a, b, exc)
            failed[(a, b)] = str(exc)
            continue
        maps[(a, b)] = str(map_dir)
        sub = Path(out_dir) / f'a{a}_b{b}' if out_dir is not None else None
        reports[(a, b)] = evaluate_queries(map_dir, queries, sub, config, max_points=max_points,
                                           per_point=per_point, heatmap=False)
    if not reports:
        raise EvalError(f'{inputs}: no map could be built: {next(iter(failed.values()))}')
    result = DensityResult(alphas, betas, reports, maps, failed, tolerance_m, tolerance_deg)
    if out_dir is not None:
        atomic_write_text(Path(out_dir) / 'density.json', json.dumps(result.to_json(), indent=1))
        atomic_write_text(Path(out_dir) / 'tables.txt', result.to_text() + '\n')
    return result


def _rates(name: str, values: Sequence[int]) -> List[int]:
    rates = [int(v) for v in values]
    if not rates or any(r < 1 for r in rates):
        raise EvalError(f'{name}: give one or more rates >= 1, got {list(values)}')
    return list(dict.fromkeys(rates))
