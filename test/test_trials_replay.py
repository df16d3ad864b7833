"""The open-loop replay's prompts are judged against the recorded walk, like a trial's."""

import numpy as np

from unav_ros.navigation import wording
from unav_ros.navigation.map_planner import load_map_planner
from unav_ros.sim import load_site
from unav_ros.trials.metrics import COLUMNS, longest_silence_s
from unav_ros.trials.replay import score_replay


def test_replay_prompts_are_judged_against_the_recorded_walk(small_site, small_map):
    site = load_site(small_site)
    planner = load_map_planner(small_map).planner
    walk = site.meta['walk']
    route_px = np.asarray(walk['route_px'], float)
    end_s = float(site.table('walk')[-1]['stamp_s'])
    down = wording.turn_then_walk(12, 3.0)                    # the walk starts facing south
    spoken = [
        {'stamp': 0.5, 'duration_s': 4.0,
         'text': wording.route_start(walk['goal'], 14.5, down)},
        {'stamp': 0.6, 'duration_s': 3.0, 'text': wording.turn_then_walk(6, 3.0)},   # wrong
        {'stamp': 5.0, 'duration_s': 3.0, 'text': wording.wrong_way(down)},          # false
        {'stamp': end_s, 'duration_s': 3.0, 'text': wording.arrived(walk['goal'])},
    ]
    routes = [(0.0, route_px), (4.9, route_px[3:])]
    row, judged = score_replay(site, planner, spoken, routes, first_fix_s=0.3)
    assert set(COLUMNS) <= set(row)
    assert [u['wrong'] for u in judged] == [False, True, True, False]
    assert 'from the route' in judged[2]['reason']
    assert row['success'] and row['end'] == 'arrived' and row['wrong_prompts'] == 2
    assert row['final_distance_m'] <= 2.0 and row['replans'] == 1
    assert abs(row['walked_m'] - walk['route_length_m']) < 0.5


def test_longest_silence_counts_only_moving_time_with_nothing_said():
    path = [(0.1 * k, 0.1 * min(k, 50), 0.0, 0.0) for k in range(100)]
    assert abs(longest_silence_s(path, []) - 5.0) < 1e-9             # moving 5 s, then still
    assert abs(longest_silence_s(path, [(2.0, 3.0)]) - 2.0) < 1e-9   # 3.0 .. 5.0
