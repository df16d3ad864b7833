"""The pose gate: implausible jumps are held back until confirmed, in guidance too."""

import pytest

from test_navigation_guidance import planner, px, Walker  # noqa: F401 (pytest fixture)
from unav_ros.navigation import wording
from unav_ros.navigation.guidance import Guidance, GuidanceConfig
from unav_ros.navigation.pose_gate import PoseGate


def test_first_and_walkable_poses_are_believed():
    gate = PoseGate(max_speed_mps=2.0, slack_m=3.0, confirmations=2)
    assert gate.admit(100.0, 50.0, 0.0)                 # nothing to compare with
    assert gate.admit(104.9, 50.0, 1.0)                 # 4.9 m in 1 s: within 3 + 2 m
    assert not gate.admit(110.0, 50.0, 2.0)             # 5.1 m in 1 s: held back
    assert gate.admit(104.9, 62.0, 6.0)                 # 12 m in 5 s: within 3 + 10 m


def test_a_single_outlier_is_dropped_and_the_track_goes_on():
    gate = PoseGate(confirmations=2)
    assert gate.admit(0.0, 0.0, 0.0)
    assert not gate.admit(14.0, 0.0, 1.0)               # a look-alike place 14 m away
    assert gate.admit(1.0, 0.0, 2.0)                    # back on track: believed at once
    assert gate.distance_m(1.0, 0.0) == 0.0


def test_a_jump_is_believed_once_confirmed():
    gate = PoseGate(confirmations=3)
    assert gate.admit(0.0, 0.0, 0.0)
    assert [gate.admit(20.0 + 0.5 * i, 0.0, 1.0 + i) for i in range(3)] == [False, False, True]
    assert gate.admit(22.0, 0.0, 4.0)                   # the new track is the believed one


def test_disagreeing_jumps_never_confirm_each_other():
    gate = PoseGate(confirmations=2)
    assert gate.admit(0.0, 0.0, 0.0)
    jumps = [(20.0, 0.0), (0.0, 20.0), (-20.0, 0.0), (0.0, -20.0)]
    assert [gate.admit(x, y, 1.0 + 0.1 * i) for i, (x, y) in enumerate(jumps)] == [False] * 4


def test_one_confirmation_believes_every_pose_and_reset_forgets():
    gate = PoseGate(confirmations=1)
    assert gate.admit(0.0, 0.0, 0.0) and gate.admit(100.0, 0.0, 0.1)
    gate = PoseGate()
    gate.admit(0.0, 0.0, 0.0)
    gate.reset()
    assert gate.distance_m(50.0, 0.0) == float('inf') and gate.admit(50.0, 0.0, 0.1)


@pytest.mark.parametrize('kwargs', [{'max_speed_mps': -1.0}, {'slack_m': float('nan')},
                                    {'confirmations': 0}])
def test_bad_thresholds_are_rejected(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        PoseGate(**kwargs)


def test_guidance_ignores_an_outlier_instead_of_replanning(planner):  # noqa: F811
    """A wrong localization 14 m away mid-walk says nothing and moves nothing."""
    g = Guidance(planner, GuidanceConfig(start_confirmations=1))
    w = Walker(g)
    w._keep(g.set_destination('Room 110', w.t))
    w.walk([2.0, 3.0, 4.0], 0.0, 0.0)
    before = list(w.said)
    w.t += 1.0
    assert g.update_pose(*px(16.0, 8.0), 0.0, w.t) == []   # off the route by 8 m: held back
    assert g.progress_m == pytest.approx(2.0) and g.replans == 0   # 2 m from the start
    w.walk([6.0, 7.0], 0.0, 0.0)
    assert w.said == before and g.replans == 0 and g.state == 'navigating'


def test_guidance_says_so_when_poses_keep_jumping(planner):  # noqa: F811
    """``failure_streak`` held-back poses in a row are said like localization failures."""
    g = Guidance(planner, GuidanceConfig(failure_streak=3))
    g.set_destination('Room 110', 0.0)
    g.update_pose(*px(2.0, 0.0), 0.0, 1.0)
    said = [p.message for i, (x, y) in enumerate([(20, 0), (2, 9), (28, 0), (15, 8)])
            for p in g.update_pose(*px(x, y), 0.0, 2.0 + 0.2 * i)]
    assert said == [wording.urgent(wording.localization_lost())]
    assert g.held_back == 4


def test_guidance_gate_thresholds_are_checked(planner):  # noqa: F811
    for bad in ({'pose_jump_confirmations': 0}, {'max_walk_speed_mps': -0.5},
                {'pose_jump_slack_m': -1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            Guidance(planner, GuidanceConfig(**bad))
