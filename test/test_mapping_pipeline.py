"""The mapping pipeline on the small synthetic building, checked against its ground truth."""

import csv
import json
from pathlib import Path
import shutil

import networkx as nx
import numpy as np
import pytest

from unav_ros.cli import main as unav_main
from unav_ros.geometry import heading_difference_deg
from unav_ros.mapfile import load_map, read_manifest
from unav_ros.mapping import build_map, MappingError
from unav_ros.mapping.boundaries import coverage
from unav_ros.mapping.presets import PRESETS
from unav_ros.mapping.sim_maps import map_summary
from unav_ros.mapping.triangulation import reprojection_errors
from unav_ros.navigation.segments import point_segment_distance, segments_intersect


@pytest.fixture(scope='module')
def site(small_site):
    """Return the site's ground truth (site.json) and its mapping poses by frame."""
    meta = json.loads((small_site / 'site.json').read_text())
    poses = {Path(r['name']).stem: r for r in
             csv.DictReader((small_site / 'mapping' / 'poses.csv').read_text().splitlines())}
    return meta, poses


@pytest.fixture(scope='module')
def full_height_walls(site):
    """Return the true walls that reach the floor (not door lintels), in pixels (W, 2, 2)."""
    meta, _ = site
    return np.array([[[w['x0_px'], w['y0_px']], [w['x1_px'], w['y1_px']]]
                     for w in meta['walls'] if w['z0_m'] == 0.0])


def test_reference_positions_and_headings_match_the_truth(small_map, site):
    """With TUM poses and 5 clicked frames, views sit within 0.1 m and 1 deg of the truth."""
    meta, truth = site
    m = load_map(small_map, with_features=False)
    per_frame = round(360.0 / PRESETS['quick']['theta_deg'])
    err_m, err_deg = [], []
    for name, frame, (x, y), heading in zip(m.views.names, m.views.frames,
                                            m.views.positions_px, m.views.headings_deg):
        t = truth[frame]
        k = int(name.rsplit('_v', 1)[1])
        err_m.append(np.hypot(x - float(t['x_px']), y - float(t['y_px'])) * m.meters_per_pixel)
        err_deg.append(heading_difference_deg(heading, float(t['yaw_deg']) + k * 360 / per_frame))
    assert np.median(err_m) < 0.1 and np.max(err_m) < 0.2
    assert np.median(err_deg) < 1.0
    np.testing.assert_allclose(m.T, meta['T'], rtol=1e-3, atol=0.5)


def test_views_per_frame_and_filter_counts(small_map, site):
    """Every frame gives 360/theta views, minus those the ORB filter dropped."""
    _, truth = site
    summary = map_summary(small_map)
    per_frame = round(360.0 / PRESETS['quick']['theta_deg'])
    assert summary['views']['kept'] + summary['views']['dropped_orb'] == len(truth) * per_frame
    m = load_map(small_map, with_features=False)
    assert len(m.views) == summary['views']['kept']
    assert set(m.views.frames) <= set(truth)


def test_landmarks_reproject_into_their_views(small_map):
    """Every observation of a landmark reprojects within 3 px; the median is sub-pixel."""
    m = load_map(small_map)
    errors = []
    for i in range(len(m.views)):
        f = m.features[i]
        seen = f.landmark_ids >= 0
        errors.append(reprojection_errors(m.landmarks_xyz[f.landmark_ids[seen]],
                                          m.views.cam_to_world[i], m.views.intrinsics[i],
                                          f.keypoints[seen]))
    errors = np.concatenate(errors)
    # triangulated landmarks are seen from two views or more; a floor-plan landmark
    # (unav_ros.mapping.plan_landmarks) is its one keypoint's ray, exactly
    ids = np.concatenate([f.landmark_ids[f.landmark_ids >= 0] for f in m.features])
    seen = np.bincount(ids, minlength=len(m.landmarks_xyz))
    triangulated = seen >= 2
    assert triangulated.sum() > 2000 and seen[triangulated].sum() >= 2 * triangulated.sum()
    assert np.median(errors) < 1.0 and errors.max() <= 3.0 + 1e-6
    assert np.abs(errors[~triangulated[ids]]).max() < 1e-6


def test_landmarks_lie_on_the_building_surfaces(small_map, site):
    """Landmarks, taken to metres by the true SLAM frame, lie on walls, floor or ceiling."""
    meta, _ = site
    m = load_map(small_map)
    slam = meta['slam_frame']
    floor = np.asarray(slam['origin_floor_m']) + (
        m.landmarks_xyz @ np.asarray(slam['R_slam_from_floor'])) / slam['scale']
    walls = np.array([[[w['x0_m'], w['y0_m']], [w['x1_m'], w['y1_m']]] for w in meta['walls']])
    n = len(floor)
    to_wall = np.min([point_segment_distance(floor[:, :2], np.repeat(w[:1], n, 0),
                                             np.repeat(w[1:], n, 0)) for w in walls], axis=0)
    to_surface = np.minimum.reduce([to_wall, np.abs(floor[:, 2]),
                                    np.abs(floor[:, 2] - meta['wall_height_m'])])
    assert np.median(to_surface) < 0.04
    assert np.mean(to_surface < 0.25) > 0.85


def test_boundaries_cover_the_true_walls(small_map, full_height_walls):
    """Wall length recall and precision against the true walls, 0.1 m tolerance."""
    m = load_map(small_map, with_features=False)
    tol_px = 0.1 / m.meters_per_pixel
    recall = coverage(full_height_walls, m.boundaries_px, tol_px)
    precision = coverage(m.boundaries_px, full_height_walls, tol_px)
    assert recall > 0.95 and precision > 0.95, (recall, precision)


def test_destinations_are_tied_to_views_in_their_rooms(small_map, site):
    """Each destination's reference view stands in the destination's own space."""
    meta, _ = site
    m = load_map(small_map, with_features=False)
    spaces = {s['id']: s['rects_m'] for s in meta['spaces']}
    height_px = meta['floorplan_height_px']
    names = sorted(d['name'] for d in meta['destinations'])
    assert sorted(d.name for d in m.destinations) == names
    for d, truth in zip(sorted(m.destinations, key=lambda d: d.name),
                        sorted(meta['destinations'], key=lambda d: d['name'])):
        x_m, y_m = d.x_px * m.meters_per_pixel, (height_px - d.y_px) * m.meters_per_pixel
        assert any(x0 <= x_m <= x1 and y0 <= y_m <= y1
                   for x0, y0, x1, y1 in spaces[truth['space']]), d


def test_graph_joins_all_destinations_without_crossing_walls(small_map, full_height_walls):
    """Every pair of destinations is connected, and no edge crosses a true wall."""
    m = load_map(small_map, with_features=False)
    nodes = [m.graph_node(d.view) for d in m.destinations]
    for a in nodes:
        for b in nodes:
            assert nx.has_path(m.graph, a, b)
    edges = np.array([[[m.graph.nodes[u]['x_px'], m.graph.nodes[u]['y_px']],
                       [m.graph.nodes[v]['x_px'], m.graph.nodes[v]['y_px']]]
                      for u, v in m.graph.edges])
    for w in full_height_walls:
        hit = segments_intersect(edges[:, 0], edges[:, 1], np.repeat(w[:1], len(edges), 0),
                                 np.repeat(w[1:], len(edges), 0))
        assert not hit.any(), w
    weights = np.array([m.graph.edges[e]['weight'] for e in m.graph.edges])
    lengths = np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1) * m.meters_per_pixel
    np.testing.assert_allclose(weights, lengths, rtol=1e-9)


def test_global_descriptors_retrieve_views_of_the_same_place(small_map):
    """A view's nearest global descriptor of another frame is nearer than chance."""
    m = load_map(small_map)
    g = np.asarray(m.global_descriptors, np.float64)
    assert g.shape[0] == len(m.views) and np.allclose(np.linalg.norm(g, axis=1), 1, atol=1e-4)
    sim = g @ g.T
    frames = np.array(m.views.frames)
    other = frames[:, None] != frames[None, :]
    sim[~other] = -np.inf
    nearest = sim.argmax(axis=1)
    pos = m.views.positions_px
    dist = np.linalg.norm(pos - pos[nearest], axis=1)
    chance = np.linalg.norm(pos[:, None] - pos[None], axis=2)[other]
    assert np.median(dist) < 0.6 * np.median(chance)
    assert 'centroids' in m.global_state and m.models['global']['name'] == 'vlad'


def _crossing_x(graph: nx.Graph, x: float) -> int:
    return sum((graph.nodes[u]['x_px'] - x) * (graph.nodes[v]['x_px'] - x) < 0
               for u, v in graph.edges)


def test_cli_graph_rebuild_applies_edits(small_map, tmp_path, capsys):
    """`unav map graph` with a wall drawn across the building cuts every edge across it."""
    work = tmp_path / 'map'
    shutil.copytree(small_map, work)
    m = load_map(work, with_features=False)
    x_cut = float(np.median(m.views.positions_px[:, 0])) + 0.5
    assert _crossing_x(m.graph, x_cut) > 0
    edits = tmp_path / 'edits.json'
    edits.write_text(json.dumps({'add': [[[x_cut, 0.0], [x_cut, float(m.floorplan_size[1])]]]}))
    assert unav_main(['map', 'graph', '--map', str(work), '--boundary-edits', str(edits),
                      '--json']) == 0
    summary = json.loads(capsys.readouterr().out)
    m2 = load_map(work, with_features=False)
    assert _crossing_x(m2.graph, x_cut) == 0
    assert summary['graph']['components'] == nx.number_connected_components(m2.graph) >= 2
    assert len(m2.boundaries_px) == len(m.boundaries_px) + 1
    assert read_manifest(work)['generation'] > read_manifest(small_map)['generation']


def test_cli_reports_bad_input_in_one_line(tmp_path, capsys):
    """A missing frames folder gives exit code 2 and one line naming it."""
    rc = unav_main(['map', 'build', '--frames', str(tmp_path / 'nope'), '--poses',
                    str(tmp_path / 'p.tum'), '--out', str(tmp_path / 'm')])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and 'nope' in err[0] and 'missing' in err[0]


def test_cli_info_validates_the_map(small_map, capsys):
    """`unav map info` loads the map and prints its counts."""
    assert unav_main(['map', 'info', '--map', str(small_map)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['counts']['views'] == len(load_map(small_map, with_features=False).views)


@pytest.mark.slow   # builds a map of the small site
@pytest.mark.parametrize('plan_landmarks', [False, True])
def test_map_from_perspective_photos_with_known_poses(small_site, tmp_path, plan_landmarks):
    """Photos with poses (the sim's query photos) make a map: no slicing, exact positions."""
    from unav_ros.mapping import MapConfig
    from unav_ros.mapping.poses import floorplan_frame_pose, floorplan_frame_transform
    meta = json.loads((small_site / 'site.json').read_text())
    mpp = meta['meters_per_pixel']
    rows = list(csv.DictReader((small_site / 'queries' / 'queries.csv').read_text().splitlines()))
    lines = ['name,fx,fy,cx,cy,r00,r01,r02,r10,r11,r12,r20,r21,r22,cx_w,cy_w,cz_w']
    for r in rows:
        R, c = floorplan_frame_pose(float(r['x_px']), float(r['y_px']), float(r['heading_deg']),
                                    float(r['height_m']), mpp)
        f, w, h = float(r['focal_px']), int(r['width']), int(r['height'])
        lines.append(','.join([r['image'], str(f), str(f), str((w - 1) / 2), str((h - 1) / 2)]
                              + [str(v) for v in R.reshape(-1)] + [str(v) for v in c]))
    (tmp_path / 'photos.csv').write_text('\n'.join(lines) + '\n')
    (tmp_path / 'T.json').write_text(json.dumps({'T': floorplan_frame_transform(mpp).tolist()}))
    summary = build_map(MapConfig(
        out=tmp_path / 'map', frames=small_site / 'queries', photos=tmp_path / 'photos.csv',
        floorplan=small_site / 'floorplan.png', meters_per_pixel=mpp,
        transform=tmp_path / 'T.json', extractor='orb', extractor_conf={'max_keypoints': 512},
        matcher='mnn', global_conf={'num_clusters': 8, 'kmeans_iterations': 5},
        pair_neighbours=3, plan_landmarks=plan_landmarks))
    m = load_map(tmp_path / 'map')
    with_ids = sum(int((f.landmark_ids >= 0).sum()) for f in m.features)
    if plan_landmarks:  # floor-plan landmarks are stored as landmarks of their keypoints
        added = summary['plan_landmarks']['added']
        assert added > 0 and len(m.landmarks_xyz) == summary['landmarks']['count']
        # the triangulated landmarks no view sees through a wall come first
        assert summary['occluded']['kept'] + added == len(m.landmarks_xyz)
        assert summary['plan_landmarks']['with_3d_after'] > summary['plan_landmarks'][
            'with_3d_before']
        assert with_ids >= added
    else:
        assert 'plan_landmarks' not in summary
    truth = {Path(r['image']).stem: r for r in rows}
    assert summary['views']['kept'] + summary['views']['dropped_orb'] == len(rows)
    for name, frame, (x, y), heading in zip(m.views.names, m.views.frames,
                                            m.views.positions_px, m.views.headings_deg):
        t = truth[frame]
        assert np.hypot(x - float(t['x_px']), y - float(t['y_px'])) < 1e-6
        assert heading_difference_deg(heading, float(t['heading_deg'])) < 1e-6
    assert m.views.intrinsics[0][2] == pytest.approx(float(truth[m.views.frames[0]]['focal_px']))
    assert summary['landmarks']['count'] > 50
    assert summary['landmarks']['reprojection_px']['p90'] <= 3.0


def test_a_matcher_for_other_features_is_refused_before_any_work(small_site, tmp_path):
    """The default LighterGlue (for XFeat) with ORB features: one clear error, no map."""
    from unav_ros.mapping.sim_maps import site_map_config
    config = site_map_config(small_site, tmp_path / 'map', extractor='orb')
    assert config.matcher == 'lighterglue'
    with pytest.raises(MappingError, match=r'matches xfeat features, not orb.*--matcher mnn'):
        build_map(config)
    assert not (tmp_path / 'map' / 'map.json').exists()
