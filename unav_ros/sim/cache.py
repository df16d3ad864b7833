"""A directory of generated sites reused between runs, keyed by seed, size, config and version."""

import logging
import os
from pathlib import Path
import re
import shutil
from typing import Optional, Union

from unav_ros.sim.generate import generate_site
from unav_ros.sim.options import make_options
from unav_ros.sim.version import code_version

LOG = logging.getLogger(__name__)
CACHE_ENV = 'UNAV_SIM_CACHE'


def cached_site(root: Optional[Union[str, Path]] = None, seed: int = 0,
                size: str = 'small', config: str = 'default') -> Path:
    """
    Path of the site for (seed, size, config), generated into ``root`` unless already there.

    ``root`` defaults to ``$UNAV_SIM_CACHE``; ``config`` names one of
    :data:`unav_ros.sim.options.CONFIGS`. The entry is
    ``site-{size}-seed{seed}-{version}`` for the default config and
    ``site-{size}-seed{seed}-{config}-{version}`` for others. The name carries
    the generator's code version, so a changed generator never serves a stale
    site (entries of other versions for the same seed, size and config are
    removed once the new one is complete); the entry appears atomically (see
    :func:`generate_site`), so an interrupted run leaves nothing half-written.
    """
    root = root if root is not None else os.environ.get(CACHE_ENV)
    if not root:
        raise ValueError(f'cached_site needs a directory (argument or ${CACHE_ENV})')
    options = make_options(config)  # ValueError for an unknown config
    prefix = f'site-{size}-seed{seed}-' + ('' if config == 'default' else f'{config}-')
    entry = Path(root) / f'{prefix}{code_version()}'
    if (entry / 'site.json').is_file():
        LOG.debug('reusing cached site %s', entry)
        return entry
    LOG.info('generating %s site (seed %d, config %s) into %s', size, seed, config, entry)
    generate_site(entry, seed=seed, size=size, options=options, config=config)
    own = re.compile(re.escape(prefix) + r'[0-9a-f]{12}')
    for stale in Path(root).glob(f'{prefix}*'):
        if stale != entry and own.fullmatch(stale.name) and (stale / 'site.json').is_file():
            LOG.info('removing stale cached site %s', stale)
            shutil.rmtree(stale, ignore_errors=True)
    return entry
