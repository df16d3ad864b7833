"""The harder synthetic building: each option changes what it says, the default changes nothing."""

import argparse
import csv
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from unav_ros.sim import cached_site, load_site, render
from unav_ros.sim.cli import add_arguments, options_from_args
from unav_ros.sim.floorplan import draw_floorplan
from unav_ros.sim.furniture import Box, GRAPH_CLEARANCE_M, points_box_distance, sample_segments
from unav_ros.sim.layout import generate_layout, OUTSIDE
from unav_ros.sim.options import CONFIGS, make_options, SimOptions
from unav_ros.sim.textures import build_world, lookalike_rooms, plain_sides, side_key
from unav_ros.sim.trajectories import mapping_poses

PLAIN_STD = 2.5  # grey levels: a plain wall's texture is below, every textured one above
TEXTURED_STD = 3.5


@pytest.fixture(scope='module')
def hard_site(tmp_path_factory) -> Path:
    """
    Generate the hard small seed-0 site with ``cached_site`` into a fresh root.

    The root holds a finished default entry and an old hard entry first: the
    hard one is stale and must go, the default one must stay.
    """
    root = tmp_path_factory.mktemp('sim_hard')
    for name in ('site-small-seed0-000000000000', 'site-small-seed0-hard-000000000000'):
        (root / name).mkdir()
        (root / name / 'site.json').write_text('{}')
    site = cached_site(root, seed=0, size='small', config='hard')
    assert (root / 'site-small-seed0-000000000000').is_dir()
    assert not (root / 'site-small-seed0-hard-000000000000').exists()
    return site


@pytest.fixture(scope='module')
def layout():
    """Layout of the small seed-0 building."""
    return generate_layout(0, 'small')


def _rows(path: Path):
    with open(path, newline='') as f:
        return list(csv.DictReader(f))


def _wall_std(grey, world, layout, wall, side) -> float:
    """Grey-level std of a wall side's atlas strip, 0.3-2.0 m high, 0.15 m from its ends."""
    x, y = (world.strip_origin[wall.index, side] + 0.5).astype(int)
    w = int(math.ceil(wall.length_m * 100))
    h = int(round(layout.spec.wall_height_m * 100))
    return float(grey[y + h - 200:y + h - 30, x + 15:x + w - 15].std())


def _strip(world, layout, wall, side) -> np.ndarray:
    x, y = (world.strip_origin[wall.index, side] + 0.5).astype(int)
    w = int(math.ceil(wall.length_m * 100))
    h = int(round(layout.spec.wall_height_m * 100))
    return world.atlas_levels[0][y:y + h, x:x + w]


def test_default_options_are_the_original_building(layout):
    """Explicit ``SimOptions()`` gives the same textures and poses as no options."""
    a, b = build_world(layout, 0), build_world(layout, 0, SimOptions())
    assert a.atlas_levels[0].shape == b.atlas_levels[0].shape
    assert np.array_equal(a.atlas_levels[0], b.atlas_levels[0])
    assert np.array_equal(a.p0, b.p0) and len(a.p0) == len(layout.walls)
    old = mapping_poses(layout, np.random.default_rng([0, 11]), 3.5)
    new = mapping_poses(layout, np.random.default_rng([0, 11]), 3.5, room_panoramas=None,
                        room_rng=np.random.default_rng(5), obstacles=())
    assert old == new
    assert CONFIGS['default'] == SimOptions() == SimOptions.from_dict(SimOptions().to_dict())
    assert SimOptions.from_dict({}) == SimOptions()


def test_plain_walls_have_low_texture(layout):
    """The plain share of the wall length is flat paint; the default building has none."""
    options = SimOptions(plain_wall_share=0.6)
    world = build_world(layout, 0, options)
    default = build_world(layout, 0)
    plain = plain_sides(layout, 0, 0.6)
    grey, grey_default = (cv2.cvtColor(w.atlas_levels[0], cv2.COLOR_BGR2GRAY).astype(np.float64)
                          for w in (world, default))
    total = plain_len = 0.0
    plain_std, textured_std, default_std = [], [], []
    for wall in layout.walls:
        for side, space in ((0, wall.left), (1, wall.right)):
            if space == OUTSIDE:
                continue
            total += wall.length_m
            plain_len += wall.length_m * ((wall.index, side) in plain)
            if wall.door >= 0 or wall.length_m < 0.8:
                continue
            std = _wall_std(grey, world, layout, wall, side)
            (plain_std if (wall.index, side) in plain else textured_std).append(std)
            default_std.append(_wall_std(grey_default, default, layout, wall, side))
    assert 0.6 <= plain_len / total <= 0.7
    assert len(plain_std) >= 20 and max(plain_std) < PLAIN_STD
    assert min(textured_std) > TEXTURED_STD and min(default_std) > TEXTURED_STD
    assert not plain_sides(layout, 0, 0.0)


def test_lookalike_rooms_share_textures(layout):
    """Sides in the same place of look-alike rooms have identical textures; others differ."""
    options = SimOptions(lookalike_pairs=2)
    world = build_world(layout, 0, options)
    pairs = lookalike_rooms(layout, 0, 2)
    assert len(pairs) == 2 and len({r for p in pairs for r in p}) == 4
    twins = {b: a for a, b in pairs}
    for a, b in pairs:
        sa, sb = layout.spaces[a].rects[0], layout.spaces[b].rects[0]
        assert math.isclose(sa[2] - sa[0], sb[2] - sb[0]) and math.isclose(sa[3] - sa[1],
                                                                           sb[3] - sb[1])
        sides = {}
        for wall in layout.walls:
            for side, space in ((0, wall.left), (1, wall.right)):
                if space in (a, b):
                    sides.setdefault(side_key(layout, wall, side, twins), []).append(
                        (space, wall, side))
        same = [v for v in sides.values() if len({s for s, _, _ in v}) == 2]
        assert len(same) >= 2  # at least the far wall and a side wall
        for (_, wa, ka), (_, wb, kb) in same:
            assert np.array_equal(_strip(world, layout, wa, ka), _strip(world, layout, wb, kb))
    # Without the option the same sides differ.
    plain = build_world(layout, 0)
    (_, wa, ka), (_, wb, kb) = same[0]
    assert not np.array_equal(_strip(plain, layout, wa, ka), _strip(plain, layout, wb, kb))


def _nearest_pano(site, xy):
    poses = site.table('mapping')
    pts = site.frame.px_to_m(np.array([[p['x_px'], p['y_px']] for p in poses]))
    return float(np.min(np.linalg.norm(pts - np.asarray(xy), axis=1))), pts


def test_hard_site_sparse_mapping_and_far_queries(hard_site, layout):
    """Every room has 1-3 panoramas, corridors fewer; each test point is 1-3 m from one."""
    site = load_site(hard_site)
    assert site.config == 'hard' and site.sim_options == CONFIGS['hard']
    meta = json.loads((hard_site / 'site.json').read_text())
    assert meta['options']['room_panoramas'] == [1, 3] and meta['config'] == 'hard'
    _, pts = _nearest_pano(site, (0.0, 0.0))
    counts = []
    for space in layout.spaces:
        if space.kind != 'room':
            continue
        x0, y0, x1, y1 = space.rects[0]
        counts.append(int(np.sum((pts[:, 0] > x0) & (pts[:, 0] < x1)
                                 & (pts[:, 1] > y0) & (pts[:, 1] < y1))))
    assert min(counts) >= 1 and max(counts) <= 3 and len(set(counts)) >= 2, counts
    default = mapping_poses(layout, np.random.default_rng(0), 3.5)
    corridor = [p for p in default if _in_corridor(layout, p)]
    assert len(pts) - sum(counts) < len(corridor)
    for tp in meta['queries']['test_points']:
        d, _ = _nearest_pano(site, (tp['x_m'], tp['y_m']))
        assert 1.0 - 1e-6 <= d <= 3.0 + 1e-6, d
    assert len(meta['queries']['test_points']) == 10


def _in_corridor(layout, p) -> bool:
    return any(r[0] < p.x_m < r[2] and r[1] < p.y_m < r[3] for r in layout.spaces[0].rects)


def _clean(site, row):
    xy = (row['x_px'], row['y_px'])
    return site.render_perspective(*xy, row['heading_deg'], row['fov_deg'], int(row['width']),
                                   int(row['height']), row['height_m'])


def test_hard_site_lighting_differs_as_recorded(hard_site):
    """Query and walk photos are the clean render times the recorded gain and white balance."""
    site = load_site(hard_site)
    queries = site.table('queries')
    assert {'gain', 'noise_sigma', 'wb_b', 'wb_g', 'wb_r'} <= set(queries[0])
    ratios = []
    for row in queries[::3]:
        img = cv2.imread(str(row['path'])).astype(np.float64)
        clean = _clean(site, row).astype(np.float64)
        ok = (clean.max(axis=2) * row['gain'] * max(row['wb_b'], row['wb_r']) < 240)
        measured = img[ok].mean(axis=0) / clean[ok].mean(axis=0)
        expected = row['gain'] * np.array([row['wb_b'], row['wb_g'], row['wb_r']])
        np.testing.assert_allclose(measured, expected, rtol=0.04)
        noise = (img[ok] - clean[ok] * expected).std()
        assert noise > 0.7 * row['noise_sigma']
        ratios.append(expected)
    ratios = np.array(ratios)
    assert np.ptp(ratios[:, 0] / ratios[:, 1]) > 0.1 and np.ptp(ratios[:, 1]) > 0.3
    walk = site.table('walk')
    light = site.meta['walk']['lighting']
    assert walk[0]['gain'] == light['gain'] and walk[0]['wb_r'] == light['white_balance_bgr'][2]
    row = walk[len(walk) // 2]
    img = cv2.imread(str(row['path'])).astype(np.float64)
    clean = _clean(site, row).astype(np.float64)
    ok = clean.max(axis=2) * row['gain'] * 1.25 < 240
    np.testing.assert_allclose(img[ok].mean(axis=0) / clean[ok].mean(axis=0),
                               row['gain'] * np.array([row['wb_b'], 1.0, row['wb_r']]),
                               rtol=0.04)


def test_hard_site_furniture(hard_site, layout):
    """Boxes stand in rooms, clear of the paths and cameras, and show in renders."""
    site = load_site(hard_site)
    boxes = [Box(b['x0_m'], b['y0_m'], b['x1_m'], b['y1_m'], b['height_m'], b['space'],
                 b['kind']) for b in site.meta['furniture']]
    assert len(boxes) >= 10 and {b.kind for b in boxes} == {'cabinet', 'wardrobe', 'shelf'}
    graph = sample_segments([(layout.nodes[a], layout.nodes[b]) for a, b in layout.edges], 0.01)
    _, panos = _nearest_pano(site, (0.0, 0.0))
    tests = np.array([[t['x_m'], t['y_m']] for t in site.meta['queries']['test_points']])
    walk = np.array([[r['x_m'], r['y_m']] for r in site.table('walk')])
    destinations = np.array([[d['x_m'], d['y_m']] for d in site.destinations])
    doors = np.array([[d['x_m'], d['y_m']] for d in site.doors])
    for box in boxes:
        x0, y0, x1, y1 = layout.spaces[box.space].rects[0]
        assert x0 < box.x0 < box.x1 < x1 and y0 < box.y0 < box.y1 < y1
        assert points_box_distance(graph, box) >= GRAPH_CLEARANCE_M - 0.01
        assert points_box_distance(destinations, box) >= GRAPH_CLEARANCE_M
        assert points_box_distance(walk, box) >= GRAPH_CLEARANCE_M - 0.01
        assert points_box_distance(doors, box) >= 1.0
        assert points_box_distance(panos, box) >= 0.5
        assert points_box_distance(tests, box) >= 0.6
    # A view from a box's room towards its centre sees the box in front of the wall.
    world = site.world
    n_walls = len(layout.walls)
    assert world.num_walls == n_walls + 4 * len(boxes)
    box = next(b for b in boxes if b.kind == 'cabinet')
    stand = np.asarray(layout.nodes[f'room{box.space}'])
    centre = np.array([(box.x0 + box.x1) / 2, (box.y0 + box.y1) / 2])
    d = centre - stand
    heading = math.degrees(math.atan2(-d[1], d[0]))
    img = site.render_perspective(*site.frame.m_to_px(stand), heading, 60.0, 320, 240, 1.5)
    _, hits = render.render_perspective_m(world, stand, 1.5, heading, 60.0, 320, 240,
                                          return_hits=True)
    on_box = hits.wall >= n_walls
    assert on_box[:, 155:165].sum(axis=0).min() > 20  # the centre columns see the box
    assert not on_box[:60].any()  # low cabinet: the wall shows above it
    plain_world = build_world(layout, 0, SimOptions())
    clean = render.render_perspective_m(plain_world, stand, 1.5, heading, 60.0, 320, 240)
    assert np.abs(img.astype(int) - clean.astype(int))[on_box].mean() > 10


def test_hard_site_floorplan_and_rerender(hard_site, layout):
    """The plan is drawn in the architect style; Site re-renders the stored images."""
    site = load_site(hard_site)
    plan = cv2.imread(str(site.floorplan_path), cv2.IMREAD_GRAYSCALE)
    assert plan.shape == (site.floorplan_height_px, site.floorplan_width_px)
    assert not np.array_equal(plan, draw_floorplan(layout))
    row = site.table('mapping')[1]
    stored = cv2.imread(str(row['path'])).astype(np.float64)
    again = site.render_panorama(row['x_px'], row['y_px'], row['yaw_deg'],
                                 camera_height_m=row['height_m']).astype(np.float64)
    assert np.abs(stored - again).mean() < 2.0


def test_hard_site_spaces_and_their_lookalikes(hard_site):
    """Each destination lies in its space; the look-alike pairs name each other (bench hard)."""
    from unav_ros.bench.hard import lookalike_of, space_at
    meta = load_site(hard_site).meta
    for d in meta['destinations']:
        assert space_at(meta, d['x_m'], d['y_m']) == d['space'], d
    assert space_at(meta, -5.0, -5.0) == -1
    pairs = meta['lookalike_rooms']
    assert len(pairs) == 2
    for a, b in pairs:
        assert lookalike_of(meta, a) == b and lookalike_of(meta, b) == a
    alone = {s['id'] for s in meta['spaces']} - {r for pair in pairs for r in pair}
    assert all(lookalike_of(meta, s) == -1 for s in alone)


def test_options_checks_and_command_line():
    """Bad values raise ValueError naming the option; flags override the config."""
    for bad in ({'plain_wall_share': 1.5}, {'furniture_per_room': (3, 1)},
                {'room_panoramas': (0, 2)}, {'query_max_pano_m': 0.2}, {'plan_style': 'sketch'},
                {'no_such_option': 1}, {'lookalike_pairs': 'many'},
                {'query_gain_range': '1'}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            make_options('default', bad)
    with pytest.raises(ValueError, match='unknown sim config'):
        make_options('extreme')
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    options, config = options_from_args(parser.parse_args(['--config', 'hard']))
    assert options == CONFIGS['hard'] and config == 'hard'
    options, config = options_from_args(parser.parse_args(
        ['--config', 'hard', '--plain-wall-share', '0.3', '--room-panoramas', '2,3',
         '--query-max-pano-m', 'none', '--walk-lighting', 'false']))
    assert config == 'custom' and options.plain_wall_share == 0.3
    assert options.room_panoramas == (2, 3) and options.query_max_pano_m is None
    assert not options.walk_lighting and options.furniture_per_room == (1, 3)
    options, config = options_from_args(parser.parse_args([]))
    assert options == SimOptions() and config == 'default'
