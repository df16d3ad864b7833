"""The editor's HTTP API, called directly: picking, Eq. 1 fits, saves, validation, safety."""

import http.client
import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
from urllib.parse import urlsplit

import cv2
import numpy as np
import pytest
from test_editor_support import (build_site, copy_site, crossings, DOOR_CLOSER, MPP,
                                 running_editor)

from unav_ros import cli
from unav_ros.editor.edits import unreachable_destinations
from unav_ros.editor.server import make_server, MAX_BODY_BYTES
from unav_ros.editor.session import EditorSession
from unav_ros.geometry import (apply_floorplan_transform, fit_floorplan_transform,
                               transform_residuals_px)
from unav_ros.mapfile import load_map, read_manifest, save_map
from unav_ros.mapping.boundaries import apply_edits, extract_boundaries, read_edits
from unav_ros.mapping.destinations import read_destinations
from unav_ros.mapping.pipeline import rebuild_navigation
from unav_ros.mapping.registration import read_correspondences


@pytest.fixture(scope='session')
def editor_site(tmp_path_factory):
    """Build the editor test map once per session."""
    return build_site(tmp_path_factory.getbasetemp() / 'editor_site')


@pytest.fixture
def site(editor_site, tmp_path):
    """Give the test its own copy of the map."""
    return copy_site(editor_site, tmp_path)


@pytest.fixture
def editor(site):
    """Run an editor on the test's map; yield a small HTTP client."""
    with running_editor(site) as server:
        yield Client(server.url)


class Client:
    """Raw HTTP requests to the editor (headers under the test's control)."""

    def __init__(self, url: str):
        parts = urlsplit(url)
        self.host, self.port = parts.hostname, parts.port

    def request(self, method, path, body=None, headers=None):
        """Send one request; return (status, body bytes, headers)."""
        conn = http.client.HTTPConnection(self.host, self.port, timeout=10)
        try:
            conn.request(method, path, body=body, headers=headers or {})
            resp = conn.getresponse()
            return resp.status, resp.read(), dict(resp.getheaders())
        finally:
            conn.close()

    def get(self, path):
        """GET a path; return (status, body bytes)."""
        status, data, _ = self.request('GET', path)
        return status, data

    def post(self, path, payload, headers=None):
        """POST JSON (or raw bytes); return (status, decoded JSON answer)."""
        body = payload if isinstance(payload, bytes) else json.dumps(payload).encode()
        status, data, _ = self.request('POST', path, body, {
            'Content-Type': 'application/json', **(headers or {})})
        return status, json.loads(data)


def test_map_state_describes_the_map(editor, site):
    """The map state lists the floor plan, positions, boundaries and destinations."""
    status, data = editor.get('/api/map')
    state = json.loads(data)
    assert status == 200
    truth = load_map(site.map_dir, with_features=False)
    assert state['floorplan_size'] == [480, 320]
    assert len(state['boundaries']) == len(truth.boundaries_px)
    assert {d['name']: d['node'] for d in state['destinations']} == {
        'Room A': 'pano_00', 'Room B': 'pano_04'}
    positions = {r['id']: (r['x_px'], r['y_px']) for r in state['reference_positions']}
    for frame, xy in site.positions_px.items():
        assert np.allclose(positions[frame], xy, atol=1e-6)
    assert all(f['image'] and f['panorama'] for f in state['frames'])
    assert state['unreachable'] == []


def test_frame_landmarks_are_where_the_true_panorama_sees_them(editor, site):
    """Observed landmarks are drawn where the true panorama pose projects them."""
    status, data = editor.get('/api/frames/pano_01/landmarks')
    info = json.loads(data)
    assert status == 200 and (info['width'], info['height']) == (1024, 512)
    ids = np.array([lm[0] for lm in info['landmarks']])
    uv = np.array([lm[1:] for lm in info['landmarks']])
    assert set(ids) == set(site.observed['pano_01'])
    assert np.abs(uv - site.pano_uv('pano_01', ids)).max() < 0.06
    status, data = editor.get('/api/frames/pano_01/image')
    assert status == 200 and data[:2] == b'\xff\xd8'


def test_pick_returns_the_landmark_nearest_the_click(editor, site):
    """A click near a landmark picks it; a click far from all of them is refused."""
    target = int(site.isolated_landmarks('pano_02')[0])
    u, v = site.pano_uv('pano_02', np.array([target]))[0]
    status, hit = editor.post('/api/align/pick', {'frame': 'pano_02', 'u': u + 2.0, 'v': v - 1.0})
    assert status == 200 and hit['id'] == target
    assert np.allclose(hit['xyz'], site.landmarks_xyz[target])
    status, miss = editor.post('/api/align/pick', {'frame': 'pano_02', 'u': 500.0, 'v': 20.0})
    assert status == 404 and 'no landmark' in miss['error']
    status, floor = editor.post('/api/align/pick', {'frame': 'pano_02', 'u': 500.0, 'v': 500.0})
    assert status == 200 and floor['source'] == 'camera'
    assert np.allclose(floor['xyz'], site.centres['pano_02'])


def _pairs(site, ids, shift_px=(0.0, 0.0)):
    """Return landmark pairs at their true floor-plan pixels (plus a shift)."""
    return [{'source': 'landmark', 'id': int(i),
             'x_px': float(site.landmarks_px[i][0] + shift_px[0]),
             'y_px': float(site.landmarks_px[i][1] + shift_px[1])} for i in ids]


def test_fit_gives_eq1_and_residuals_of_each_pair(editor, site):
    """The fit is Eq. 1 over the pairs, with the residual of each pair in px and m."""
    ids = [0, 100, 200]
    camera = {'source': 'camera', 'frame': 'pano_05', 'x_px': 380.0 + 8.0, 'y_px': 230.0}
    status, fit = editor.post('/api/align/fit', {'pairs': _pairs(site, ids) + [camera]})
    assert status == 200 and fit['error'] is None
    points = np.concatenate([site.landmarks_xyz[ids], site.centres['pano_05'][None]])
    pixels = np.concatenate([site.landmarks_px[ids], [[388.0, 230.0]]])
    T = fit_floorplan_transform(points, pixels)
    assert np.allclose(fit['T'], T, atol=1e-9)
    assert np.allclose(fit['residuals_px'], transform_residuals_px(T, points, pixels), atol=1e-9)
    assert np.allclose(fit['residuals_m'], np.array(fit['residuals_px']) * MPP)
    assert max(fit['residuals_px']) > 1.0
    assert fit['labels'][-1] == 'pano_05'
    ref = {f: (x, y) for f, x, y in fit['reference_px']}
    assert np.allclose(ref['pano_05'], apply_floorplan_transform(T, points[-1:])[0], atol=0.01)

    status, exact = editor.post('/api/align/fit', {'pairs': _pairs(site, ids)})
    assert np.allclose(exact['T'], site.T_true, atol=1e-6)
    assert max(exact['residuals_px']) < 1e-6
    status, two = editor.post('/api/align/fit', {'pairs': _pairs(site, ids[:2])})
    assert status == 200 and two['T'] is None and 'at least 3' in two['error']
    assert two['dots_from'] == 'map'


def test_save_alignment_writes_pairs_and_t_then_reruns_the_graph(editor, site):
    """Saving writes the pair file and T; the re-run moves the graph with T."""
    pairs = _pairs(site, [0, 100, 200], shift_px=(10.0, -6.0))
    pairs.append({'source': 'camera', 'frame': 'pano_03', 'x_px': 250.0, 'y_px': 154.0})
    generation = read_manifest(site.map_dir)['generation']
    status, out = editor.post('/api/align/save', {'pairs': pairs})
    assert status == 200 and out['dependent_stages'] == ['graph']
    saved = load_map(site.map_dir, with_features=False)
    assert read_manifest(site.map_dir)['generation'] == generation + 1
    assert np.allclose(saved.T, out['T'])
    moved = saved.reference_positions_px()
    assert np.allclose(moved['pano_00'], np.add(site.positions_px['pano_00'], (10, -6)),
                       atol=1e-6)
    csv_path = site.map_dir / 'edits' / 'correspondences.csv'
    points, pixels, labels = read_correspondences(csv_path, site.centres)
    assert labels[-1] == 'pano_03' and len(labels) == 4
    assert np.allclose(fit_floorplan_transform(points, pixels), saved.T)
    graph_before = {n: (a['x_px'], a['y_px']) for n, a in saved.graph.nodes(data=True)}
    assert np.allclose(graph_before['pano_00'], site.positions_px['pano_00'])

    status, rerun = editor.post('/api/align/rerun', {})
    assert status == 200
    rebuilt = load_map(site.map_dir, with_features=False)
    node = rebuilt.graph.nodes['pano_00']
    assert np.allclose((node['x_px'], node['y_px']), moved['pano_00'])
    assert rerun['summary']['graph']['nodes'] == 6
    assert rebuilt.destination('Room B').x_px == pytest.approx(moved['pano_04'][0])


def test_restarted_editor_restores_the_saved_pairs(editor, site):
    """A new editor session shows the pairs saved by the last one."""
    pairs = _pairs(site, [3, 60, 150])
    assert editor.post('/api/align/save', {'pairs': pairs})[0] == 200
    with running_editor(site) as server:
        _, data = Client(server.url).get('/api/map')
    assert json.loads(data)['pairs'] == pairs


def _segments_crossing(graph, segment):
    """Return how many graph edges cross ``segment``."""
    a = np.array([[graph.nodes[u]['x_px'], graph.nodes[u]['y_px']] for u, _ in graph.edges()])
    b = np.array([[graph.nodes[v]['x_px'], graph.nodes[v]['y_px']] for _, v in graph.edges()])
    return int(crossings(a, b, segment).sum())


def test_save_edits_writes_the_edit_files_and_rebuilds_the_graph(editor, site):
    """Saving edits writes the files `unav map` reads and a graph that respects them."""
    state = json.loads(editor.get('/api/map')[1])
    segs = state['boundaries']
    deleted = segs.pop(1)
    segs.append([list(DOOR_CLOSER[0]), list(DOOR_CLOSER[1])])
    dests = [{'name': 'Lobby', 'view': 'pano_00_v00'}, {'name': 'Room B', 'view': 'pano_04_v00'},
             {'name': 'Kitchen', 'view': 'pano_05_v03'}]
    status, out = editor.post('/api/edit/save', {'boundaries': segs, 'destinations': dests})
    assert status == 200, out
    assert out['edits'] == {'add': 1, 'remove': 1} and out['boundaries_differ'] == 0
    assert out['newly_unreachable'] == ['Kitchen', 'Room B']

    edits = read_edits(site.map_dir / 'edits' / 'boundary_edits.json')
    assert np.allclose(edits['remove'], [deleted]) and np.allclose(edits['add'], [DOOR_CLOSER])
    saved = load_map(site.map_dir, with_features=False)
    assert len(saved.boundaries_px) == len(segs)
    assert not np.any([np.allclose(s, deleted) for s in saved.boundaries_px])
    assert _segments_crossing(saved.graph, DOOR_CLOSER) == 0
    assert {d.name: d.view for d in saved.destinations} == {d['name']: d['view'] for d in dests}
    assert [d['name'] for d in read_destinations(
        site.map_dir / 'edits' / 'destinations.json')] == ['Lobby', 'Room B', 'Kitchen']
    nodes = {d.name: saved.graph_node(d.view) for d in saved.destinations}
    assert unreachable_destinations(saved.graph, nodes) == ['Kitchen', 'Room B']

    # the same edit file gives the same boundaries when `unav map graph` re-extracts them
    plan = cv2.imread(str(saved.floorplan_path))
    again = apply_edits(extract_boundaries(plan, None, 8), edits)
    assert len(again) == len(saved.boundaries_px)
    assert np.allclose(np.sort(again.reshape(-1, 4), axis=0),
                       np.sort(saved.boundaries_px.reshape(-1, 4), axis=0))
    rebuild_navigation(site.map_dir, site.map_dir / 'edits' / 'boundary_edits.json',
                       extract_boundaries=True)
    assert len(load_map(site.map_dir, with_features=False).boundaries_px) == len(segs)


BAD_REQUESTS = [
    ('/api/align/pick', {'frame': 'pano_00', 'u': 'x', 'v': 3}, 400, 'u: expected a number'),
    ('/api/align/pick', {'frame': 'pano_00', 'u': 5000, 'v': 3}, 400, 'within'),
    ('/api/align/pick', {'frame': '../map.json', 'u': 1, 'v': 3}, 404, 'no mapping frame'),
    ('/api/align/pick', {'frame': 'pano_00', 'u': 1}, 400, 'missing v'),
    ('/api/align/fit', {'pairs': [{'source': 'landmark', 'id': 10 ** 9, 'x_px': 1, 'y_px': 1}]},
     400, 'pairs[0].id'),
    ('/api/align/fit', {'pairs': [{'source': 'landmark', 'id': True, 'x_px': 1, 'y_px': 1}]},
     400, 'expected an integer'),
    ('/api/align/fit', {'pairs': [{'source': 'file', 'id': 1, 'x_px': 1, 'y_px': 1}]},
     400, 'source'),
    ('/api/align/fit', {'pairs': [{'source': 'camera', 'frame': 'pano_00', 'x_px': -3,
                                   'y_px': 1}]}, 400, 'within'),
    ('/api/align/fit', {'pairs': 'all'}, 400, 'expected a list'),
    ('/api/align/fit', {'pairs': [], 'extra': 1}, 400, 'unknown field'),
    ('/api/align/fit', {'pairs': [{'source': 'camera', 'frame': 'pano_00', 'x_px': 1,
                                   'y_px': 1}] * 501}, 413, 'at most 500'),
    ('/api/align/save', {'pairs': []}, 409, 'need at least 3'),
    ('/api/edit/save', {'boundaries': [[[1, 1], [500, 1]]], 'destinations': []}, 400,
     'boundaries[0][1][0]'),
    ('/api/edit/save', {'boundaries': [[[1, 1], [1, 1]]], 'destinations': []}, 400, 'same'),
    ('/api/edit/save', {'boundaries': [[1, 1, 2, 2]], 'destinations': []}, 400, 'expected'),
    ('/api/edit/save', {'boundaries': [], 'destinations': [
        {'name': 'x' * 65, 'view': 'pano_00_v00'}]}, 400, '1 to 64'),
    ('/api/edit/save', {'boundaries': [], 'destinations': [
        {'name': '<script>', 'view': 'pano_00_v00'}]}, 400, 'may hold only'),
    ('/api/edit/save', {'boundaries': [], 'destinations': [
        {'name': 'Ok\nname', 'view': 'pano_00_v00'}]}, 400, 'may hold only'),
    ('/api/edit/save', {'boundaries': [], 'destinations': [
        {'name': 'A', 'view': 'pano_00_v00'}, {'name': 'a', 'view': 'pano_01_v00'}]}, 400,
     'used twice'),
    ('/api/edit/save', {'boundaries': [], 'destinations': [{'name': 'A', 'view': 'nope'}]},
     404, 'no view'),
    ('/api/edit/save', {'boundaries': []}, 400, 'missing destinations'),
    ('/api/align/rerun', [], 400, 'expected a JSON object'),
]


def test_bad_requests_get_one_clear_error_and_change_nothing(editor, site):
    """Each malformed request gets one error naming the field; the map is untouched."""
    generation = read_manifest(site.map_dir)['generation']
    for path, payload, want_status, want_text in BAD_REQUESTS:
        status, out = editor.post(path, payload)
        assert (status, want_text in out.get('error', '')) == (want_status, True), \
            (path, payload, status, out)
    status, out = editor.post('/api/align/fit', b'{"pairs": [NaN]}')
    assert status == 400 and 'NaN' in out['error']
    status, out = editor.post('/api/align/fit', b'{"pairs": [')
    assert status == 400 and 'not valid JSON' in out['error']
    status, out = editor.post('/api/align/fit', b'[' * 100_000 + b']' * 100_000)
    assert status == 400
    assert read_manifest(site.map_dir)['generation'] == generation
    assert not (site.map_dir / 'edits').exists()


def test_request_limits_and_cross_site_requests_are_refused(editor):
    """Oversized, non-JSON, cross-origin and wrong-Host requests are refused."""
    status, body, _ = editor.request('POST', '/api/align/fit', b'{}', {
        'Content-Type': 'application/json', 'Content-Length': str(MAX_BODY_BYTES + 1)})
    assert status == 413
    status, _, _ = editor.request('POST', '/api/align/fit', b'{"pairs": []}',
                                  {'Content-Type': 'text/plain'})
    assert status == 415
    status, _, _ = editor.request('POST', '/api/align/fit', b'{"pairs": []}', {
        'Content-Type': 'application/json', 'Origin': 'http://evil.example'})
    assert status == 403
    for host in (f'evil.example:{editor.port}', f'127.0.0.2:{editor.port}', '127.0.0.1:1'):
        status, _, _ = editor.request('GET', '/api/map', headers={'Host': host})
        assert status == 403, host
    status, _, _ = editor.request('GET', '/api/map', headers={'Host': f'localhost:{editor.port}'})
    assert status == 200
    status, _, _ = editor.request('POST', '/api/align/fit', b'{"pairs": []}', {
        'Content-Type': 'application/json', 'Origin': f'http://127.0.0.1:{editor.port}'})
    assert status == 200
    status, _, _ = editor.request('GET', '/' + 'a' * 3000)
    assert status == 414
    status, _, headers = editor.request('GET', '/edit')
    assert status == 200 and "script-src 'self'" in headers['Content-Security-Policy']
    assert editor.request('DELETE', '/api/map')[0] == 405


TRAVERSALS = ['/static/../session.py', '/static/..%2Fsession.py', '/static/%2e%2e/server.py',
              '/static//etc/passwd', '/static/%2Fetc%2Fpasswd', '/../../etc/passwd',
              '/static/index.html%00.js', '/static/..\\server.py',
              '/api/frames/..%2F..%2Fmap%2Fmap.json/image', '/api/frames/../map.json',
              '/api/frames/%2e%2e/image', '/api/frames/pano_00.png/image',
              '/api/frames/..%2Fsecret/image', '/api/floorplan/../map.json', '/map.json',
              '/api/map/../../secret.txt', '/static/', '/static/.']


def test_no_path_outside_the_served_files_is_readable(editor, site):
    """Traversal attempts read nothing and write nothing."""
    secret = site.map_dir.parent / 'secret.txt'
    secret.write_text('TOP-SECRET')
    (site.frames_dir.parent / 'secret').mkdir(exist_ok=True)
    for path in TRAVERSALS:
        status, data = editor.get(path)
        assert status in (400, 404), (path, status)
        assert b'TOP-SECRET' not in data and b'import' not in data and b'root:' not in data
    assert editor.get('/static/align.js')[0] == 200
    for path in ['/api/edit/save/../../../x', '/api/align/save%2F..%2F..%2Fx']:
        status, _ = editor.post(path, {'boundaries': [], 'destinations': []})
        assert status == 404
    assert sorted(p.name for p in site.map_dir.parent.iterdir()) == ['map', 'secret.txt']


def test_cli_refuses_a_missing_map_with_one_line(tmp_path, capsys):
    """A missing map directory gives one line on stderr and exit status 2."""
    rc = cli.main(['editor', '--map', str(tmp_path / 'nope')])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and 'nope' in err and 'map.json' in err


def test_cli_refuses_frames_that_do_not_exist(site, capsys):
    """A missing frames folder gives a clear error."""
    rc = cli.main(['editor', '--map', str(site.map_dir), '--frames', str(site.map_dir / 'x')])
    assert rc == 2 and 'missing' in capsys.readouterr().err


def test_unav_editor_command_serves_until_interrupted(site):
    """`unav editor` prints its address, serves the map, and stops cleanly on Ctrl-C."""
    env = {**os.environ, 'PYTHONPATH': str(Path(__file__).resolve().parents[1])}
    # a shell without job control starts background jobs with SIGINT ignored, and the
    # child would inherit that: give it the terminal's default, as a user's Ctrl-C has
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen([sys.executable, '-m', 'unav_ros.cli', 'editor', '--map',
                                 str(site.map_dir), '--port', '0'], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=env)
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        line = proc.stdout.readline()
        url = re.search(r'(http://127\.0\.0\.1:\d+/)align', line).group(1)
        status, data = Client(url).get('/api/map')
        assert status == 200 and json.loads(data)['site'] == 'editor-test'
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()


def test_a_map_without_t_can_be_aligned_then_edited(site, tmp_path):
    """A map with no T yet: no positions, the editor asks for T; aligning gives them."""
    data = load_map(site.map_dir)
    data.T = None
    data.views.positions_px[:] = np.nan
    data.views.headings_deg[:] = np.nan
    for d in data.destinations:
        d.x_px = d.y_px = float('nan')
    save_map(tmp_path / 'raw', data)
    site.map_dir = tmp_path / 'raw'
    with running_editor(site) as server:
        client = Client(server.url)
        state = json.loads(client.get('/api/map')[1])
        assert state['T'] is None and state['reference_positions'] == []
        assert state['destinations'][0]['x_px'] is None
        status, out = client.post('/api/edit/save', {'boundaries': state['boundaries'],
                                                     'destinations': []})
        assert status == 409 and 'no T' in out['error']
        pairs = [{'source': 'camera', 'frame': f, 'x_px': x, 'y_px': y}
                 for f, (x, y) in list(site.positions_px.items())[:3]]
        status, out = client.post('/api/align/save', {'pairs': pairs})
        assert status == 200 and np.allclose(out['T'], site.T_true, atol=1e-6)
        assert len(out['map']['reference_positions']) == 6
        status, out = client.post('/api/edit/save', {'boundaries': state['boundaries'],
                                                     'destinations': []})
        assert status == 200 and out['summary']['graph']['nodes'] == 6


def test_server_binds_loopback_by_default(site):
    """By default the editor listens on 127.0.0.1 only."""
    server = make_server(EditorSession(site.map_dir), port=0)
    try:
        assert server.server_address[0] == '127.0.0.1'
    finally:
        server.server_close()


def test_frames_are_optional(site):
    """Without frames the aligner still fits T from camera centres."""
    site.frames_dir = None
    with running_editor(site) as server:
        client = Client(server.url)
        state = json.loads(client.get('/api/map')[1])
        assert not any(f['image'] for f in state['frames'])
        assert client.get('/api/frames/pano_00/image')[0] == 404
        status, fit = client.post('/api/align/fit', {'pairs': [
            {'source': 'camera', 'frame': f, 'x_px': x, 'y_px': y}
            for f, (x, y) in list(site.positions_px.items())[:4]]})
        assert status == 200 and np.allclose(fit['T'], site.T_true, atol=1e-6)
