"""
The closed-loop table for the open-loop replay of the recorded walk (``unav demo --replay``).

The recorded traveller never listens, so there is nothing to act on; but each
sentence the speech node spoke can still be judged against where the recorded
walk truly was when it was said, with the same judge and the same columns as a
closed-loop trial, so the two can be compared.
"""

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from unav_ros.trials.grammar import parse, REPLAN_KINDS, UnknownSentence
from unav_ros.trials.judge import (Judge, JudgeConfig, route_at, route_before, true_episodes,
                                   TruePose)
from unav_ros.trials.metrics import longest_silence_s


def score_replay(site, planner, spoken: Sequence[Dict[str, Any]],
                 routes: Sequence[Tuple[float, Optional[np.ndarray]]],
                 first_fix_s: Optional[float], config: Optional[JudgeConfig] = None
                 ) -> Tuple[Dict[str, Any], List[Dict[str, Any]]]:
    """
    Judge what was spoken during a replay of ``site``'s recorded walk.

    ``spoken``: ``unav/spoken`` messages with ``stamp`` in seconds since the walk's
    first frame; ``routes``: (seconds since the first frame, route points px or None).
    Returns the metrics row (:data:`unav_ros.trials.metrics.COLUMNS`) and the judged
    utterances.
    """
    config = config or JudgeConfig()
    walk = site.meta['walk']
    rows = site.table('walk')
    path = [(float(r['stamp_s']), float(r['x_px']), float(r['y_px']), float(r['heading_deg']))
            for r in rows]
    times = np.array([p[0] for p in path])
    dest = site.destination(walk['goal'])
    judge = Judge(planner, walk['goal'], [dest['x_px'], dest['y_px']], config)

    def pose_at(t: float) -> TruePose:
        i = int(np.clip(np.searchsorted(times, t), 0, len(path) - 1))
        return TruePose(path[i][1], path[i][2], path[i][3])

    judged: List[Dict[str, Any]] = []
    unknown = 0
    for s in spoken:
        start = float(s['stamp'])
        try:
            heard = parse(str(s['text']))
        except UnknownSentence:
            unknown += 1
            continue
        # a look-ahead's distance counts from where its sentence ends (runner.TrialRun)
        said_at = start + float(s.get('duration_s', 0.0)) if heard.kind == 'look_ahead' \
            else start
        verdict = judge.judge(heard, pose_at(said_at),
                              route_before(routes, start) if heard.kind in REPLAN_KINDS
                              else None, route_at(routes, start))
        judged.append({'start_s': round(start, 3),
                       'end_s': round(start + float(s.get('duration_s', 0.0)), 3),
                       'text': heard.text, 'kind': heard.kind, 'judged': verdict.judged,
                       'wrong': verdict.wrong, 'reason': verdict.reason})
    arrival = [u for u in judged if u['kind'] == 'arrived']
    end = pose_at(times[-1])
    final = judge.distance_to_destination_m(end)
    replans = [u['start_s'] for u in judged if u['kind'] in REPLAN_KINDS]
    episodes = true_episodes(path, list(routes), replans, planner.meters_per_pixel, config)
    steps = np.diff(np.array([[p[1], p[2]] for p in path]), axis=0)
    walked = float(np.sum(np.linalg.norm(steps, axis=1))) * planner.meters_per_pixel
    path_m = [(t, *site.frame.px_to_m([x, y]), h) for t, x, y, h in path]
    success = bool(arrival) and final <= config.arrival_m
    metrics = {
        'trial': 'replay-walk', 'destination': walk['goal'], 'deviation': '',
        'end': 'arrived' if arrival else 'walk ended', 'success': success,
        'final_distance_m': round(final, 2), 'route_m': float(walk['route_length_m']),
        'walked_m': round(walked, 2),
        'path_efficiency': round(walked / float(walk['route_length_m']), 3),
        'time_s': round(float(times[-1]), 2), 'time_to_first_fix_s': first_fix_s,
        'time_to_arrival_s': arrival[0]['end_s'] if success else None,
        'prompts': len(judged), 'judged_prompts': sum(u['judged'] for u in judged),
        'wrong_prompts': sum(u['wrong'] for u in judged), 'unknown_sentences': unknown,
        'replans': len(replans), 'episodes': len(episodes),
        'missed': sum(e.detected_s is None for e in episodes), 'scripted_episodes': 0,
        'scripted_detected': 0, 'collisions': 0, 'collisions_human': 0,
        'collisions_deviating': 0,
        'longest_silence_s': round(longest_silence_s(
            path_m, [(u['start_s'], u['end_s']) for u in judged]), 2),
        'frames': len(path), 'fixes': None, 'node_ms_median': None,
    }
    return metrics, judged
