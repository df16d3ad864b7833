"""
Maps of synthetic sites (``unav_ros.sim``): the build options, and a build cache.

:func:`site_map_config` maps a generated site onto :class:`MapConfig` the way a
map-maker would: the TUM trajectory as poses, a few frames clicked on the floor
plan as correspondences (taken from the site's ``poses.csv``), the site's
destinations. :func:`cached_map` builds such a map once per code version, preset
and options under a cache directory (tests: ``$UNAV_MAP_CACHE``): the tests' map
is preset ``quick``, the accuracy map ``accurate``.
"""

import csv
import hashlib
import json
import logging
import os
from pathlib import Path
import shutil
import tempfile
from typing import Any, Dict, Optional, Union

from unav_ros.mapping.config import MapConfig
from unav_ros.mapping.pipeline import build_map
from unav_ros.mapping.presets import preset_options
from unav_ros.progress import StageProgress

LOG = logging.getLogger(__name__)

CACHE_ENV = 'UNAV_MAP_CACHE'


def write_site_correspondences(site_dir: Path, path: Path, every: int = 10) -> Path:
    """Write ``frame,x_px,y_px`` pairs for every ``every``-th mapping frame of a site."""
    text = (Path(site_dir) / 'mapping' / 'poses.csv').read_text(encoding='utf-8')
    rows = list(csv.DictReader(text.splitlines()))
    lines = ['frame,x_px,y_px'] + [f'{Path(r["name"]).stem},{r["x_px"]},{r["y_px"]}'
                                   for r in rows[::max(1, every)]]
    Path(path).write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return Path(path)


def site_map_config(site_dir: Union[str, Path], out: Union[str, Path],
                    correspondences: Optional[Path] = None, **options: Any) -> MapConfig:
    """Return the build options of a site's map (TUM poses + frame correspondences)."""
    site = Path(site_dir)
    meta = json.loads((site / 'site.json').read_text(encoding='utf-8'))
    if correspondences is None:
        correspondences = write_site_correspondences(site, Path(out).parent /
                                                     f'{Path(out).name}.correspondences.csv')
    return MapConfig(out=Path(out), frames=site / 'mapping', floorplan=site / 'floorplan.png',
                     meters_per_pixel=float(meta['meters_per_pixel']),
                     poses=site / meta['mapping']['trajectory'], correspondences=correspondences,
                     destinations=site / 'site.json', site=f'sim seed {meta["seed"]}',
                     floor='1', **options)


def code_version() -> str:
    """
    Hash of the code a built map depends on (mapping, map format, models, cameras).

    Of :mod:`unav_ros.navigation` only what the map build runs (the navigable graph
    and its wall index): guidance, wording and route planning run on a loaded map, so
    changing them must not rebuild every cached map (13 minutes each).
    """
    pkg = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    navigation = [pkg / 'navigation' / f'{name}.py'
                  for name in ('distance_field', 'graph', 'segments')]
    sources = (sorted((pkg / 'mapping').glob('*.py')) + sorted((pkg / 'models').glob('*.py'))
               + navigation + [pkg / 'mapfile.py', pkg / 'cameras.py', pkg / 'geometry.py'])
    for path in sources:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def map_summary(map_dir: Union[str, Path]) -> Dict[str, Any]:
    """Return the build summary that :func:`cached_map` kept beside a map."""
    return json.loads(Path(f'{Path(map_dir)}.summary.json').read_text(encoding='utf-8'))


def cached_map(site_dir: Union[str, Path], root: Optional[Union[str, Path]] = None,
               preset: str = 'default', **options: Any) -> Path:
    """
    Return the map directory of a site, built into ``root`` unless already there.

    Built with the named preset (:mod:`unav_ros.mapping.presets`), ``options``
    overriding it. The entry's name hashes the site, the resolved options and
    :func:`code_version`; it appears atomically (built in a temporary sibling, then
    renamed). The build logs its progress (logger ``unav_ros.mapping.sim_maps``).
    """
    options = {**preset_options(preset), **options}
    root = root if root is not None else os.environ.get(CACHE_ENV)
    if not root:
        raise ValueError(f'cached_map needs a directory (argument or ${CACHE_ENV})')
    site = Path(site_dir).resolve()
    key = hashlib.sha256(json.dumps([site.name, options, code_version()], sort_keys=True,
                                    default=str).encode()).hexdigest()[:12]
    entry = Path(root) / f'map-{site.name}-{key}'
    if (entry / 'map.json').is_file():
        LOG.debug('reusing cached map %s', entry)
        return entry
    Path(root).mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f'.{entry.name}.tmp-', dir=root))
    try:
        progress = StageProgress(write=lambda line: LOG.info('%s: %s', entry.name, line))
        summary = build_map(site_map_config(site, tmp / 'map', cache=False, **options),
                            progress)
        Path(f'{entry}.summary.json').write_text(json.dumps(summary, indent=1))
        try:
            os.replace(tmp / 'map', entry)
        except OSError:
            if not (entry / 'map.json').is_file():  # else another process built it first
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    LOG.info('built map %s', entry)
    return entry
