"""``unav bench mapping``: one variant built and measured, with progress (bench.mapping)."""

import pytest

from unav_ros.bench.mapping import bench_variant, format_table, parse_variant


@pytest.mark.slow   # builds a map of the small site
def test_a_variant_reports_stages_landmarks_and_accuracy_and_shows_progress(small_site, capfd):
    """The quick preset, overridden: its stages timed, landmarks counted, photos localized."""
    name, overrides = parse_variant('quick[pair_neighbours=3]')
    assert (name, overrides) == ('quick', {'pair_neighbours': 3})
    row = bench_variant(small_site, name, overrides, repeat=1, limit=3)
    err = capfd.readouterr().err
    lines = err.splitlines()
    for stage in ('views', 'matches', 'landmarks', 'occluded', 'plan_landmarks'):
        # every stage reports its end (a line in tqdm's format), no silent build
        assert any(line.startswith(f'{stage}: 100%') for line in lines), err[-2000:]
    assert row['views'] > 0 and row['pairs'] > 0
    assert all(row['stage_s'][s] > 0 for s in ('views', 'matches', 'landmarks'))
    assert row['peak_mb'] > 0
    assert row['occluded'] > 0                          # the ORB map has some behind walls
    assert row['triangulated'] > 100
    assert row['per_view_all']['median'] >= row['per_view_triangulated']['median']
    assert row['success'].endswith('/3')
    row['site'], row['variant'] = 'small seed 0', 'quick[pair_neighbours=3]'
    table = format_table([row])
    assert 'through walls' in table and 'quick[pair_neighbours=3]' in table


def test_a_bad_variant_names_what_is_wrong():
    """An unknown preset or an unclosed bracket is refused before any build."""
    with pytest.raises(ValueError, match='unknown preset'):
        parse_variant('fastest')
    with pytest.raises(ValueError, match='brackets'):
        parse_variant('quick[theta_deg=60')
