"""The map build's work cache, its progress output and its presets."""

import argparse
import io

import numpy as np
import pytest

from unav_ros.mapfile import load_map
from unav_ros.mapping.cli import add_arguments, config_from_args
from unav_ros.mapping.pipeline import build_map
from unav_ros.mapping.presets import check_presets, preset_options, PRESETS
from unav_ros.mapping.sim_maps import site_map_config
from unav_ros.progress import StageProgress

# the quick preset's models, with the default preset's pairs and matching (the code paths
# the cache keys), on every second frame: a build of a few seconds
OPTIONS = {**preset_options('quick'), 'pairing': 'covisible', 'pair_matching': 'guided',
           'frame_step': 2}
STOP_AFTER = 25


def _stop_in_matches(stage: str, done: int, total: int) -> None:
    """Progress callback that interrupts the build like Ctrl-C after STOP_AFTER pairs."""
    if stage == 'matches' and done >= STOP_AFTER:
        raise KeyboardInterrupt


@pytest.mark.slow   # builds a map of the small site
def test_a_resumed_build_equals_an_uninterrupted_one_and_repeats_no_work(small_site, tmp_path):
    """Killed in the matches stage, the build resumes from its cache to the same map."""
    out = io.StringIO()
    plain = build_map(site_map_config(small_site, tmp_path / 'plain', cache=False, **OPTIONS),
                      StageProgress(stream=out, interval_s=0.0))
    assert plain['cache']['dir'] is None and plain['cache']['matches']['reused'] == 0
    text = out.getvalue()
    for stage in plain['stages']:                    # every stage speaks on a non-terminal
        assert f'{stage["stage"]}: 100%' in text
    assert 'it/s' in text or 's/it' in text          # with a rate

    config = site_map_config(small_site, tmp_path / 'map', **OPTIONS)
    with pytest.raises(KeyboardInterrupt):
        build_map(config, _stop_in_matches)
    assert not (tmp_path / 'map' / 'map.json').exists()
    resumed = build_map(config)
    frames = resumed['frames']['used']
    pairs = resumed['landmarks']['pairs']
    assert pairs > STOP_AFTER
    cache = resumed['cache']
    assert cache['dir'] == str(tmp_path / 'map.cache')
    assert cache['features'] == {'reused': frames, 'computed': 0}
    assert cache['global'] == {'reused': 1, 'computed': 0}
    assert cache['matches'] == {'reused': STOP_AFTER, 'computed': pairs - STOP_AFTER}
    assert cache['landmarks'] == {'reused': 0, 'computed': 1}

    a, b = load_map(tmp_path / 'plain', with_features=True), load_map(tmp_path / 'map',
                                                                      with_features=True)
    assert resumed['landmarks']['count'] == plain['landmarks']['count'] > 100
    np.testing.assert_allclose(a.landmarks_xyz, b.landmarks_xyz, atol=1e-9)
    np.testing.assert_array_equal(a.global_descriptors, b.global_descriptors)
    for i in range(len(a.views)):
        np.testing.assert_array_equal(a.features[i].landmark_ids, b.features[i].landmark_ids)

    again = build_map(config)                        # e.g. after editing destinations
    assert again['cache']['matches'] == {'reused': pairs, 'computed': 0}
    assert again['cache']['features']['computed'] == 0
    assert again['cache']['landmarks'] == {'reused': 1, 'computed': 0}
    assert again['landmarks']['count'] == plain['landmarks']['count']


@pytest.mark.slow   # builds a map of the small site
def test_a_changed_matching_option_recomputes_the_matches_only(small_site, tmp_path):
    """The features are reused when only the matching changes; a damaged entry is redone."""
    config = site_map_config(small_site, tmp_path / 'map', **OPTIONS)
    first = build_map(config)
    entry = sorted((tmp_path / 'map.cache' / 'features').glob('*.npz'))[0]
    entry.write_bytes(b'not a zip file')
    config.guided_ratio = 0.8
    second = build_map(config)
    assert second['cache']['features'] == {'reused': first['frames']['used'] - 1,
                                           'computed': 1}
    assert second['cache']['matches']['reused'] == 0
    assert second['landmarks']['count'] != first['landmarks']['count']


def _parse(*argv):
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser.parse_args(['build', '--frames', 'f', '--out', 'o', *argv])


def test_presets_are_valid_listed_and_overridden_by_explicit_options(capsys):
    """Every preset names real options; --help lists them; an explicit option wins."""
    check_presets()
    assert set(PRESETS) == {'quick', 'default', 'accurate'}
    with pytest.raises(SystemExit):
        _parse('--help')
    help_text = capsys.readouterr().out
    for name in PRESETS:
        assert name in help_text
    quick = config_from_args(_parse('--preset', 'quick', '--theta', '90'))
    assert (quick.extractor, quick.theta_deg, quick.pairing) == ('orb', 90.0, 'parallel')
    default = config_from_args(_parse())
    assert (default.extractor, default.theta_deg, default.pairing, default.pair_matching) == \
        ('xfeat', 30.0, 'covisible', 'guided')
    assert config_from_args(_parse('--preset', 'accurate')).pair_matching == 'matcher'
    with pytest.raises(SystemExit):
        _parse('--preset', 'fastest')
    with pytest.raises(ValueError, match='presets: quick, default, accurate'):
        preset_options('fastest')


def test_device_and_runtime_reach_only_the_models_that_take_them():
    """--device / --runtime fill a model's conf where it has the key and the conf lacks it."""
    from unav_ros.mapping.pipeline import _runtime_conf
    from unav_ros.models import EXTRACTORS, MATCHERS
    assert _runtime_conf(EXTRACTORS, 'xfeat', {}, 'cuda', 'onnxruntime') == \
        {'device': 'cuda', 'runtime': 'onnxruntime'}
    assert _runtime_conf(EXTRACTORS, 'orb', {}, 'cuda', 'onnxruntime') == {}
    assert _runtime_conf(MATCHERS, 'mnn', {}, 'cuda', '') == {}
    assert _runtime_conf(MATCHERS, 'lighterglue', {'device': 'cpu'}, 'cuda', '') == \
        {'device': 'cpu'}
    assert config_from_args(_parse('--device', 'cuda', '--runtime', 'onnxruntime')).device == \
        'cuda'
