"""
A trial's picture: the floor plan, the routes, the true path, the fixes and the prompts.

Routes the planner published are drawn in blue (the last one darker), the true
path in green, the localizer's fixes as red dots joined to the true position at
their frame's time, collisions as black crosses, and each prompt as a numbered
marker where the traveller stood when it started (orange; red when the judge
found it wrong). The numbered sentences are listed under the plan.
"""

from pathlib import Path
import textwrap
from typing import Any, Dict, Optional, Union

import numpy as np


def draw_trial(result: Dict[str, Any], floorplan_png: Union[str, Path], frame,
               out_png: Union[str, Path], destination_px: Optional[np.ndarray] = None) -> Path:
    """Draw a trial (``trial.json``'s dictionary) over its floor plan; return the PNG path."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from PIL import Image

    plan = np.asarray(Image.open(floorplan_png).convert('L'))
    utterances = result['utterances']
    lines = [f'{i + 1}. {u["start_s"]:.1f} s{" WRONG" if u["wrong"] else ""}: {u["text"]}'
             + (f' [{u["reason"]}]' if u['wrong'] else '') for i, u in enumerate(utterances)]
    wrapped = [w for line in lines for w in textwrap.wrap(line, 110) or ['']]
    height = 7.0 + 0.16 * len(wrapped)
    fig = plt.figure(figsize=(9, height), dpi=100)
    ax = fig.add_axes([0.02, 1.0 - 6.8 / height, 0.96, 6.6 / height])
    ax.imshow(plan, cmap='gray', vmin=0, vmax=255)
    routes = [np.asarray(r) for r in result['routes'] if len(r) >= 2]
    for k, r in enumerate(routes):
        last = k == len(routes) - 1
        ax.plot(r[:, 0], r[:, 1], '-', color='#1f4fb4' if last else '#8fa8e0',
                lw=2.0 if last else 1.0, label='route (last)' if last else None)
    path = np.asarray(result['path'])
    if len(path):
        xy = frame.m_to_px(path[:, 1:3])
        ax.plot(xy[:, 0], xy[:, 1], '-', color='#1a9641', lw=1.8, label='true path')
        ax.plot(xy[0, 0], xy[0, 1], 'o', color='#1a9641', ms=7)
        times = path[:, 0]
        fixes = np.asarray(result['fixes'])
        if len(fixes):
            f_px = frame.m_to_px(fixes[:, 2:4])
            idx = np.clip(np.searchsorted(times, fixes[:, 1]), 0, len(times) - 1)
            for (fx, fy), (tx, ty) in zip(f_px, xy[idx]):
                ax.plot([fx, tx], [fy, ty], '-', color='#d7191c', lw=0.4, alpha=0.5)
            ax.plot(f_px[:, 0], f_px[:, 1], '.', color='#d7191c', ms=3, label='fixes')
    for c in result['collisions']:
        cx, cy = frame.m_to_px([c['x_m'], c['y_m']])
        ax.plot(cx, cy, 'kx', ms=9, mew=2)
    if destination_px is not None:
        ax.plot(destination_px[0], destination_px[1], '*', color='#fdae61', ms=16,
                mec='k', label='destination')
    for i, u in enumerate(utterances):
        ux, uy = frame.m_to_px([u['x_m'], u['y_m']])
        ax.annotate(str(i + 1), (ux, uy), fontsize=7, ha='center', va='center',
                    color='white', bbox={'boxstyle': 'circle,pad=0.15', 'lw': 0,
                                         'fc': '#d7191c' if u['wrong'] else '#e66101'})
    m = result['metrics']
    ax.set_title(f'{m["trial"]} to {m["destination"]}: {m["end"]}, '
                 f'{"success" if m["success"] else "failure"}, {m["wrong_prompts"]} wrong '
                 f'of {m["judged_prompts"]} judged prompts, walked {m["walked_m"]} m of '
                 f'{m["route_m"]} m' + (f', deviation {m["deviation"]}' if m['deviation']
                                        else ''), fontsize=8)
    ax.legend(loc='upper right', fontsize=7)
    ax.set_axis_off()
    fig.text(0.02, 1.0 - 6.9 / height, '\n'.join(wrapped), fontsize=6.5, va='top',
             family='monospace')
    out_png = Path(out_png)
    fig.savefig(out_png)
    plt.close(fig)
    return out_png
