"""
unav eval density on the small building: 3 alphas x 3 betas, rebuilt maps, Tables 2-4.

Kept cheap: Tables 2 and 3 over alpha 1, 8, 16 and beta 1, 2, 3 (five maps, the dense one
is the shared ``small_map``), Table 4 over the (alpha, beta) grid of 1, 16 x 1, 3 (one
more map), three test points with one image each, fewer retrieval candidates.
"""

import json

import pytest
from unav_ros.cli import main
from unav_ros.evaluation import run_density
from unav_ros.evaluation.density import build_density_map
from unav_ros.evaluation.tables import p_statistic
from unav_ros.localization import LocalizerConfig
from unav_ros.mapfile import load_map
from unav_ros.mapping.presets import preset_options

ALPHAS = [1, 8, 16]
BETAS = [1, 2, 3]
FAST = LocalizerConfig(top_k=5, k_step=5, k_max=10)


@pytest.fixture(scope='module')
def density(small_site, small_map, tmp_path_factory):
    """Run Tables 2 and 3 on 3 test points (one image each), maps cached beside small_map."""
    out = tmp_path_factory.mktemp('density')
    result = run_density(small_site, ALPHAS, BETAS, out_dir=out, map_root=small_map.parent,
                         map_options=preset_options('quick'), config=FAST, max_points=3,
                         per_point=1, grid=False)
    return result, out


@pytest.fixture(scope='module')
def grid(density, small_site, small_map, tmp_path_factory):
    """Run the (alpha, beta) grid 1, 16 x 1, 3 for Table 4 (three of its maps are built)."""
    out = tmp_path_factory.mktemp('density_grid')
    return run_density(small_site, [1, 16], [1, 3], out_dir=out, map_root=small_map.parent,
                       map_options=preset_options('quick'), config=FAST, max_points=3,
                       per_point=1), out


def test_maps_are_thinned_by_alpha_and_beta(density, grid, small_map, small_site):
    result, _ = density
    assert len(result.maps) == 5 and not result.failed
    dense = load_map(small_map, with_features=False).views
    # the dense map is cached_map's, as the shared fixture's (the same unless code changed)
    assert len(load_map(result.maps[(1, 1)], with_features=False).views) == len(dense)
    frames = sorted(set(dense.frames))
    per_frame = len(dense) / len(frames)
    for (a, b), path in {**result.maps, **grid[0].maps}.items():
        views = load_map(path, with_features=False).views
        kept = sorted(set(views.frames))
        assert kept == frames[::a]  # every alpha-th mapping frame
        # every beta-th view of a frame (6 per frame in the test options, a few ORB drops)
        assert len(views) / len(kept) == pytest.approx(per_frame / b, rel=0.2)
    assert grid[0].maps[(16, 1)] == result.maps[(16, 1)]  # built once, then reused
    assert str(build_density_map(small_site, 1, 2, small_map.parent,
                                 preset_options('quick'))) == \
        result.maps[(1, 2)]


def test_tables_hold_each_maps_point_errors(density, grid):
    result, out = density
    points = result.points()
    assert len(points) == 3
    t2, t3 = result.table2(), result.table3()
    assert result.table4() is None  # no grid
    assert t2.rates == ALPHAS and t3.rates == BETAS
    for i, a in enumerate(ALPHAS):
        rows = {r['point']: r for r in result.reports[(a, 1)].points()}
        assert t2.errors[i] == [rows[p]['location_error_m'] for p in points]
        assert t2.row_p()[i] == p_statistic(t2.errors[i], t2.tolerance_m)
    for i, b in enumerate(BETAS):
        rows = {r['point']: r for r in result.reports[(1, b)].points()}
        assert t3.errors[i] == [rows[p]['location_error_m'] for p in points]
    saved = json.loads((out / 'density.json').read_text())
    assert saved['table2']['p'] == t2.row_p() and saved['table3']['p_table'] == t3.p()
    assert (out / 'a8_b1' / 'samples.csv').is_file()
    g, g_out = grid
    t4 = g.table4()
    for i, a in enumerate([1, 16]):
        for j, b in enumerate([1, 3]):
            rows = [r['direction_error_deg'] for r in g.reports[(a, b)].points()]
            assert t4.errors[i][j] == rows
            mean = t4.means()[i][j]
            assert mean is None if None in rows else mean == pytest.approx(sum(rows) / 3)
    assert t4.cell_p()[1][1] == p_statistic(t4.errors[1][1], t4.tolerance_deg)
    text = (g_out / 'tables.txt').read_text()
    assert 'Table 2' in text and 'Table 3' in text and 'Table 4' in text


def test_cli_reuses_the_maps(grid, small_site, small_map, tmp_path, capsys):
    assert main(['eval', 'density', '--map-inputs', str(small_site), '--alpha', '1,16',
                 '--beta', '1,3', '--quick', '--maps', str(small_map.parent), '--points', '1',
                 '--per-point', '1', '--no-grid', '--out', str(tmp_path / 'd'),
                 '--top-k', '5', '--k-max', '10', '--set', 'k_step=5']) == 0
    text = capsys.readouterr().out
    assert 'Table 2' in text and 'Table 3' in text and 'Table 4' not in text
    queries = small_site / 'queries' / 'queries.csv'
    assert main(['eval', 'density', '--map-inputs', str(tmp_path), '--queries', str(queries),
                 '--out', str(tmp_path / 'e')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'not a site or map directory' in err[0]
    assert main(['eval', 'density', '--map-inputs', str(tmp_path), '--out',
                 str(tmp_path / 'e')]) == 2
    assert 'no query set; give --queries' in capsys.readouterr().err
