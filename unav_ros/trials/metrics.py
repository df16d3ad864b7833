"""The batch figures of closed-loop trials, and the table printed from them."""

import math
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

#: Columns of the per-trial table (``trials.csv``) in order.
COLUMNS = ('trial', 'destination', 'deviation', 'end', 'success', 'final_distance_m',
           'route_m', 'walked_m', 'path_efficiency', 'time_s', 'time_to_first_fix_s',
           'time_to_arrival_s', 'prompts', 'judged_prompts', 'wrong_prompts',
           'unknown_sentences', 'replans', 'episodes', 'missed', 'scripted_episodes',
           'scripted_detected', 'collisions', 'collisions_human', 'collisions_deviating',
           'longest_silence_s',
           'frames', 'fixes', 'node_ms_median')


def longest_silence_s(path: Sequence[Sequence[float]],
                      spans: Sequence[Tuple[float, float]]) -> float:
    """
    Return the longest time the traveller moved with nothing being said.

    ``path``: (t, x, y, heading) samples in time order; ``spans``: (start, end) of
    each utterance.
    """
    spans = sorted(spans)
    best = run = 0.0
    last = None
    for t, x, y, h in path:
        speaking = any(a <= t <= b for a, b in spans) or \
            (last is not None and any(last[0] < a <= t for a, _ in spans))
        moving = last is not None and (math.hypot(x - last[1], y - last[2]) > 1e-4 or
                                       abs(h - last[3]) > 1e-6)
        if speaking:
            run = 0.0
        elif moving:
            run += t - last[0]
            best = max(best, run)
        last = (t, x, y, h)
    return best


def _median(values: Sequence[float]):
    values = [v for v in values if v is not None]
    return round(float(np.median(values)), 3) if values else None


def summarize(rows: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """Return the batch figures of per-trial metric rows (the targets, side by side)."""
    n = len(rows)
    if not n:
        return {'trials': 0}
    judged = sum(r['judged_prompts'] for r in rows)
    wrong = sum(r['wrong_prompts'] for r in rows)
    scripted = sum(r['scripted_episodes'] for r in rows)
    deviating = sum(1 for r in rows if r['deviation'])
    return {
        'trials': n,
        'success_rate': round(sum(bool(r['success']) for r in rows) / n, 3),
        'median_path_efficiency': _median([r['path_efficiency'] for r in rows
                                           if r['success']]),
        'trials_without_wrong_prompts': round(sum(r['wrong_prompts'] == 0 for r in rows) / n,
                                              3),
        'wrong_per_prompt': round(wrong / judged, 3) if judged else None,
        'wrong_prompts': wrong, 'judged_prompts': judged,
        'collisions_caused_by_prompts': sum(r['collisions'] for r in rows),
        'collisions_by_human_error': sum(r['collisions_human'] for r in rows),
        'deviating_trials': deviating,
        'scripted_episodes': scripted,
        'scripted_detected_rate': round(sum(r['scripted_detected'] for r in rows) / scripted,
                                        3) if scripted else None,
        'missed': sum(r['missed'] for r in rows),
        'median_time_to_first_fix_s': _median([r['time_to_first_fix_s'] for r in rows]),
        'median_time_to_arrival_s': _median([r['time_to_arrival_s'] for r in rows]),
        'max_silence_s': max(r['longest_silence_s'] for r in rows),
        'unknown_sentences': sum(r['unknown_sentences'] for r in rows),
        'ends': {e: sum(r['end'] == e for r in rows) for e in sorted({r['end'] for r in rows})},
    }


def format_table(rows: Sequence[Dict[str, Any]], summary: Dict[str, Any]) -> List[str]:
    """Return the printed table: one line per trial, then the batch figures."""
    head = (f'{"trial":<16} {"destination":<12} {"deviation":<10} {"end":<8} {"ok":<3} '
            f'{"eff":>5} {"t_fix":>5} {"t_arr":>6} {"said":>4} {"wrong":>5} {"replan":>6} '
            f'{"det":>5} {"coll":>4} {"quiet":>5}')
    lines = [head]
    for r in rows:
        det = f'{r["scripted_detected"]}/{r["scripted_episodes"]}' if r['deviation'] else ''
        lines.append(
            f'{r["trial"]:<16} {r["destination"][:12]:<12} {r["deviation"][:10]:<10} '
            f'{r["end"]:<8} {"yes" if r["success"] else "no":<3} '
            f'{_fmt(r["path_efficiency"], 2):>5} {_fmt(r["time_to_first_fix_s"], 1):>5} '
            f'{_fmt(r["time_to_arrival_s"], 1):>6} {r["judged_prompts"]:>4} '
            f'{r["wrong_prompts"]:>5} {r["replans"]:>6} {det:>5} {r["collisions"]:>4} '
            f'{_fmt(r["longest_silence_s"], 1):>5}')
    s = summary
    lines += [
        f'trials {s["trials"]}: success {_pct(s["success_rate"])}, median path efficiency '
        f'{_fmt(s["median_path_efficiency"], 2)}, trials without a wrong prompt '
        f'{_pct(s["trials_without_wrong_prompts"])}, wrong per prompt '
        f'{_fmt(s["wrong_per_prompt"], 3)} ({s["wrong_prompts"]}/{s["judged_prompts"]})',
        f'collisions caused by prompts {s["collisions_caused_by_prompts"]} (by the '
        f"traveller's own error {s['collisions_by_human_error']}), scripted "
        f'deviations detected within 5 s {_pct(s["scripted_detected_rate"])} '
        f'({s["scripted_episodes"]} true episodes in {s["deviating_trials"]} deviating '
        f'trials), missed episodes {s["missed"]}, unknown sentences {s["unknown_sentences"]}',
        f'median time to first fix {_fmt(s["median_time_to_first_fix_s"], 1)} s, to arrival '
        f'{_fmt(s["median_time_to_arrival_s"], 1)} s, longest silence while moving '
        f'{_fmt(s["max_silence_s"], 1)} s, ends {s["ends"]}',
    ]
    return lines


def _fmt(value, digits: int) -> str:
    return '-' if value is None else f'{value:.{digits}f}'


def _pct(value) -> str:
    return '-' if value is None else f'{100 * value:.0f} %'
