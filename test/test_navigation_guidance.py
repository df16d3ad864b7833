"""Guidance state machine: a scripted walk through a crafted T-shaped corridor."""

import networkx as nx
import numpy as np
import pytest

from unav_ros.navigation.graph import build_navigable_graph
from unav_ros.navigation.guidance import Guidance, GuidanceConfig
from unav_ros.navigation.route import COMFORT_M, Place, RouteError, RoutePlanner

MPP = 0.05
ORIGIN_M = (2.0, 2.0)   # metres from the floor plan's top-left corner to the corridor's start
PLAN_SIZE_PX = (680, 280)


def px(x, y):
    """Return floor-plan pixels of a point in metres (x right, y down) from ORIGIN_M."""
    return ((x + ORIGIN_M[0]) / MPP, (y + ORIGIN_M[1]) / MPP)


def t_corridor():
    """Return the T corridor's reference positions, walls (px) and graph."""
    pos = {f'c{i}': px(i * 1.5, 0) for i in range(21)}
    pos.update({f'b{i}': px(15, i * 1.5) for i in range(1, 7)})
    pos['closet'] = px(5, 5)
    walls_m = [[(-1, -1), (31, -1)], [(-1, 1), (14, 1)], [(16, 1), (31, 1)],
               [(14, 1), (14, 11)], [(16, 1), (16, 11)], [(14, 11), (16, 11)],
               [(-1, -1), (-1, 1)], [(31, -1), (31, 1)],
               [(4, 4), (6, 4)], [(6, 4), (6, 6)], [(6, 6), (4, 6)], [(4, 6), (4, 4)]]
    walls = np.array([[px(*a), px(*b)] for a, b in walls_m])
    return pos, walls, build_navigable_graph(pos, walls, MPP, clearance_m=0.3, max_edge_m=4.0)


def write_t_corridor_map(map_dir):
    """
    Write the T corridor as a map directory (``unav_ros.mapfile``) and return its path.

    One view per reference position, named ``<position>_v00``, no local features.
    Room 101's view looks east (heading 0), so it is on the traveller's left on arrival.
    """
    from unav_ros import mapfile
    pos, walls, graph = t_corridor()
    frames = list(pos)
    names = [f'{f}_v00' for f in frames]
    headings = np.array([0.0 if f == 'b6' else 90.0 for f in frames])
    views = mapfile.Views(names, frames, np.array([pos[f] for f in frames]), headings,
                          np.zeros((len(frames), 3, 4)),
                          np.tile([640, 360, 400.0, 400.0, 319.5, 179.5], (len(frames), 1)))
    empty = mapfile.ViewFeatures(np.zeros((0, 2), np.float32), np.zeros((0, 8), np.float32),
                                 np.zeros(0, np.float32), np.zeros(0, np.int64))
    dests = [mapfile.Destination('Room 101', *pos['b6'], 'b6_v00'),
             mapfile.Destination('Room 110', *pos['c20'], 'c20_v00'),
             mapfile.Destination('Closet', *pos['closet'], 'closet_v00')]
    data = mapfile.MapData(
        site='T corridor', floor='1', meters_per_pixel=MPP, floorplan_size=PLAN_SIZE_PX,
        T=np.array([[1.0 / MPP, 0.0, 0.0], [0.0, 1.0 / MPP, 0.0]]), views=views,
        features=mapfile.FeatureStore.from_list([empty] * len(frames)),
        landmarks_xyz=np.zeros((0, 3)), boundaries_px=walls, destinations=dests, graph=graph)
    plan = np.full((PLAN_SIZE_PX[1], PLAN_SIZE_PX[0], 3), 250, np.uint8)
    return mapfile.save_map(map_dir, data, floorplan=plan)


#: A traveller who turns exactly as told: the state-machine tests' steps are the plain ones.
EXACT_TURNS = {'over_rotation_deg': 0.0, 'slight_over_rotation_deg': 0.0, 'turn_spread_deg': 0.0}


def t_corridor_planner(comfort_m: float = COMFORT_M) -> RoutePlanner:
    """
    Return a planner for a corridor along y = 0 (x from 0 to 30 m) with a branch south at x = 15.

    Room 101 is at the branch's end (9 m south), its door facing east; Room 110 is at the
    east end of the corridor; Closet is a reference position shut in by walls.
    """
    pos, walls, g = t_corridor()
    places = [Place('Room 101', 'b6', *px(15, 9), facing_deg=0.0),
              Place('Room 110', 'c20', *px(30, 0)),
              Place('Closet', 'closet', *px(5, 5))]
    return RoutePlanner(g, walls, MPP, places, comfort_m=comfort_m)


@pytest.fixture(scope='module')
def planner():
    """Return the T-shaped corridor's planner, built once for this module."""
    return t_corridor_planner()


class Walker:
    """Feeds poses and localization results in time order and records every prompt."""

    def __init__(self, guidance):
        self.g = guidance
        self.t = 0.0
        self.said = []

    def _keep(self, prompts):
        self.said += [p.message for p in prompts]

    def walk(self, xs, ys, heading):
        xs, ys = np.broadcast_arrays(np.atleast_1d(xs), np.atleast_1d(ys))
        for x, y in zip(xs, ys):
            self.t += 1.0
            self._keep(self.g.update_pose(*px(x, y), heading, self.t))

    def fail(self, n):
        for _ in range(n):
            self.t += 1.0
            self._keep(self.g.update_localization(False, self.t))


def test_scripted_walk_with_wrong_way_wrong_turn_and_failures(planner):
    """Prompts in order: start, wrong way, look-ahead, walked past, lost, turn, arrival."""
    g = Guidance(planner, GuidanceConfig(repeat_interval_s=10.0, start_confirmations=1,
                                         replan_confirmations=1))
    w = Walker(g)
    w._keep(g.set_destination('Room 101', w.t))
    assert g.state == 'waiting'
    w.walk(np.arange(2.0, 8.1, 1.0), 0.0, 0.0)          # east along the route
    w.walk(np.arange(7.0, 3.9, -1.0), 0.0, 180.0)       # back west: progress falls 4 m
    w.walk(np.arange(5.0, 19.1, 1.0), 0.0, 0.0)         # east again, past the branch
    w.fail(5)                                           # camera sees nothing for 5 frames
    w.walk(np.arange(19.0, 15.9, -1.0), 0.0, 180.0)     # back to the branch
    w.walk(15.0, np.arange(0.0, 9.1, 1.0), 90.0)        # south to the room
    assert w.said == [
        'Going to Room 101. Waiting to see where you are',
        # the comfortable route keeps 0.6 m from the corridor's walls round the branch's
        # corner: 43 feet to it, not the taut 40
        '!Route to Room 101, 70 feet. Walk straight ahead 43 feet',
        # steps are said from where the walker will be when the sentence ends (this one
        # walks on at 1 m/s): 4 m further west, 49 feet back to the branch
        '!You are going the wrong way. Turn around, then walk 49 feet',
        # the turn is the traveller's to make where the look-ahead said: not said while
        # the re-plan is still being spoken, and counted from where it ends (2.25 m on
        # at 1 m/s); none is said at the corner (test_navigation_steps); 1 m past where
        # it was due, the turn is said
        'In 8 feet, turn right',
        "Sharp right to 5 o'clock, then walk 7 feet",
        # walking on east regardless, 3 m past the branch: a re-plan, said from where the
        # walker will be when it ends (4 m further east)
        '!You are off the route. New route: Turn around, then walk 22 feet',
        '!I cannot see where you are. Please turn slowly.',   # once, not five times
        # found again: the current step from the new heading once a second pose agrees
        # and 'turn slowly' has been heard (x = 16, walking west at 1 m/s: said from where
        # it will be when the sentence ends, past the branch's mouth)
        "Sharp left to 7 o'clock, then walk 9 feet",
        # this walker turns south at the corner while that step is still being said (it
        # does not listen): the next step waits for the sentence to end (a turn said on
        # top of one being said is made on top of it), at y = 4, and is worded from
        # where the walker, still walking at 1 m/s, will be when it ends (y = 8)
        'Walk straight ahead 3 feet',
        "!You have arrived at Room 101, on your left at 9 o'clock",
    ]
    assert g.replans == 2
    assert g.state == 'arrived'
    n = len(w.said)
    w.walk(15.0, 9.0, 90.0)                             # nothing more once arrived
    assert len(w.said) == n


def test_failure_prompt_repeats_after_interval_and_streak_resets(planner):
    """The lost prompt comes after N failures, again only after repeat_interval_s."""
    g = Guidance(planner, GuidanceConfig(failure_streak=3, repeat_interval_s=10.0))
    g.update_pose(*px(2, 0), 0.0, 0.0)
    g.set_destination('Room 110', 0.0)
    said = [(t, p.message) for t in range(1, 16) for p in g.update_localization(False, t)]
    lost = '!I cannot see where you are. Please turn slowly.'
    assert said == [(3, lost), (13, lost)]
    g.update_localization(True, 16.0)
    assert g.update_localization(False, 17.0) == []     # streak restarted at 1


def test_unknown_and_unreachable_destinations(planner):
    """Unknown names get close matches; a shut-in place is a spoken failure."""
    g = Guidance(planner)
    g.update_pose(*px(2, 0), 0.0, 0.0)
    [p] = g.set_destination('Room 11', 1.0)
    assert p.text == 'I do not know Room 11. Did you mean Room 110 or Room 101?'
    assert g.state == 'idle'
    [p] = g.set_destination('Closet', 2.0)
    assert p.message == '!I cannot find a route to Closet from here'
    with pytest.raises(RouteError) as info:
        planner.plan(px(2, 0), 'Closet')
    assert info.value.reason == 'unreachable'
    assert g.state == 'idle'                             # not retried at every pose
    with pytest.raises(RouteError) as info:
        planner.plan(px(5, 5), 'Room 101')             # from inside the closet
    assert info.value.reason == 'unreachable'
    with pytest.raises(RouteError) as info:
        planner.plan(px(10, -5), 'Room 101')           # outside the building: a bad pose
    assert info.value.reason == 'no_start'
    assert planner.place('room 101').name == 'Room 101'   # case and spaces forgiven


def test_start_goes_to_nearest_reachable_node_without_doubling_back(planner):
    """From between two nodes the route heads on, not back to the node behind."""
    r = planner.plan(px(2.2, 0.3), 'Room 110')
    assert r.nodes[0] is None and r.nodes[-1] == 'c20'
    assert np.all(np.diff(r.points_px[:, 0]) > 0)     # always eastwards
    assert r.length_m == pytest.approx(np.hypot(27.8, 0.3), rel=1e-6)
    assert nx.has_path(planner.graph, r.nodes[1], 'c20')


def test_route_never_crosses_walls(planner):
    """From inside the south branch to the east end the route rounds the junction's corner."""
    taut = t_corridor_planner(comfort_m=0.0).plan(px(15, 8), 'Room 110')
    r = planner.plan(px(15, 8), 'Room 110')
    for route, clearance in ((taut, 0.3), (r, COMFORT_M)):
        gap = planner.clearance_index(clearance / MPP).min_distance(route.points_px[:-1],
                                                                    route.points_px[1:])
        assert np.all(gap * MPP >= clearance - 0.1)   # the grid path: 0.1 m cells
    # Taut: much shorter than the L through the corridor centre lines, a little longer than
    # touching the corner at (16, 1) m (it keeps the 0.3 m clearance round it); the
    # comfortable route keeps 0.6 m round it, a little longer again.
    touching = np.hypot(1.0, 7.0) + np.hypot(14.0, 1.0)
    assert touching < taut.length_m < touching + 0.6 < r.length_m < touching + 1.2 < 8 + 15


def test_stop_and_repeat(planner):
    """Stop cancels; repeat says the last step again even within the repeat interval."""
    g = Guidance(planner)
    g.update_pose(*px(2, 0), 0.0, 0.0)
    [start] = g.set_destination('Room 110', 0.0)
    assert g.repeat(1.0) == [start]
    assert [p.text for p in g.stop(2.0)] == ['Navigation stopped']
    assert g.state == 'idle' and g.update_pose(*px(3, 0), 0.0, 3.0) == []


def test_bad_config_rejected(planner):
    """Thresholds are checked when guidance starts."""
    with pytest.raises(ValueError, match='off_route_m'):
        Guidance(planner, GuidanceConfig(off_route_m=0.0))
    with pytest.raises(ValueError, match='units'):
        Guidance(planner, GuidanceConfig(units='yards'))


def test_graph_without_clearance_routes_on_its_own_edges():
    """Without clearance_m on the graph, routes visit the graph's nodes exactly."""
    pos, walls, g = t_corridor()
    del g.graph['clearance_m']
    planner = RoutePlanner(g, walls, MPP, [Place('Room 101', 'b6', *px(15, 9))])
    r = planner.plan(pos['c0'], 'Room 101')
    assert r.nodes[0] == 'c0' and r.nodes[-1] == 'b6'
    np.testing.assert_array_equal(r.points_px, [pos[n] for n in r.nodes])
    assert all(g.has_edge(a, b) for a, b in zip(r.nodes[:-1], r.nodes[1:]))


def test_next_step_is_from_the_traveller_now(planner):
    """Say what is next: the current leg from the traveller's heading and what is left of it."""
    g = Guidance(planner, GuidanceConfig(start_confirmations=1, **EXACT_TURNS))
    assert [p.text for p in g.next_step(0.0)] == ['There is no route. Choose a destination first']
    g.set_destination('Room 101', 0.0)
    assert [p.text for p in g.next_step(0.5)] == [
        'Going to Room 101. Waiting to see where you are']
    g.update_pose(*px(2, 0), 0.0, 1.0)
    assert [p.text for p in g.next_step(1.5)] == ['Walk straight ahead 43 feet']
    g.update_pose(*px(8, 0), 90.0, 3.0)          # 6 m on in 2 s, looking south
    # what is left of the leg to the branch's corner, 23 feet; asked again, the same
    assert [p.text for p in g.next_step(3.5)] == ["Turn left to 9 o'clock, then walk 23 feet"]
    assert [p.text for p in g.next_step(3.6)] == ["Turn left to 9 o'clock, then walk 23 feet"]


def test_pose_outside_the_map_waits_for_a_better_one(planner):
    """A pose that sees no reference position is retried with the next pose."""
    g = Guidance(planner)
    g.update_pose(*px(10, -5), 0.0, 0.0)               # outside the building
    [p] = g.set_destination('Room 110', 1.0)
    assert p.message == '!I cannot find a route to Room 110 from here'
    assert g.state == 'waiting'
    assert g.update_pose(*px(10, -5), 0.0, 2.0) == []   # same prompt: rate-limited
    assert g.update_pose(*px(2, 0), 0.0, 3.0) == []     # inside: the first start pose
    [p] = g.update_pose(*px(2.5, 0), 0.0, 4.0)          # two agree (start_confirmations)
    assert p.text.startswith('Route to Room 110, ') and g.state == 'navigating'


def test_a_route_starts_only_when_two_poses_agree(planner):
    """One wrong first localization must not choose the route's first words."""
    g = Guidance(planner)
    g.set_destination('Room 110', 0.0)
    assert g.update_pose(*px(2, 0), 0.0, 0.5) == []     # one pose: not yet
    assert g.update_pose(*px(4.5, 0), 0.0, 1.5) == []   # 2.5 m away: they disagree
    [p] = g.update_pose(*px(4.8, 0), 0.0, 2.0)          # these two agree (within 1 m)
    assert p.text.startswith('Route to Room 110, ')
    assert g.route.points_px[0] == pytest.approx(px(4.8, 0))


def test_found_again_the_step_waits_for_a_second_agreeing_pose(planner):
    """After 'turn slowly', one pose (often wrong, from a camera at a wall) says nothing."""
    g = Guidance(planner, GuidanceConfig(start_confirmations=1, **EXACT_TURNS))
    w = Walker(g)
    w.walk(2.0, 0.0, 0.0)
    w._keep(g.set_destination('Room 101', w.t))
    w.fail(3)
    assert w.said[-1] == '!I cannot see where you are. Please turn slowly.'
    n = len(w.said)
    w.walk(20.0, 0.0, 200.0)     # a wrong fix far down the corridor, heading back
    w.walk(2.0, 0.0, 10.0)       # the next disagrees with it: still nothing said
    assert w.said[n:] == []
    w.walk(2.0, 0.0, 15.0)       # this one agrees, but 'turn slowly' is not heard yet
    assert w.said[n:] == [] and w.t < g._lost_heard_s, (w.t, g._lost_heard_s)
    while w.t + 1.0 < g._lost_heard_s:   # a step said now would be heard after it, from a
        w.walk(2.0, 0.0, 15.0)           # heading the traveller has turned away from
    assert w.said[n:] == []
    w.walk(2.0, 0.0, 25.0)       # the first agreeing pose once it is heard: the step
    assert len(w.said) == n + 1 and 'walk' in w.said[-1].lower(), w.said[n:]


def test_a_look_ahead_counts_from_where_its_sentence_ends(planner):
    """Walking at 1 m/s, the spoken distance plus the walk while it is said reach the turn."""
    g = Guidance(planner, GuidanceConfig(start_confirmations=1))
    w = Walker(g)
    w.walk(2.0, 0.0, 0.0)
    w._keep(g.set_destination('Room 101', w.t))
    corner_m = g.legs[1].start_m
    for x in np.arange(3.0, 12.1, 0.5):
        w.t += 0.5
        said = [p for p in g.update_pose(*px(x, 0.0), 0.0, w.t) if p.kind == 'look_ahead']
        if said:
            break
    [ahead] = said
    feet = int(ahead.text.split()[1])
    spoken_s = len(ahead.text.split()) * 0.45   # guidance.SECONDS_PER_WORD
    # the walker is at g.progress_m when it is said and walks spoken_s more at 1 m/s;
    # within rounding to a foot, plus the 0.5 m the pose steps by
    # (said from where it stands, the words sent it 2.25 m past the corner)
    assert g.progress_m + spoken_s + feet * 0.3048 == pytest.approx(corner_m, abs=0.65)


def test_a_corner_reached_before_the_last_step_is_walked_waits_for_it(planner):
    """A step said just short of a corner is not followed at once by the corner's turn."""
    g = Guidance(planner, GuidanceConfig(start_confirmations=1, look_ahead_m=0.0,
                                         **EXACT_TURNS))
    g.update_pose(*px(2.0, 0.0), 0.0, 0.0)
    g.set_destination('Room 101', 0.0)
    due_m = g.legs[1].start_m - g.config.turn_radius_m     # the turn is said from here on
    heading = g.legs[0].heading_deg
    assert g.update_pose(*g._point_at(due_m - 0.1), heading, 20.0) == []   # standing
    [step] = g.next_step(30.0)                             # asked: the rest of the leg
    assert g._leg == 0 and 'walk' in step.text.lower(), step.text
    # 0.2 m on, past where the turn is due, while that step is still being said: no
    # second step on top of it (it was said at once, and turned on top of the first)
    assert g.update_pose(*g._point_at(due_m + 0.1), heading, 31.0) == []
    [turn] = g.update_pose(*g._point_at(due_m + 0.7), heading, 40.0)   # walked on: the turn
    assert g._leg == 1 and 'right' in turn.text.lower(), turn.text


def test_no_turn_is_said_while_the_last_step_is_still_being_said(planner):
    """A corner reached while a step is being spoken waits for its end, however far walked."""
    g = Guidance(planner, GuidanceConfig(start_confirmations=1, look_ahead_m=0.0,
                                         **EXACT_TURNS))
    g.update_pose(*px(2.0, 0.0), 0.0, 0.0)
    g.set_destination('Room 101', 0.0)
    due_m = g.legs[1].start_m - g.config.turn_radius_m
    heading = g.legs[0].heading_deg
    assert g.update_pose(*g._point_at(due_m - 0.7), heading, 20.0) == []
    [step] = g.next_step(30.0)
    spoken_until = g._walk_start_s
    assert g._leg == 0 and spoken_until > 31.0, (step.text, spoken_until)
    # 0.8 m on, past where the turn is due, with the sentence not yet ended: a turn said
    # now is queued behind it and made on top of it (closed-loop trials, perfect
    # localizer: two 'turn left to 10 o'clock' in a row turned a traveller 150 deg)
    assert g.update_pose(*g._point_at(due_m + 0.1), heading, 31.0) == []
    [turn] = g.update_pose(*g._point_at(due_m + 0.2), heading, spoken_until + 0.1)
    assert g._leg == 1 and 'right' in turn.text.lower(), turn.text


def test_route_start_is_not_replaced_in_the_speech_queue_by_the_next_step(planner):
    """The speech is busy: the route start waits, then the look-ahead comes; both are said."""
    from unav_ros.speech.prompt_queue import PromptQueue
    queue = PromptQueue()
    g = Guidance(planner)
    w = Walker(g)
    w.walk(2.0, 0.0, 0.0)
    for p in g.set_destination('Room 101', w.t):
        queue.put(p.message)
    w.walk(np.arange(3.0, 12.1, 1.0), 0.0, 0.0)       # nothing taken from the queue yet
    for message in w.said:
        queue.put(message)
    assert w.said == ['In 12 feet, turn right']
    assert queue.pending() == ['Route to Room 101, 70 feet. Walk straight ahead 43 feet',
                               'In 12 feet, turn right']


def test_a_suspect_pose_during_navigation_is_not_said_unreachable(planner):
    """Once routed, a pose with no route (shut in, or outside) waits for the next pose."""
    g = Guidance(planner, GuidanceConfig(replan_interval_s=0.0, start_confirmations=1,
                                         replan_confirmations=1))
    g.update_pose(*px(2, 0), 0.0, 0.0)
    [start] = g.set_destination('Room 101', 0.0)
    assert start.text.startswith('Route to Room 101')
    assert g.update_pose(*px(5, 5), 0.0, 10.0) == []    # from the closet: no route
    assert g.state == 'waiting' and g.route is None
    [again] = g.update_pose(*px(3, 0), 0.0, 20.0)
    assert again.text.startswith('Route to Room 101') and g.state == 'navigating'
    # the same place with no route, pose after pose: said like lost localization
    said = [g.update_pose(*px(5, 5), 0.0, 30.0 + k) for k in range(3)]
    assert said[0] == [] and said[1] == []
    assert [p.kind for p in said[2]] == ['lost'], said


def test_a_re_plan_needs_two_poses_astray(planner):
    """One pose walking back says nothing; the second in a row re-plans."""
    g = Guidance(planner, GuidanceConfig(start_confirmations=1))
    g.update_pose(*px(2, 0), 0.0, 0.0)
    g.set_destination('Room 110', 0.0)
    for t, x in enumerate((5.0, 8.0), start=1):
        assert g.update_pose(*px(x, 0), 0.0, float(t)) == []
    assert g.update_pose(*px(4, 0), 180.0, 3.0) == []      # 4 m back: not believed yet
    assert g.update_pose(*px(8, 0), 0.0, 4.0) == [] and g.replans == 0   # it was wrong
    assert g.update_pose(*px(4, 0), 180.0, 5.0) == []
    [p] = g.update_pose(*px(3.5, 0), 180.0, 6.0)            # two in a row: walking back
    assert p.kind == 'replan' and p.text.startswith('You are going the wrong way')


def test_a_first_leg_of_a_step_is_skipped(planner):
    """At a corner, the route starts with the turn, not 'walk 1 foot' and a turn at once."""
    g = Guidance(planner, GuidanceConfig(start_confirmations=1, **EXACT_TURNS))
    g.update_pose(*px(14.6, 0.0), 0.0, 0.0)                 # 0.4 m before the branch
    [start] = g.set_destination('Room 101', 0.0)
    assert start.text.endswith("Turn right to 3 o'clock, then walk 29 feet"), start.text
    assert g.update_pose(*px(14.6, 0.0), 0.0, 1.0) == []    # nothing more while standing


def test_imprecise_poses_are_not_used(planner):
    """A pose with a large position sigma moves nothing; a streak of them is 'lost'."""
    g = Guidance(planner, GuidanceConfig(start_confirmations=1, failure_streak=3))
    g.update_pose(*px(2, 0), 0.0, 0.0, sigma_m=0.05)
    g.set_destination('Room 110', 0.0)
    assert g.update_pose(*px(9, 6), 90.0, 1.0, sigma_m=1.0) == []   # a weighted-average fix
    assert g.update_pose(*px(9, 6), 90.0, 2.0, sigma_m=1.0) == []
    assert g.position_px == pytest.approx(px(2, 0)) and g.replans == 0
    [lost] = g.update_pose(*px(9, 6), 90.0, 3.0, sigma_m=1.0)
    assert lost.kind == 'lost'
    g.update_pose(*px(3, 0), 0.0, 4.0, sigma_m=0.1)                # a precise one: used
    assert g.position_px == pytest.approx(px(3, 0)) and g.imprecise == 0


def test_a_step_whose_leg_end_is_behind_a_wall_aims_at_the_route_in_sight():
    """Beside the leg behind a wall stub, the step aims at the route past the stub."""
    pos = {f'c{i}': px(i * 1.5, 0) for i in range(13)}
    walls_m = [[(-1, -1.5), (19, -1.5)], [(-1, 1.5), (19, 1.5)], [(-1, -1.5), (-1, 1.5)],
               [(19, -1.5), (19, 1.5)], [(8, 0.5), (8, 1.5)]]   # a stub from the south wall
    walls = np.array([[px(*a), px(*b)] for a, b in walls_m])
    graph = build_navigable_graph(pos, walls, MPP, clearance_m=0.3, max_edge_m=4.0)
    corridor = RoutePlanner(graph, walls, MPP, [Place('End', 'c12', *px(18, 0))])
    g = Guidance(corridor, GuidanceConfig(start_confirmations=1))
    g.update_pose(*px(0.5, 0), 0.0, 0.0)
    [start] = g.set_destination('End', 0.0)
    assert 'walk straight ahead' in start.text.lower()
    g.update_pose(*px(7.5, 1.2), 0.0, 1.0)   # behind the stub, facing east (heading 0)
    [step] = g.next_step(2.0)
    # the leg's end (18, 0) and the leg's own heading (east) both run into the stub; the
    # route at x ~ 8.25 is in sight at about 58 deg left: 10 o'clock, or 9 o'clock to the
    # route's centre line first; either way the step as spoken keeps the body off the stub
    assert "10 o'clock" in step.text or "9 o'clock" in step.text, step.text
    hour = 10 if "10 o'clock" in step.text else 9
    feet = float(step.text.split('walk ')[1].split()[0])
    assert corridor.body_hit_m(px(7.5, 1.2), hour * 30.0, feet * 0.3048) is None
    here = np.array(px(7.5, 1.2))
    assert not corridor.is_clear(here, np.array(px(18, 0)))
    assert not corridor.is_clear(here, here + np.array([3.0 / MPP, 0.0]))


def test_square_hits_count_walls_met_squarely_not_trailed_ones(planner):  # noqa: F811
    """The walls a spoken step would walk into: met at > 30 deg, not at a wall's very end."""
    here = np.array(px(5.0, 0.0))

    def ahead(heading_deg, metres):
        h = np.radians(heading_deg)
        return here + np.array([np.cos(h), np.sin(h)]) * metres / MPP

    assert planner.square_hit_m(here, ahead(90.0, 3.0)) == pytest.approx(1.0)  # south wall
    assert planner.square_hit_m(here, ahead(90.0, 0.8)) is None               # stops short
    assert planner.square_hit_m(here, ahead(20.0, 5.0)) is None   # 20 deg: trailed
    assert planner.square_hit_m(here, ahead(45.0, 3.0)) == pytest.approx(2 ** 0.5, abs=1e-6)
    corner = np.array(px(13.0, 0.0))   # due east of it, the branch's west wall ends at y = 1
    jamb = np.array(px(14.0, 1.0))
    assert planner.square_hit_m(corner, corner + 2.5 * (jamb - corner)) is None


def test_the_body_meets_a_jamb_that_the_centre_line_misses(planner):
    """A walk 5 cm beside the branch's corner: the line passes it, the body does not."""
    beside, middle = px(14.05, 0.0), px(15.0, 0.0)
    assert planner.square_hit_m(beside, px(14.05, 3.0)) is None       # the jamb's last 10 cm
    assert planner.body_hit_m(beside, 90.0, 3.0) == pytest.approx(1.0, abs=0.05)
    assert planner.body_hit_m(middle, 90.0, 5.0) is None               # down the branch
    assert planner.is_clear(beside, px(14.05, 5.0))
    assert not planner.walk_is_clear(beside, px(14.05, 5.0))
    assert planner.walk_is_clear(middle, px(15.0, 5.0))


def two_corridors():
    """Two corridors (y in -1..1 and 1..3, x in 0..12) joined by a door at x = 4..5."""
    pos = {f'a{i}': px(0.5 + i, 0.0) for i in range(12)}
    pos.update({f'b{i}': px(0.5 + i, 2.0) for i in range(12)})
    walls_m = [[(0, -1), (12, -1)], [(0, 3), (12, 3)], [(0, -1), (0, 3)], [(12, -1), (12, 3)],
               [(0, 1), (4, 1)], [(5, 1), (12, 1)]]
    walls = np.array([[px(*a), px(*b)] for a, b in walls_m])
    graph = build_navigable_graph(pos, walls, MPP, clearance_m=0.3, max_edge_m=2.5)
    return RoutePlanner(graph, walls, MPP, [Place('East', 'b11', *px(11.5, 2.0))])


def test_walked_past_the_door_with_the_route_behind_the_wall_is_off_the_route():
    """1.4 m from the route but with the wall between: re-planned, not steered into it."""
    g = Guidance(two_corridors(), GuidanceConfig(start_confirmations=1,
                                                 replan_confirmations=2))
    g.update_pose(*px(1.0, 0.0), 0.0, 0.0)
    [start] = g.set_destination('East', 0.0)
    assert 'Route to East' in start.text
    said = []
    for k, x in enumerate(np.arange(1.5, 8.01, 0.5)):     # east along the first corridor
        said += [p.text for p in g.update_pose(*px(x, 0.6), 0.0, 1.0 + k)]
    assert any('off the route' in text for text in said), said
    # the new route leads back west to the door: the step turns the traveller around
    replan = next(text for text in said if 'off the route' in text)
    assert 'Turn around' in replan or "o'clock" in replan
    assert g.route.points_px[:, 0].min() <= px(5.0, 0)[0]


def test_the_next_step_follows_a_walked_step_once_the_traveller_stands(planner):
    """A step shortened before a wall is followed by the next once walked, without asking."""
    g = Guidance(planner, GuidanceConfig(start_confirmations=1, **EXACT_TURNS))
    g.update_pose(*px(3.0, 0.7), 80.0, 0.0)       # facing the south wall, 0.3 m from it
    [start] = g.set_destination('Room 101', 0.0)
    # 9 o'clock: heading 350, away from the wall and down the corridor; 22 feet, short of
    # the branch (the leg's end, 12 m on) where the route turns
    assert start.text.endswith("Turn left to 9 o'clock, then walk 22 feet"), start.text
    h = np.radians(350.0)
    step = np.array([np.cos(h), np.sin(h)]) * 22 * 0.3048 / MPP   # the step, in pixels
    here = np.array(px(3.0, 0.7), float)
    assert g.update_pose(*here, 80.0, 1.0) == []           # the sentence is still being said
    assert g.update_pose(*here, 350.0, 7.0) == []          # heard and turned: it walks now
    assert g.update_pose(*(here + 0.5 * step), 350.0, 10.0) == []   # half way
    assert g.update_pose(*(here + step), 350.0, 13.0) == []  # at its end, but still moving
    [nxt] = g.update_pose(*(here + step), 350.0, 13.5)      # standing there: the next step
    assert nxt.kind == 'step' and 'walk' in nxt.text.lower(), nxt


def test_reconfigure_changes_the_next_prompt_and_keeps_a_bad_config_out(planner):
    """A new config (units, thresholds) applies from the next prompt; a bad one changes nothing."""
    g = Guidance(planner, GuidanceConfig(start_confirmations=1, **EXACT_TURNS))
    g.set_destination('Room 101', 0.0)
    g.update_pose(*px(2, 0), 0.0, 1.0)
    assert [p.text for p in g.next_step(1.5)] == ['Walk straight ahead 43 feet']
    config = GuidanceConfig(units='meters', start_confirmations=1, **EXACT_TURNS)
    g.reconfigure(config)
    assert [p.text for p in g.next_step(2.0)] == ['Walk straight ahead 13 meters']
    config.units = 'feet'    # the guidance keeps its own copy
    assert g.config.units == 'meters'
    with pytest.raises(ValueError, match='arrival_radius_m must be > 0'):
        g.reconfigure(GuidanceConfig(arrival_radius_m=0.0))
    assert g.config.units == 'meters' and g.config.arrival_radius_m == 1.5
    assert [p.text for p in g.next_step(2.5)] == ['Walk straight ahead 13 meters']


def test_arrival_needs_two_poses_at_the_destination(planner):
    """One pose at the door (a look-alike fix) does not say arrival; two in a row do."""
    g = Guidance(planner, GuidanceConfig(start_confirmations=1, **EXACT_TURNS))
    g.update_pose(*px(2.0, 0.0), 0.0, 0.0)
    g.set_destination('Room 110', 0.0)
    assert g.update_pose(*px(29.5, 0.0), 0.0, 20.0) == [] and g.state == 'navigating'
    g.update_pose(*px(3.0, 0.0), 0.0, 20.5)        # the next pose: back where it was
    assert g.state == 'navigating'
    assert g.update_pose(*px(29.5, 0.0), 0.0, 40.0) == []
    [arrived] = g.update_pose(*px(29.6, 0.0), 0.0, 40.5)
    assert g.state == 'arrived' and 'arrived' in arrived.text, arrived.text
