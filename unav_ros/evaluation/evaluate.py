"""
``evaluate_bag`` / ``evaluate_queries``: localize frames, compare with ground truth, report.

In-process (the default) a :class:`~unav_ros.localization.Localizer` runs here on
every frame of the bag; ``through_nodes=True`` plays the bag into a running
``localizer_node`` instead (:mod:`unav_ros.evaluation.through_nodes`). Both give an
:class:`~unav_ros.evaluation.report.EvalReport`.
"""

import logging
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Optional, Union

from unav_ros.bag import bag_info, BagError, GroundTruthPose, IMAGE_TOPIC
from unav_ros.bag.from_images import InputError
from unav_ros.evaluation.errors import EvalError
from unav_ros.evaluation.inputs import (bag_frames_with_truth, QueryItem, read_query_set,
                                        select_points, STAMP_TOLERANCE_NS)
from unav_ros.evaluation.metrics import group_points_by_position, Sample
from unav_ros.evaluation.report import EvalReport
from unav_ros.geometry import FloorPlanFrame
from unav_ros.localization import LocalizationResult, Localizer, LocalizerConfig
from unav_ros.localization.config import ConfigError
from unav_ros.mapfile import load_map, MapError
from unav_ros.models import ModelError

LOG = logging.getLogger(__name__)
PathLike = Union[str, Path]
Progress = Optional[Callable[[int, Optional[int]], None]]


INPUT_ERRORS = (BagError, InputError, MapError, ModelError, ConfigError, OSError)


def sample_from_result(key: str, point: str, truth: GroundTruthPose,
                       result: LocalizationResult, stamp_ns: Optional[int] = None) -> Sample:
    """Pair a localization result with the ground truth of its frame."""
    return Sample(key=key, point=point, gt_x_m=truth.x_m, gt_y_m=truth.y_m,
                  gt_heading_deg=truth.heading_deg, ok=bool(result.ok), reason=result.reason,
                  x_m=result.x_m, y_m=result.y_m, heading_deg=result.heading_deg,
                  stamp_ns=stamp_ns, timings_ms=dict(result.timings_ms))


def map_floorplan_frame(map_dir: PathLike) -> FloorPlanFrame:
    """
    Return the floor-plan frame (scale, height) of a map.

    :raises EvalError: the map has no floor plan (nothing to compare positions with).
    """
    data = load_map(map_dir, with_features=False)
    if not data.meters_per_pixel or not data.floorplan_size or data.T is None:
        raise EvalError(f'{map_dir}: the map has no floor plan registration; positions '
                        f'cannot be compared with floor-plan ground truth')
    return FloorPlanFrame(float(data.meters_per_pixel), int(data.floorplan_size[1]))


def localize_items(localizer: Localizer, items: Iterable[QueryItem],
                   progress: Progress = None, total: Optional[int] = None) -> List[Sample]:
    """Localize each item's image and pair the result with its ground truth."""
    samples = []
    for k, item in enumerate(items, 1):
        result = localizer.localize(item.image)
        samples.append(sample_from_result(item.key, item.point, item.truth, result,
                                          item.truth.stamp_ns or None))
        if progress:
            progress(k, total)
    return samples


def evaluate_bag(map_dir: PathLike, bag: PathLike, out_dir: Optional[PathLike] = None,
                 through_nodes: bool = False, config: Optional[LocalizerConfig] = None, *,
                 rate: float = 1.0, tolerance_ns: int = STAMP_TOLERANCE_NS,
                 domain_id: Optional[int] = None, progress: Progress = None,
                 heatmap: bool = True,
                 node_params: Optional[Dict[str, Any]] = None) -> EvalReport:
    """
    Evaluate a map on a bag's frames against the bag's ``unav/ground_truth``.

    :param out_dir: write the CSVs, ``report.json`` and ``heatmap.png`` there.
    :param through_nodes: play the bag into a ``localizer_node`` process (at ``rate``
        times real time, in ROS domain ``domain_id``) instead of localizing here.
    :param tolerance_ns: largest stamp gap between a frame and its ground truth.
    :param node_params: further ``localizer_node`` parameters with ``through_nodes``.
    :raises EvalError: unusable map, bag, options, or node (one line, names the input).
    """
    config = config or LocalizerConfig()
    try:
        map_floorplan_frame(map_dir)
        info = bag_info(bag)
        if IMAGE_TOPIC not in info.topics:
            raise EvalError(f'{bag}: no {IMAGE_TOPIC} topic (has '
                            f'{", ".join(info.topics) or "none"})')
        total = info.topics[IMAGE_TOPIC].message_count
        if through_nodes:
            from unav_ros.evaluation.through_nodes import run_through_nodes
            report = run_through_nodes(map_dir, bag, config, out_dir, rate=rate,
                                       tolerance_ns=tolerance_ns, domain_id=domain_id,
                                       node_params=node_params)
        else:
            report = _in_process(map_dir, bag, config, tolerance_ns, progress, total)
        report.counts.setdefault('frames', total)
        if out_dir is not None:
            report.write(out_dir, heatmap=heatmap)
    except INPUT_ERRORS as exc:
        raise EvalError(str(exc)) from exc
    return report


def _in_process(map_dir: PathLike, bag: PathLike, config: LocalizerConfig,
                tolerance_ns: int, progress: Progress, total: int) -> EvalReport:
    from unav_ros.evaluation.tracked import TrackedSamples
    localizer = Localizer.from_map_dir(map_dir, config)
    tracked = TrackedSamples(map_dir)
    samples, skipped = [], 0
    for k, (frame, truth) in enumerate(bag_frames_with_truth(bag, tolerance_ns), 1):
        if truth is None:
            skipped += 1
        else:
            result = localizer.localize(frame.image)
            samples.append(sample_from_result(f'{frame.stamp_ns}', '', truth, result,
                                              frame.stamp_ns))
            tracked.add(samples[-1], result, frame.stamp_ns * 1e-9)
        if progress:
            progress(k, total)
    name_points_by_position(samples)
    for raw, track in zip(samples, tracked.samples):
        track.point = raw.point
    counts = {'frames': total, 'without_ground_truth': skipped}
    report = EvalReport(samples, 'in-process', str(map_dir), str(bag), counts=counts)
    report.tracked = EvalReport(tracked.samples, 'in-process tracked', str(map_dir), str(bag),
                                counts=dict(counts))
    return report


def name_points_by_position(samples: List[Sample]) -> None:
    """Set each sample's test point from its ground-truth position (same place, same id)."""
    ids = group_points_by_position([(s.gt_x_m, s.gt_y_m) for s in samples])
    for s, point in zip(samples, ids):
        s.point = point


def evaluate_queries(map_dir: PathLike, queries_csv: PathLike,
                     out_dir: Optional[PathLike] = None,
                     config: Optional[LocalizerConfig] = None, *, max_points: int = 0,
                     per_point: int = 0, images_dir: Optional[PathLike] = None,
                     progress: Progress = None, heatmap: bool = True) -> EvalReport:
    """
    Evaluate a map on a query set (CSV ``image,x_px,y_px,heading_deg[,point]``).

    :param max_points: use the first N test points only (0: all).
    :param per_point: use the first N images of each test point only (0: all).
    :raises EvalError: unusable map, CSV, images or options.
    """
    try:
        plan = map_floorplan_frame(map_dir)
        items = select_points(read_query_set(queries_csv, plan, images_dir), max_points,
                              per_point)
        localizer = Localizer.from_map_dir(map_dir, config or LocalizerConfig())
        samples = localize_items(localizer, items, progress, len(items))
        report = EvalReport(samples, 'in-process', str(map_dir), str(queries_csv),
                            counts={'frames': len(items)})
        if out_dir is not None:
            report.write(out_dir, heatmap=heatmap)
    except INPUT_ERRORS as exc:
        raise EvalError(str(exc)) from exc
    return report
