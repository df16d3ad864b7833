"""The walking cost field, comfortable paths and steps chosen for an imprecise traveller."""

import re

import numpy as np
import pytest

from test_navigation_guidance import EXACT_TURNS, MPP, px, t_corridor_planner, Walker
from unav_ros.geometry import heading_unit_px
from unav_ros.navigation.goal_field import GoalField, simplify, wall_distance_px
from unav_ros.navigation.guidance import Guidance, GuidanceConfig
from unav_ros.navigation.step_choice import choose_step, TurnError

# a room (0..6 m square) with a 1 m door in its east wall, y from 2.5 to 3.5 m, and a
# corridor beyond it; walls in pixels of MPP
ROOM = np.array([[[0, 0], [6, 0]], [[0, 0], [0, 6]], [[0, 6], [6, 6]],
                 [[6, 0], [6, 2.5]], [[6, 3.5], [6, 6]],
                 [[8, 0], [8, 6]]], float) / MPP


def test_goal_field_costs_walking_distance_and_goes_through_the_middle_of_the_door():
    """The cost grows with the walk left; the cheapest path keeps off walls and jambs."""
    goal = np.array([7.0, 3.0]) / MPP
    route = np.array([[1.0, 1.0], [5.5, 3.0], [7.0, 3.0]]) / MPP
    field = GoalField(ROOM, route, MPP)
    assert field.ok
    cost = field.at(np.array([[7.0, 3.0], [5.0, 3.0], [2.0, 3.0], [1.0, 1.0]]) / MPP)
    assert cost[0] < 0.2
    assert cost[0] < cost[1] < cost[2] < cost[3]
    assert cost[2] == pytest.approx(5.0, abs=0.6)   # 5 m, a little more beside walls
    path = field.path_from(np.array([1.0, 1.0]) / MPP) * MPP
    assert np.linalg.norm(path[-1] - goal * MPP) < 0.15
    # it passes the door (x = 6 m) within 0.1 m of its middle (y = 3 m) ...
    i = np.flatnonzero(np.diff(np.sign(path[:, 0] - 6.0)))[0]
    t = (6.0 - path[i, 0]) / (path[i + 1, 0] - path[i, 0])
    assert abs(path[i, 1] + t * (path[i + 1, 1] - path[i, 1]) - 3.0) < 0.1
    # ... and keeps at least the body's radius from every wall
    dense = np.concatenate([np.linspace(a, b, 20) for a, b in zip(path[:-1], path[1:])])
    assert wall_distance_px(dense / MPP, ROOM).min() * MPP >= 0.25 - 0.08


def test_goal_field_shut_in_goal_is_not_ok():
    """A goal inside a closed box is reachable from nowhere."""
    box = np.array([[[0, 0], [1, 0]], [[1, 0], [1, 1]], [[1, 1], [0, 1]], [[0, 1], [0, 0]]],
                   float) * 0.6 / MPP
    field = GoalField(box, np.array([[-2.0, -2.0], [0.3, 0.3]]) / MPP, MPP)
    assert not field.ok


def test_simplify_keeps_corners_and_drops_collinear_points():
    """Douglas-Peucker: a staircase within tolerance becomes its two ends and the corner."""
    pts = np.array([[0, 0], [1, 0.02], [2, 0], [3, 0], [3, 1], [3, 2]], float)
    assert simplify(pts, 0.05).tolist() == [[0, 0], [3, 0], [3, 2]]


def _contacts(origin_px, heading_deg, hour, walk_m, error):
    """Tell, for each way the traveller makes the turn, whether the body touches a wall."""
    turns, _ = error.made(30.0 * (hour % 12 if hour % 12 <= 6 else hour % 12 - 12))
    out = []
    for turn in turns:
        u = heading_unit_px(heading_deg + turn)
        s = np.linspace(0.0, walk_m, 60) / MPP
        gap = wall_distance_px(origin_px + np.outer(s, u), ROOM) * MPP
        out.append(bool((gap < 0.25).any()))
    return out


def test_a_step_out_of_a_room_works_however_the_turn_is_made():
    """From the room towards the door: every one of the traveller's turns misses the jambs."""
    route = np.array([[2.0, 4.5], [5.5, 3.0], [7.0, 3.0]]) / MPP
    field = GoalField(ROOM, route, MPP)
    origin = np.array([2.0, 4.5]) / MPP
    error = TurnError()
    hour, walk_m, cost = choose_step(field, origin, 90.0, 5.5, error)   # facing south
    assert not any(_contacts(origin, 90.0, hour, walk_m, error))
    assert cost < float(field.at(origin[None])[0]) - 1.0   # it gets well on
    # the nearest hour to the door's middle, walked the whole way, meets a jamb or a wall
    # when the turn is made 17 deg too far
    direct = np.degrees(np.arctan2(3.0 - 4.5, 6.0 - 2.0)) % 360.0
    nearest = int(round(((direct - 90.0) % 360.0) / 30.0)) % 12 or 12
    assert _contacts(origin, 90.0, nearest, 5.5, error)[1]


def test_steps_expect_the_turn_error():
    """Facing back down the corridor: a traveller expected to over-rotate gets a shorter walk."""
    planner = t_corridor_planner()
    said = {}
    for name, kw in (('exact', EXACT_TURNS), ('default', {})):
        g = Guidance(planner, GuidanceConfig(start_confirmations=1, **kw))
        w = Walker(g)
        w.walk(4.0, 0.0, 180.0)                      # facing west, the route goes east
        said[name] = g.set_destination('Room 110', w.t)[0].text
    assert said['exact'].endswith('Turn around, then walk 85 feet'), said
    # made 17 deg too far the turn heads into the corridor's side: a shorter walk first
    assert 'Turn around' in said['default'] and _feet(said['default']) < 80, said


def _feet(text):
    return int(re.findall(r'(\d+) feet', text)[-1])   # the step's, not the route's


def test_a_step_said_while_walking_is_worded_from_where_the_sentence_ends():
    """Walking on at 1 m/s, the traveller makes the step about 4 m further on."""
    planner = t_corridor_planner()
    said = {}
    for name, x in (('standing', 2.0), ('walking', 2.5)):
        g = Guidance(planner, GuidanceConfig(start_confirmations=1, **EXACT_TURNS))
        g.update_pose(*px(2.0, 0.0), 0.0, 0.0)
        g.set_destination('Room 101', 0.0)   # along the corridor to the branch, 13 m
        g.update_pose(*px(2.0, 0.0), 0.0, 10.0)
        g.update_pose(*px(x, 0.0), 0.0, 10.5)
        said[name] = g.next_step(10.6)[0].text
    standing, walking = _feet(said['standing']), _feet(said['walking'])
    # 0.5 m on, then 9 words at 0.45 s each at 1 m/s: about 4.5 m, 15 feet
    assert 12 <= standing - walking <= 17, said


def test_a_view_cost_ends_a_step_before_the_wall_it_faces():
    """With view_cost_m, a walk to a corridor's corner stops where the camera sees more."""
    # a corridor east (y 2..4 m) ending in a wall at x = 10 m, the route turning north
    # into a side corridor (x 8..10 m) there
    walls = np.array([[[0, 2], [10, 2]], [[0, 4], [8, 4]], [[10, 2], [10, 12]],
                      [[8, 4], [8, 12]]], float) / MPP
    route = np.array([[1.0, 3.0], [9.0, 3.0], [9.0, 11.0]]) / MPP
    field = GoalField(walls, route, MPP)
    origin = np.array([1.0, 3.0]) / MPP
    exact = TurnError(0.0, 0.0, 0.0, 0.0)
    plain = choose_step(field, origin, 0.0, 8.0, exact)
    viewed = choose_step(field, origin, 0.0, 8.0, exact, view_clear_m=1.5, view_cost_m=1.5)
    assert plain[0] == viewed[0] == 12                     # straight ahead either way
    # without it the walk ends 1 m from the end wall; with it, at least 1 m from it
    assert 10.0 - (1.0 + plain[1]) < 1.01, plain
    assert 10.0 - (1.0 + viewed[1]) >= 1.0 + 0.49, viewed
    assert viewed[1] < plain[1]
