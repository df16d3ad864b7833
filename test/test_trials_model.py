"""The in-process trial with a localizer model: its model, and a trial that arrives."""

import math

import numpy as np

from unav_ros.navigation.map_planner import load_map_planner
from unav_ros.sim import load_site
from unav_ros.trials.grammar import parse
from unav_ros.trials.localizer_model import BANDS, LocalizerModel, PERFECT, view_depth_m
from unav_ros.trials.model_run import default_params_file, node_parameters, run_model_trial
from unav_ros.trials.scenario import make_trials

ROOM = np.array([[(0, 0), (4, 0)], [(4, 0), (4, 3)], [(4, 3), (0, 3)], [(0, 3), (0, 0)]],
                float)


def test_view_depth_follows_floor_plan_headings():
    # heading 0 = +x; floor-plan headings turn clockwise, so 90 looks to -y (south)
    assert math.isclose(view_depth_m(ROOM, 1.0, 1.0, 0.0), 3.0)
    assert math.isclose(view_depth_m(ROOM, 1.0, 1.0, 90.0), 1.0)
    assert math.isclose(view_depth_m(ROOM, 1.0, 1.0, 270.0), 2.0)
    assert view_depth_m(ROOM[:1], 1.0, 1.0, 270.0) == math.inf


def test_model_at_a_wall_answers_with_look_alikes_that_stay_and_precisely_in_the_open():
    """
    Facing a wall 0.3 m ahead, about half the frames answer, some at a look-alike place.

    Standing there, the look-alike is the same place every frame; over many places
    about the band's share are outliers, with fewer inliers than the good fixes.
    Facing 3.5 m of room, nearly every frame answers within centimetres.
    """
    model = LocalizerModel(ROOM, np.random.default_rng(0))
    far = [model.localize(0.5, 1.5, 0.0) for _ in range(400)]       # wall 3.5 m ahead
    assert sum(f is not None for f in far) / 400 > 0.95
    errors = [math.hypot(f[0] - 0.5, f[1] - 1.5) for f in far if f is not None]
    assert np.median(errors) < 0.1
    assert model.band(0.3) is BANDS[0] and model.band(10.0) is BANDS[-1]
    near = [model.localize(3.7, 1.5, 0.0) for _ in range(400)]      # wall 0.3 m ahead
    answered = [f for f in near if f is not None]
    assert 0.35 < len(answered) / 400 < 0.65
    wrong = {(round(f[0], 9), round(f[1], 9)) for f in answered
             if math.hypot(f[0] - 3.7, f[1] - 1.5) > 1.0}
    assert len(wrong) <= 1                                           # one place, one answer
    # and about one inlier count: the place's, give or take the frame (a look-alike strong
    # enough to re-localize the tracker is so every frame, or never)
    y = next(y for y in np.arange(0.25, 3.0, 1.0) if _look_alike_at(model, 3.7, y))
    stand = [f[3] for f in (model.localize(3.7, y, 0.0) for _ in range(200))
             if f is not None and math.hypot(f[0] - 3.7, f[1] - y) > 1.0]
    assert len(stand) > 50 and np.std(np.log(stand)) < 0.4, np.std(np.log(stand))
    fine = LocalizerModel(ROOM, np.random.default_rng(1), cell_m=0.01)
    fixes = [(y, fine.localize(3.7, y, 0.0)) for y in np.linspace(0.1, 2.9, 2000)]
    fixes = [(y, f) for y, f in fixes if f is not None]
    out = [math.hypot(f[0] - 3.7, f[1] - y) > 1.0 for y, f in fixes]
    assert abs(np.mean(out) - BANDS[0].outlier) < 0.05
    inliers = np.array([f[3] for _, f in fixes])
    assert np.median(inliers[np.array(out)]) < 0.5 * np.median(inliers[~np.array(out)])
    # places differ more than frames at one place do
    assert np.std(np.log(inliers[np.array(out)])) > 0.4
    # with the map's panoramas, a look-alike fix lies near one of them (inside the building)
    places = np.array([[1.0, 1.0], [2.0, 2.5]])
    mapped = LocalizerModel(ROOM, np.random.default_rng(2), cell_m=0.01, places_m=places)
    wrong = [f for f in (mapped.localize(3.7, y, 0.0) for y in np.linspace(0.1, 2.9, 500))
             if f is not None and math.hypot(f[0] - 3.7, f[1] - 1.5) > 1.5]
    assert len(wrong) > 20
    assert all(np.hypot(*(places - f[:2]).T).min() < 0.6 for f in wrong)
    perfect = LocalizerModel(ROOM, np.random.default_rng(0), PERFECT, sigma_yaw_deg=0.0)
    assert perfect.localize(3.7, 1.5, 10.0)[:3] == (3.7, 1.5, 10.0)


def _look_alike_at(model, x, y):
    """Tell whether the model answers a look-alike place there (facing +x)."""
    answers = [model.localize(x, y, 0.0) for _ in range(20)]
    return any(f is not None and math.hypot(f[0] - x, f[1] - y) > 1.0 for f in answers)


def test_node_parameters_merge_the_sections_that_reach_the_node(tmp_path):
    path = tmp_path / 'params.yaml'
    path.write_text('/**:\n  ros__parameters:\n    units: meters\n    a: 1\n'
                    '/**/planner_node:\n  ros__parameters:\n    units: feet\n'
                    '/**/speech_node:\n  ros__parameters:\n    voice: en-us\n')
    assert node_parameters(path, 'planner_node') == {'units': 'feet', 'a': 1}
    assert node_parameters(path, 'speech_node') == {'units': 'meters', 'a': 1,
                                                    'voice': 'en-us'}
    assert node_parameters(path, 'voice_node') == {'units': 'meters', 'a': 1}


def test_model_trial_uses_the_shipped_parameters_and_arrives(small_site, small_map, tmp_path):
    params = node_parameters(default_params_file(), 'planner_node')
    assert params['units'] == 'feet' and params['arrival_radius_m'] > 0
    site = load_site(small_site)
    planner = load_map_planner(small_map).planner
    specs = make_trials(site, planner, 0, 12, deviation_share=0.0)
    spec = min(specs, key=lambda s: s.route_m)
    result = run_model_trial(site, small_map, spec, tmp_path / 'trial', perfect=True)
    m = result.metrics
    assert m['localizer'] == 'perfect' and m['unknown_sentences'] == 0
    assert m['success'], [u.text for u in result.utterances]
    assert m['final_distance_m'] <= 2.0 and m['collisions'] == 0
    assert (tmp_path / 'trial' / 'trial.json').exists()
    # speech as speech_node speaks: one sentence at a time, each one understood
    for a, b in zip(result.utterances, result.utterances[1:]):
        assert b.start_s >= a.end_s - 1e-6
    assert all(parse(u.text) for u in result.utterances)
    assert result.routes and result.fixes and len(result.raw_fixes) >= len(result.fixes)
    assert len(result.answers) == result.metrics['frames']
    assert sum(a['ok'] for a in result.answers) == len(result.raw_fixes)


def test_an_arrival_said_before_the_time_limit_is_heard_to_its_end(
        small_site, small_map, tmp_path):
    """
    The limit falls inside "You have arrived": the traveller still hears it and arrives.

    Begun after the limit, it is not said in time: a timeout.
    """
    from unav_ros.trials.runner import TrialSettings
    site = load_site(small_site)
    planner = load_map_planner(small_map).planner
    spec = min(make_trials(site, planner, 0, 12, deviation_share=0.0), key=lambda s: s.route_m)
    full = run_model_trial(site, small_map, spec, tmp_path / 'full', perfect=True)
    [arrival] = [u for u in full.utterances if u.kind == 'arrived']
    assert full.metrics['success'] and arrival.end_s - arrival.start_s > 1.0
    inside = run_model_trial(site, small_map, spec, tmp_path / 'inside',
                             TrialSettings(time_limit_s=arrival.start_s + 0.5), perfect=True)
    assert inside.metrics['end'] == 'arrived' and inside.metrics['success']
    before = run_model_trial(site, small_map, spec, tmp_path / 'before',
                             TrialSettings(time_limit_s=arrival.start_s - 0.5), perfect=True)
    assert before.metrics['end'] == 'timeout' and not before.metrics['success']
