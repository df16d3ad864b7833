"""``unav route`` on a crafted map directory (written through ``unav_ros.mapfile``)."""

import json

import numpy as np
import pytest
from test_navigation_guidance import px, write_t_corridor_map

from unav_ros.cli import main


@pytest.fixture(scope='module')
def t_map(tmp_path_factory):
    """Return the T corridor map directory, written once for this module."""
    return write_t_corridor_map(tmp_path_factory.mktemp('nav') / 'map')


def test_route_json(t_map, capsys):
    """The route in pixels and metres, its length and its instructions."""
    x, y = px(2, 0)
    assert main(['route', '--map', str(t_map), '--from', f'{x},{y}', '--heading', '0',
                 '--to', 'Room 101', '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['destination'] == 'Room 101'
    # (2, 0) m from the corridor's start is (80, 40) px: 4 m right, (280 - 40) px up.
    assert out['points'][0] == {'node': None, 'x_px': 80.0, 'y_px': 40.0, 'x_m': 4.0,
                                'y_m': 12.0}
    end = out['points'][-1]
    assert end['node'] == 'b6' and (end['x_px'], end['y_px']) == px(15, 9)
    assert end['y_m'] == pytest.approx((280 - px(15, 9)[1]) * 0.05)      # y up in metres
    pts = np.array([[p['x_px'], p['y_px']] for p in out['points']])
    length_m = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() * 0.05
    assert out['length_m'] == pytest.approx(length_m, abs=1e-3)
    assert out['length_ft'] == pytest.approx(length_m / 0.3048, abs=0.1)
    # the comfortable route: 0.6 m from the corridor's walls round the branch's corner
    assert out['instructions'] == ['Walk straight ahead 42 feet',
                                   "Turn right to 3 o'clock, then walk 27 feet",
                                   "You have arrived at Room 101, on your left at 9 o'clock"]


def test_route_text_in_meters(t_map, capsys):
    """Plain text output, metres spoken, from a traveller facing north (270 deg)."""
    x, y = px(2, 0)
    assert main(['route', '--map', str(t_map), '--from', f'{x},{y}', '--heading', '270',
                 '--to', 'Room 101', '--units', 'meters']) == 0
    text = capsys.readouterr().out
    assert text.startswith('Route to Room 101: ')
    assert "1. Turn right to 3 o'clock, then walk 13 meters" in text


def test_route_list(t_map, capsys):
    """--list prints every destination."""
    assert main(['route', '--map', str(t_map), '--list', '--json']) == 0
    names = [d['name'] for d in json.loads(capsys.readouterr().out)]
    assert names == ['Room 101', 'Room 110', 'Closet']


def test_route_errors(t_map, tmp_path, capsys):
    """Unknown destination, unreachable place, missing map and bad --from: one clear line."""
    x, y = px(2, 0)
    assert main(['route', '--map', str(t_map), '--from', f'{x},{y}', '--to', 'Rom 101']) == 1
    assert 'I do not know Rom 101. Did you mean Room 101' in capsys.readouterr().err
    assert main(['route', '--map', str(t_map), '--from', f'{x},{y}', '--to', 'Closet']) == 1
    assert 'I cannot find a route to Closet' in capsys.readouterr().err
    assert main(['route', '--map', str(tmp_path / 'nope'), '--list']) == 2
    err = capsys.readouterr().err
    assert err.startswith('unav route: ') and 'nope' in err and 'Traceback' not in err
    with pytest.raises(SystemExit):
        main(['route', '--map', str(t_map), '--from', '1;2', '--to', 'Room 101'])
    assert 'expected X_PX,Y_PX' in capsys.readouterr().err
