"""
The result of an evaluation: samples, figures, text summary, CSV/JSON/PNG files.

Files written by :meth:`EvalReport.write` (atomically, into ``out_dir``):
``samples.csv`` (one row per frame), ``points.csv`` (one row per test point),
``report.json`` (:meth:`EvalReport.to_json`) and ``heatmap.png`` (Fig. 9 style,
:mod:`unav_ros.evaluation.heatmap`) when the map has a floor plan. With tracked
poses (:attr:`EvalReport.tracked`, the runtime tracker's ``unav/pose``) the same
files of the tracked series go into ``out_dir/tracked/``.
"""

import csv
from dataclasses import dataclass, field
import io
import json
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

from unav_ros.evaluation.metrics import (m_to_ft, per_point, Sample, stage_latency, summarize,
                                         WITHIN_DEG, WITHIN_M)
from unav_ros.fileio import atomic_write_text

PathLike = Union[str, Path]
SAMPLE_COLUMNS = ('key', 'point', 'stamp_ns', 'gt_x_m', 'gt_y_m', 'gt_heading_deg', 'ok',
                  'x_m', 'y_m', 'heading_deg', 'location_error_m', 'location_error_ft',
                  'direction_error_deg', 'total_ms', 'reason')
POINT_COLUMNS = ('point', 'gt_x_m', 'gt_y_m', 'frames', 'localized', 'location_error_m',
                 'location_error_ft', 'direction_error_deg')


@dataclass
class EvalReport:
    """
    Samples of one evaluation and what was counted on the way.

    ``mode`` is 'in-process' or 'through-nodes'; ``counts`` holds e.g. ``frames`` (in the
    input), ``without_ground_truth`` (frames skipped), ``not_processed`` (frames the node
    dropped); ``files`` the paths :meth:`write` produced.
    """

    samples: List[Sample]
    mode: str
    map_dir: str
    source: str
    counts: Dict[str, int] = field(default_factory=dict)
    within_m: float = WITHIN_M
    within_deg: float = WITHIN_DEG
    files: Dict[str, str] = field(default_factory=dict)
    tracked: Optional['EvalReport'] = None

    def summary(self) -> Dict[str, Any]:
        """Return the overall figures (see ``metrics.summarize``)."""
        return summarize(self.samples, self.within_m, self.within_deg)

    def points(self) -> List[Dict[str, Any]]:
        """Return the figures of each test point (see ``metrics.per_point``)."""
        return per_point(self.samples)

    def latency(self) -> Dict[str, Dict[str, float]]:
        """Return the latency of each stage (see ``metrics.stage_latency``)."""
        return stage_latency(self.samples)

    def to_json(self) -> Dict[str, Any]:
        """Return everything as JSON-ready values."""
        out = {'mode': self.mode, 'map_dir': self.map_dir, 'source': self.source,
               'counts': dict(self.counts), 'summary': self.summary(),
               'points': self.points(), 'latency_ms': self.latency(),
               'samples': [_sample_row(s) for s in self.samples], 'files': dict(self.files)}
        if self.tracked is not None:
            out['tracked_summary'] = self.tracked.summary()
        return out

    def summary_lines(self) -> List[str]:
        """Return the human-readable accuracy summary (a few lines)."""
        s = self.summary()
        if not s['count']:
            return [f'{self.mode} evaluation of {self.source}: no frame with ground truth']
        loc, ft, ang = s['location_error_m'], s['location_error_ft'], s['direction_error_deg']
        lines = [f'{self.mode} evaluation of {self.source} on {self.map_dir}',
                 f'localized {s["localized"]}/{s["count"]} frames '
                 f'({100.0 * s["success_rate"]:.0f}%)' + _counts_note(self.counts)]
        if s['localized']:
            lines += [
                f'location error: mean {loc["mean"]:.2f} m ({ft["mean"]:.1f} ft), median '
                f'{loc["median"]:.2f} m ({ft["median"]:.1f} ft), p90 {loc["p90"]:.2f} m '
                f'({ft["p90"]:.1f} ft)',
                f'direction error: mean {ang["mean"]:.1f} deg, median {ang["median"]:.1f} '
                f'deg, p90 {ang["p90"]:.1f} deg',
                f'within {self.within_m:g} m: {100.0 * s["within_m"]:.0f}%; within '
                f'{self.within_m:g} m and {self.within_deg:g} deg: '
                f'{100.0 * s["within_m_deg"]:.0f}% (of all frames)']
        if self.tracked is not None:
            lines += self.tracked.tracked_lines()
        latency = self.latency()
        if latency:
            lines.append('latency (median/p90 ms): ' + ', '.join(
                f'{name} {v["median_ms"]:.0f}/{v["p90_ms"]:.0f}' for name, v in latency.items()))
        return lines

    def tracked_lines(self) -> List[str]:
        """Return the summary of a tracked series (one or two lines)."""
        s = self.summary()
        head = (f'tracked poses (unav/pose): {s["localized"]}/{s["count"]} frames '
                f'({100.0 * s["success_rate"]:.0f}%)')
        if not s['localized']:
            return [head]
        loc, ang = s['location_error_m'], s['direction_error_deg']
        return [head + f', location error median {loc["median"]:.2f} m, p90 '
                f'{loc["p90"]:.2f} m, max {loc["max"]:.2f} m; direction error median '
                f'{ang["median"]:.1f} deg']

    def samples_csv(self) -> str:
        """Return ``samples.csv``'s text."""
        return _csv_text(SAMPLE_COLUMNS, [_sample_row(s) for s in self.samples])

    def points_csv(self) -> str:
        """Return ``points.csv``'s text."""
        return _csv_text(POINT_COLUMNS, self.points())

    def write(self, out_dir: PathLike, heatmap: bool = True) -> Dict[str, str]:
        """
        Write the CSVs, the JSON report and (with a floor plan) the heat map into ``out_dir``.

        :returns: file role -> path (also kept in :attr:`files`).
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        self.files = {'samples_csv': str(out / 'samples.csv'),
                      'points_csv': str(out / 'points.csv'),
                      'report_json': str(out / 'report.json')}
        if heatmap:
            from unav_ros.evaluation.heatmap import write_heatmap
            png = write_heatmap(self.samples, self.map_dir, out / 'heatmap.png',
                                title=f'{self.mode}: {Path(self.source).name}')
            if png is not None:
                self.files['heatmap_png'] = str(png)
        atomic_write_text(out / 'samples.csv', self.samples_csv())
        atomic_write_text(out / 'points.csv', self.points_csv())
        if self.tracked is not None:
            self.files['tracked_dir'] = str(out / 'tracked')
            self.tracked.write(out / 'tracked', heatmap=heatmap)
        atomic_write_text(out / 'report.json', json.dumps(self.to_json(), indent=1))
        return dict(self.files)


def _counts_note(counts: Dict[str, int]) -> str:
    extra = {k: v for k, v in counts.items() if k != 'frames' and v}
    if not extra:
        return ''
    return '; ' + ', '.join(f'{k.replace("_", " ")}: {v}' for k, v in extra.items())


def _sample_row(s: Sample) -> Dict[str, Any]:
    err = s.location_error_m
    return {'key': s.key, 'point': s.point, 'stamp_ns': s.stamp_ns, 'gt_x_m': s.gt_x_m,
            'gt_y_m': s.gt_y_m, 'gt_heading_deg': s.gt_heading_deg, 'ok': s.localized,
            'x_m': s.x_m, 'y_m': s.y_m, 'heading_deg': s.heading_deg,
            'location_error_m': err, 'location_error_ft': m_to_ft(err),
            'direction_error_deg': s.direction_error_deg,
            'total_ms': s.timings_ms.get('total'), 'reason': s.reason,
            'timings_ms': dict(s.timings_ms)}


def _csv_text(columns, rows: List[Dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator='\n')
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in columns])
    return buf.getvalue()


def _cell(value: Optional[Any]) -> str:
    if value is None:
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:.9g}'
    return str(value)
