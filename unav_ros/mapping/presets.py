"""
Named build configurations of the mapping pipeline (hloc-style): ``unav map build --preset``.

A preset is a set of :class:`~unav_ros.mapping.config.MapConfig` options; options
given explicitly override it. ``default`` is what ``MapConfig`` holds without
any option; the tests, the demo and the benchmarks name the preset they build.
"""

from typing import Any, Dict

from unav_ros.mapping.config import MapConfig

PRESETS: Dict[str, Dict[str, Any]] = {
    # ORB, 6 views per panorama, a small vocabulary, mutual NN over the most parallel views
    # of the 4 nearest frames: a map of the small synthetic building in about 15 s. The
    # tests' map; localization on it is coarse (no learned features).
    'quick': {
        'theta_deg': 60.0, 'extractor': 'orb', 'extractor_conf': {'max_keypoints': 512},
        'global_conf': {'num_clusters': 16, 'max_fit_descriptors': 20000,
                        'kmeans_iterations': 10},
        'pairing': 'parallel', 'pair_neighbours': 4, 'matcher': 'mnn',
        'pair_matching': 'matcher'},
    # XFeat, a view every 30 degrees, pairs by co-visibility of the floor plan's walls,
    # matched by mutual nearest descriptors along the known poses' epipolar lines.
    'default': {},
    # the pipeline before co-visible pairs: LighterGlue over the most parallel views of the
    # 6 nearest frames. 7x slower than the default; with landmarks seen through walls
    # dropped (every preset) the two place about as many photos within 1 m (small
    # building seeds 0-2: 30, -, 26 of 30 against the default's 29, 28, 25); the accuracy
    # map of the tests, the closed-loop demo and trials
    'accurate': {'pairing': 'parallel', 'pair_matching': 'matcher'},
}

PRESET_HELP = {
    'quick': 'ORB, 6 views per panorama, mutual NN: for tests and trying things',
    'default': 'XFeat, 12 views per panorama, co-visible pairs, guided matching',
    'accurate': 'LighterGlue over parallel pairs, the pipeline before (about 7x slower)',
}


def preset_options(name: str) -> Dict[str, Any]:
    """Return a copy of a preset's options; a ValueError names the presets for a wrong name."""
    if name not in PRESETS:
        raise ValueError(f'unknown preset {name!r}; presets: {", ".join(PRESETS)}')
    return {k: (dict(v) if isinstance(v, dict) else v) for k, v in PRESETS[name].items()}


def check_presets() -> None:
    """Raise if a preset names an option MapConfig does not have (a test calls this)."""
    known = set(MapConfig.__dataclass_fields__)
    for name, options in PRESETS.items():
        unknown = set(options) - known
        if unknown:
            raise ValueError(f'preset {name!r}: unknown options {sorted(unknown)}')
