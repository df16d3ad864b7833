"""The judge flags wrong turns, false 'wrong way's and early arrivals, and passes right ones."""

import networkx as nx
import numpy as np
import pytest

from unav_ros.navigation import wording
from unav_ros.navigation.route import Place, RoutePlanner
from unav_ros.trials.grammar import parse
from unav_ros.trials.judge import Judge, JudgeConfig, true_episodes, TruePose

MPP = 0.05   # 20 px per metre
# Floor-plan pixels (y down): a corridor east along y=20, then a branch south at x=180.
WALLS_PX = np.array([
    [[0, 0], [200, 0]], [[200, 0], [200, 200]], [[0, 40], [160, 40]], [[160, 40], [160, 200]],
    [[0, 0], [0, 40]], [[160, 200], [200, 200]],
], dtype=float)
ROUTE_PX = np.array([[20.0, 20.0], [180.0, 20.0], [180.0, 180.0]])


@pytest.fixture(scope='module')
def judge():
    graph = nx.Graph(clearance_m=0.3)   # routes are pulled taut, as on built maps
    for name, (x, y) in zip('abc', ROUTE_PX):
        graph.add_node(name, x_px=x, y_px=y)
    graph.add_edge('a', 'b', weight=8.0)
    graph.add_edge('b', 'c', weight=8.0)
    planner = RoutePlanner(graph, WALLS_PX, MPP, [Place('Lab', 'c', 180.0, 180.0)],
                           corner_waypoints=False)
    return Judge(planner, 'Lab', [180.0, 180.0], JudgeConfig())


def _judge(judge, text, x, y, heading, previous=None):
    return judge.judge(parse(text), TruePose(x, y, heading), previous)


def test_turn_prompts_are_judged_against_the_true_route(judge):
    walk = wording.turn_then_walk(12, 6.0)
    right_turn = wording.turn_then_walk(3, 8.0)
    left_turn = wording.turn_then_walk(9, 8.0)
    assert not _judge(judge, walk, 40, 20, 0.0).wrong               # facing along the corridor
    far = _judge(judge, right_turn, 40, 20, 0.0)                     # the corner is 7 m away
    assert far.judged and far.wrong and 'off the true route' in far.reason
    assert not _judge(judge, right_turn, 150, 20, 0.0).wrong         # 1.5 m before the corner
    assert _judge(judge, left_turn, 150, 20, 0.0).wrong              # the wrong side
    assert _judge(judge, walk, 40, 20, 180.0).wrong                  # facing the wrong way
    assert not _judge(judge, wording.turn_then_walk(6, 6.0), 40, 20, 180.0).wrong
    start = wording.route_start('Lab', 16.0, right_turn)
    assert _judge(judge, start, 40, 20, 0.0).wrong                   # the step inside counts


def test_false_wrong_way_and_off_route_are_flagged(judge):
    step = wording.turn_then_walk(12, 6.0)
    false = _judge(judge, wording.wrong_way(step), 100, 20, 0.0, ROUTE_PX)
    assert false.wrong and 'from the route' in false.reason
    assert _judge(judge, wording.off_route(step), 100, 22, 10.0, ROUTE_PX).wrong
    back = wording.wrong_way(wording.turn_then_walk(6, 6.0))
    assert not _judge(judge, back, 100, 20, 180.0, ROUTE_PX).wrong   # truly walking back
    # 1.25 m from the route, heading along it, but behind the corridor's wall: off it
    assert _judge(judge, wording.off_route(step), 150, 35, 0.0, ROUTE_PX).wrong
    assert not _judge(judge, wording.off_route(step), 150, 45, 0.0, ROUTE_PX).wrong


def test_arrival_look_ahead_and_failing_sentences(judge):
    arrived = wording.arrived('Lab', 3)
    assert not _judge(judge, arrived, 180, 170, 90.0).wrong
    early = _judge(judge, arrived, 180, 100, 90.0)
    assert early.wrong and '4.0 m' in early.reason
    assert not _judge(judge, wording.look_ahead(4.0, 3), 100, 20, 0.0).wrong
    assert _judge(judge, wording.look_ahead(4.0, 9), 100, 20, 0.0).wrong     # left: wrong
    assert _judge(judge, wording.look_ahead(0.5, 3), 20, 20, 0.0).wrong      # no turn there
    assert _judge(judge, wording.unreachable('Lab'), 40, 20, 0.0).wrong
    lost = _judge(judge, wording.localization_lost(), 40, 20, 0.0)
    assert not lost.judged and not lost.wrong


def test_true_wrong_way_episodes_and_their_detection():
    cfg = JudgeConfig()
    xs = list(np.arange(20, 141, 2.0)) + list(np.arange(140, 19, -2.0))   # out and back
    path = [(0.1 * k, x, 20.0, 0.0) for k, x in enumerate(xs)]
    onset = next(t for t, x, _, _ in path[61:] if (140 - x) * MPP > cfg.wrong_way_m)
    routes = [(0.0, ROUTE_PX)]
    found = true_episodes(path, routes, [onset + 2.0], MPP, cfg, scripted_from_s=5.0)
    assert len(found) == 1 and found[0].kind == 'wrong_way' and found[0].scripted
    assert found[0].start_s == pytest.approx(onset) and found[0].delay_s == pytest.approx(2.0)
    missed = true_episodes(path, routes, [onset + 6.0], MPP, cfg)
    assert missed[0].detected_s is None and not missed[0].scripted
    assert true_episodes(path[:60], routes, [], MPP, cfg) == []        # never walked back


def test_a_step_along_an_equally_short_route_being_followed_is_right():
    """
    Round a block two ways are as short: the way being followed is not 'wrong'.

    For a step and for a look-ahead alike; a much longer followed route excuses neither.
    """
    # a ring corridor 2 m wide round a block (40..160 px); from the top's middle to the
    # bottom's middle west and east are equally long
    walls = np.array([[[0, 0], [200, 0]], [[200, 0], [200, 200]], [[200, 200], [0, 200]],
                      [[0, 200], [0, 0]], [[40, 40], [160, 40]], [[160, 40], [160, 160]],
                      [[160, 160], [40, 160]], [[40, 160], [40, 40]]], dtype=float)
    corners = {'top': (100, 20), 'nw': (20, 20), 'ne': (180, 20), 'sw': (20, 180),
               'se': (180, 180), 'bottom': (100, 180)}
    graph = nx.Graph(clearance_m=0.3)
    for name, (x, y) in corners.items():
        graph.add_node(name, x_px=float(x), y_px=float(y))
    for a, b in (('top', 'nw'), ('nw', 'sw'), ('sw', 'bottom'), ('top', 'ne'), ('ne', 'se'),
                 ('se', 'bottom')):
        graph.add_edge(a, b, weight=float(np.hypot(*np.subtract(corners[a], corners[b]))) * MPP)
    planner = RoutePlanner(graph, walls, MPP, [Place('Lab', 'bottom', 100.0, 180.0)],
                           corner_waypoints=False)
    judge = Judge(planner, 'Lab', [100.0, 180.0], JudgeConfig())
    true = planner.plan([100.0, 20.0], 'Lab').points_px
    west = true[1][0] < 100.0
    other = np.array([[100.0, 20.0], [20.0 if not west else 180.0, 20.0],
                      [20.0 if not west else 180.0, 180.0], [100.0, 180.0]])
    other_heading = 180.0 if not west else 0.0
    step = parse(wording.turn_then_walk(12, 3.0))
    pose = TruePose(100.0, 20.0, other_heading)
    assert judge.judge(step, pose).wrong                          # against the planner's way
    assert not judge.judge(step, pose, followed_route_px=other).wrong   # as short: right
    north = TruePose(100.0, 20.0, 270.0)                           # into the corridor's wall
    assert judge.judge(step, north, followed_route_px=other).wrong
    # a followed route much longer than the true one does not excuse the step
    detour = np.concatenate([other[:2], [[20.0 if not west else 180.0, 400.0]], other[2:]])
    assert judge.judge(step, pose, followed_route_px=detour).wrong
    # a look-ahead is judged the same way: its turn, on the way being followed, is right
    ahead = parse(wording.look_ahead(4.0, 3 if west else 9))   # the other way's corner
    assert judge.judge(ahead, pose).wrong
    assert not judge.judge(ahead, pose, followed_route_px=other).wrong
    assert judge.judge(ahead, pose, followed_route_px=detour).wrong
    no_corner = parse(wording.look_ahead(8.0, 3 if west else 9))   # no turn 8 m on
    assert judge.judge(no_corner, pose, followed_route_px=other).wrong
