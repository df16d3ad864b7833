"""
The mapping pipeline: ``build_map(config) -> summary`` and re-runs of single stages.

Stages (each timed, with its peak memory): poses (and T from a transform file or
correspondences), views (slice, ORB filter, local features), global descriptors
(vocabulary fitted here when the model needs it), landmarks (matching +
triangulation with the poses), boundaries, destinations,
graph, save. ``rebuild_navigation`` and ``realign`` re-run the last stages on a
saved map (``unav map graph`` / ``unav map align``).
"""

from dataclasses import dataclass
import importlib
import logging
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import cv2
import networkx as nx
import numpy as np

from unav_ros import mapfile
from unav_ros.mapfile import Destination, FeatureStore, MapData, ViewFeatures, Views
from unav_ros.mapping import boundaries as boundary_stage
from unav_ros.mapping import build_cache
from unav_ros.mapping import destinations as destination_stage
from unav_ros.mapping import poses as pose_io
from unav_ros.mapping import registration
from unav_ros.mapping.build_cache import BuildCache
from unav_ros.mapping.config import MapConfig
from unav_ros.mapping.covisibility import covisible_pairs
from unav_ros.mapping.doors import door_waypoints
from unav_ros.mapping.frames import FrameRef, FrameSource, IMAGE_SUFFIXES
from unav_ros.mapping.occluded import drop_occluded
from unav_ros.mapping.plan_landmarks import (add_plan_landmarks, metres_per_unit, plan_landmarks,
                                             walls_in_map_frame)
from unav_ros.mapping.slicing import (OrbCounter, view_intrinsics, view_name, view_offsets_deg,
                                      view_pose, ViewSlicer)
from unav_ros.mapping.stages import Progress, StageRecorder
from unav_ros.mapping.triangulation import (select_pairs, triangulate_matches,
                                            TriangulationResult, verified_matches)
from unav_ros.models import (EXTRACTORS, Features, get_extractor, get_global_descriptor,
                             get_matcher, MATCHERS)
from unav_ros.models.torch_setup import available_cpus
from unav_ros.navigation.graph import build_navigable_graph

LOG = logging.getLogger(__name__)


class MappingError(ValueError):
    """The pipeline cannot run with these inputs; the message says which and why."""


@dataclass
class FramePose:
    """A mapping frame with its camera-to-world pose (panorama centre column)."""

    ref: FrameRef
    R: Optional[np.ndarray]
    c: Optional[np.ndarray]
    intrinsics: Optional[np.ndarray] = None  # photos: fx, fy, cx, cy


@dataclass
class ViewPlan:
    """A view to cut: its frame, index k in the frame, yaw offset, pose and intrinsics."""

    frame: FramePose
    k: int
    offset_deg: float
    pose: Optional[np.ndarray]
    intrinsics: np.ndarray


def build_map(config: MapConfig, progress: Progress = None) -> Dict:
    """
    Build a map directory from mapping frames and a floor plan; return the summary.

    Raises
    ------
    MappingError
        An input is missing or unusable (the message names it).

    """
    rec = StageRecorder(progress)
    cache = BuildCache(None if not config.cache else
                       config.cache_dir or Path(f'{config.out}.cache'))
    summary: Dict = {'map_dir': str(config.out)}
    if config.frames is None:
        raise MappingError('no input frames: give --frames DIR|VIDEO')
    floorplan = _read_floorplan(config.floorplan) if config.floorplan else None
    with rec.stage('poses'):
        source = FrameSource(config.frames)
        frames, T, reg = _frame_poses(config, source)
    summary['frames'] = {'input': len(source), 'used': len(frames)}
    summary['registration'] = reg.to_json() if reg is not None else None

    extractor = get_extractor(config.extractor, _runtime_conf(
        EXTRACTORS, config.extractor, config.extractor_conf, config.device, config.runtime))
    matcher = get_matcher(config.matcher, _runtime_conf(
        MATCHERS, config.matcher, config.matcher_conf, config.device, ''))
    if matcher.features not in (None, extractor.name):
        raise MappingError(f'matcher {matcher.name!r} matches {matcher.features} features, '
                           f'not {extractor.name}: choose a matcher for {extractor.name} '
                           '(e.g. --matcher mnn)')
    with rec.stage('views') as report:
        plans, feats, dropped, feature_keys = _views_and_features(config, source, frames,
                                                                  extractor, report, cache)
    if not plans:
        raise MappingError(f'{config.frames}: no view kept (all had fewer than '
                           f'{config.min_orb_keypoints} ORB keypoints)')
    summary['views'] = {'kept': len(plans), 'dropped_orb': dropped,
                        'keypoints': int(sum(len(f) for f in feats))}

    with rec.stage('global') as report:
        global_model = _global_model(config)
        key = build_cache.digest(feature_keys, global_model.describe_model(),
                                 build_cache.source_digest('models'))
        entry = cache.get('global', key)
        if entry is None:
            if global_model.requires_fit:
                global_model.fit([f.descriptors for f in feats])
            global_desc = _describe_all(config, source, plans, feats, global_model, report)
            cache.put('global', key, descriptors=global_desc,
                      **{f'state_{k}': v for k, v in global_model.state_dict().items()})
        else:
            global_model.load_state_dict({k[len('state_'):]: v for k, v in entry.items()
                                          if k.startswith('state_')})
            global_desc = entry['descriptors']

    intr = np.array([p.intrinsics for p in plans])
    views = Views.from_poses([view_name(p.frame.ref.name, p.k) for p in plans],
                             [p.frame.ref.name for p in plans],
                             np.array([p.pose for p in plans]), intr, T)
    if floorplan is not None:
        _check_on_floorplan(views, floorplan.shape[1], floorplan.shape[0])

    boundaries = np.zeros((0, 2, 2))
    if floorplan is not None:
        with rec.stage('boundaries'):
            boundaries = _boundaries(floorplan, config.boundary_edits, config.wall_threshold,
                                     config.min_wall_px, config.meters_per_pixel)
    with rec.stage('pairs'):
        pairs = landmark_pairs(config, views, boundaries, T)
    with rec.stage('matches') as report:
        matches, matches_key = _cached_matches(config, pairs, feats, feature_keys, views,
                                               matcher, cache, report)
    with rec.stage('landmarks') as report:
        tri = _cached_landmarks(config, feats, views, matches, matches_key, cache, report)
    err = tri.reprojection_errors_px
    summary['landmarks'] = {
        'count': len(tri.landmarks_xyz), 'pairs': len(pairs), 'matched_pairs': len(matches),
        'verified_matches': tri.num_verified_matches, 'tracks': tri.num_tracks,
        'observations': int(len(err)),
        'reprojection_px': _stats(err),
        'per_view': per_view_stats(tri.landmark_ids)}

    dests: List[Destination] = []
    graph = nx.Graph()
    if floorplan is not None:
        if T is not None:
            if config.destinations:
                with rec.stage('destinations'):
                    dests = destination_stage.tie_to_views(
                        destination_stage.read_destinations(config.destinations), views,
                        boundaries)
            with rec.stage('graph'):
                graph = navigable_graph(views, boundaries, config.meters_per_pixel,
                                        config.clearance_m, config.max_edge_m)
    summary['boundaries'] = len(boundaries)
    summary['destinations'] = [d.name for d in dests]
    summary['graph'] = graph_summary(graph)
    landmarks_xyz, landmark_ids = tri.landmarks_xyz, tri.landmark_ids
    if config.drop_occluded and len(boundaries) and T is not None:
        with rec.stage('occluded'):
            kept = drop_occluded(landmarks_xyz, landmark_ids, views.cam_to_world,
                                 walls_in_map_frame(boundaries, T),
                                 metres_per_unit(T, config.meters_per_pixel),
                                 config.occlusion_margin_m)
            landmarks_xyz, landmark_ids = kept.xyz, kept.landmark_ids
        summary['occluded'] = kept.summary()
        summary['landmarks']['count'] = len(landmarks_xyz)
        summary['landmarks']['per_view'] = per_view_stats(landmark_ids)
    if config.plan_landmarks and len(boundaries) and T is not None:
        with rec.stage('plan_landmarks'):
            camera = config.camera_height_m
            found = plan_landmarks(
                [f.keypoints for f in feats], landmark_ids, landmarks_xyz, views.cam_to_world,
                views.intrinsics, boundaries, T, config.meters_per_pixel,
                floor_m=-camera if camera else None,
                ceiling_over_floor_m=config.ceiling_height_m or None)
            landmarks_xyz, landmark_ids = add_plan_landmarks(landmarks_xyz, landmark_ids, found)
        summary['plan_landmarks'] = found.summary()
        summary['plan_landmarks']['per_view'] = per_view_stats(landmark_ids)
        summary['landmarks']['count'] = len(landmarks_xyz)

    data = MapData(
        site=config.site, floor=config.floor,
        meters_per_pixel=config.meters_per_pixel if floorplan is not None else None,
        floorplan_size=(floorplan.shape[1], floorplan.shape[0]) if floorplan is not None
        else None,
        T=T, views=views,
        features=FeatureStore.from_list([
            ViewFeatures(f.keypoints, f.descriptors, f.scores, ids)
            for f, ids in zip(feats, landmark_ids)]),
        landmarks_xyz=landmarks_xyz, global_descriptors=global_desc,
        global_state=global_model.state_dict(), boundaries_px=boundaries, destinations=dests,
        graph=graph,
        models={'local': extractor.describe_model(), 'matcher': matcher.describe_model(),
                'global': global_model.describe_model()},
        info={'build_config': config.to_json(), 'registration': summary['registration'],
              'landmarks': summary['landmarks']})
    with rec.stage('save'):
        mapfile.save_map(config.out, data, floorplan=config.floorplan)
    summary['stages'] = rec.records
    summary['cache'] = {'dir': None if cache.root is None else str(cache.root),
                        **cache.counts}
    return summary


def _cached_matches(config: MapConfig, pairs: np.ndarray, feats: list, feature_keys: List[str],
                    views: Views, matcher, cache: BuildCache, report) -> Dict:
    """Return the verified matches of every pair, cached where their inputs did not change."""
    guided = config.pair_matching == 'guided'
    options = {'pair_matching': config.pair_matching, 'epipolar_px': config.epipolar_px,
               'ratio': config.guided_ratio if guided else None,
               'matcher': None if guided else matcher.describe_model(),
               'code': build_cache.source_digest('models', 'mapping/triangulation.py')}
    keypoints = [f.keypoints for f in feats]
    matches, todo, keys, every = {}, [], {}, []
    for i, j in pairs:
        key = build_cache.digest(feature_keys[i], feature_keys[j], views.cam_to_world[i],
                                 views.cam_to_world[j], views.intrinsics[i],
                                 views.intrinsics[j], options)
        every.append(key)
        entry = cache.get('matches', key)
        if entry is None:
            todo.append((i, j))
            keys[(int(i), int(j))] = key
        elif len(entry['indices']):
            matches[(int(i), int(j))] = entry['indices']
    done = len(pairs) - len(todo)

    def progress(n: int, total: int) -> None:
        report(done + n, len(pairs))

    found = verified_matches(np.array(todo, np.int64).reshape(-1, 2), keypoints,
                             lambda i: feats[i], views.cam_to_world, views.intrinsics,
                             None if guided else matcher, config.epipolar_px,
                             config.guided_ratio, progress,
                             on_pair=lambda ij, m: cache.put('matches', keys[ij], indices=m),
                             workers=config.workers or available_cpus())
    matches.update(found)
    return dict(sorted(matches.items())), build_cache.digest([int(p) for p in pairs.ravel()],
                                                             every)


def _cached_landmarks(config: MapConfig, feats: list, views: Views, matches: Dict,
                      matches_key: str, cache: BuildCache, report) -> TriangulationResult:
    """Return the triangulated landmarks, from the cache when the matches did not change."""
    keypoints = [f.keypoints for f in feats]
    key = build_cache.digest(matches_key, views.cam_to_world, views.intrinsics,
                             config.max_reprojection_px, config.min_triangulation_angle_deg,
                             build_cache.source_digest('mapping/triangulation.py'))
    entry = cache.get('landmarks', key)
    if entry is not None:
        ids = np.split(entry['ids'], np.cumsum([len(k) for k in keypoints])[:-1])
        counts = entry['counts']
        return TriangulationResult(entry['xyz'], ids, entry['errors'], int(counts[0]),
                                   int(counts[1]), int(counts[2]))
    tri = triangulate_matches(keypoints, views.cam_to_world, views.intrinsics, matches,
                              config.max_reprojection_px, config.min_triangulation_angle_deg,
                              report)
    cache.put('landmarks', key, xyz=tri.landmarks_xyz, errors=tri.reprojection_errors_px,
              ids=np.concatenate(tri.landmark_ids) if tri.landmark_ids else np.zeros(0, int),
              counts=np.array([tri.num_pairs, tri.num_verified_matches, tri.num_tracks]))
    return tri


def landmark_pairs(config: MapConfig, views: Views, boundaries_px: np.ndarray,
                   T: Optional[np.ndarray]) -> np.ndarray:
    """Return the view pairs to match (config.pairing; covisible needs walls and T)."""
    frame_ids = np.unique(np.asarray(views.frames), return_inverse=True)[1]
    if config.pairing == 'parallel':
        return select_pairs(views.cam_to_world, frame_ids, config.pair_neighbours,
                            config.pair_max_angle_deg)
    walls, unit_m = None, 1.0
    if len(boundaries_px) and T is not None and config.meters_per_pixel:
        walls = walls_in_map_frame(boundaries_px, T)
        unit_m = metres_per_unit(T, config.meters_per_pixel)
    return covisible_pairs(views.cam_to_world, views.intrinsics, frame_ids, walls, unit_m,
                           per_view=config.pair_neighbours,
                           min_score=config.pair_min_covisibility,
                           min_angle_deg=config.min_triangulation_angle_deg,
                           max_angle_deg=config.pair_max_angle_deg)


def per_view_stats(landmark_ids: Sequence[np.ndarray]) -> Dict[str, float]:
    """Return landmarks per view: min, p10, median and the views with fewer than 20."""
    counts = np.array([int((np.asarray(ids) >= 0).sum()) for ids in landmark_ids])
    if not len(counts):
        return {'min': 0, 'p10': 0.0, 'median': 0.0, 'under_20': 0}
    return {'min': int(counts.min()), 'p10': float(np.percentile(counts, 10)),
            'median': float(np.median(counts)), 'under_20': int((counts < 20).sum())}


def _runtime_conf(table, name: str, conf: Dict, device: str, runtime: str) -> Dict:
    """Return ``conf`` with the build's device and runtime, where the model takes them."""
    out = dict(conf)
    if name in table and (device or runtime):
        module, cls = table[name]
        known = getattr(importlib.import_module(module), cls).default_conf
        for key, value in (('device', device), ('runtime', runtime)):
            if value and key in known and key not in out:
                out[key] = value
    return out


def _check_on_floorplan(views: Views, width: int, height: int) -> None:
    """Refuse a registration that puts the reference positions off the floor plan."""
    x, y = views.positions_px[:, 0], views.positions_px[:, 1]
    off = ~((x >= -0.05 * width) & (x <= 1.05 * width) & (y >= -0.05 * height)
            & (y <= 1.05 * height))
    if off.mean() > 0.1:
        raise MappingError(f'floor-plan registration puts {int(off.sum())} of {len(off)} views '
                           f'off the {width}x{height} floor plan; check the correspondences')


def _stats(values: np.ndarray) -> Optional[Dict[str, float]]:
    if not len(values):
        return None
    return {'median': round(float(np.median(values)), 4), 'mean': round(float(values.mean()), 4),
            'p90': round(float(np.percentile(values, 90)), 4)}


def _read_floorplan(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise MappingError(f'{path}: floor plan missing or not an image')
    return image


def _frame_poses(config: MapConfig, source: FrameSource):
    """Return (frames with poses, T or None, Registration or None)."""
    stepped = source.select(config.frame_step)
    kept = stepped[::config.alpha]
    if config.photos is not None:
        table = {_frame_key(k): v for k, v in pose_io.read_photo_csv(config.photos).items()}
        frames = [FramePose(ref, *table[ref.name][1], intrinsics=table[ref.name][0])
                  for ref in kept if ref.name in table]
        if not frames:
            raise MappingError(f'{config.photos}: names no photo of {config.frames}')
        return frames, *_registration(config, source, frames, None)
    if config.poses is None:
        raise MappingError('no poses: give --poses (TUM trajectory or floor-plan CSV)')
    if config.poses.suffix.lower() == '.csv':
        if config.meters_per_pixel is None:
            raise MappingError(f'{config.poses}: floor-plan poses need --meters-per-pixel')
        table = {_frame_key(k): v for k, v in pose_io.read_floorplan_csv(config.poses).items()}
        frames = [FramePose(ref, *pose_io.floorplan_frame_pose(
            *table[ref.name], config.meters_per_pixel)) for ref in kept if ref.name in table]
        missing = len(kept) - len(frames)
        if missing:
            LOG.warning('%s: %d of %d frames have no pose and are skipped', config.poses,
                        missing, len(kept))
        T = pose_io.floorplan_frame_transform(config.meters_per_pixel)
    else:
        tum = pose_io.read_tum(config.poses)
        if len(tum) == len(source):
            frames = [FramePose(ref, *tum[ref.index]) for ref in kept]
        elif len(tum) == len(stepped):
            frames = [FramePose(ref, *tum[i * config.alpha]) for i, ref in enumerate(kept)]
        else:
            raise MappingError(f'{config.poses}: {len(tum)} poses for {len(source)} frames '
                               f'({len(stepped)} after --frame-step); expected one per frame')
        T = None
    if not frames:
        raise MappingError(f'{config.poses}: no frame of {config.frames} has a pose')
    return frames, *_registration(config, source, frames, T)


def _registration(config: MapConfig, source: FrameSource, frames: Sequence[FramePose],
                  T: Optional[np.ndarray]):
    """T and its Registration (or None) from --transform or --correspondences."""
    reg = None
    if config.transform is not None:
        T = registration.read_transform(config.transform)
    elif config.correspondences is not None:
        centres = {**_all_centres(config, source), **{f.ref.name: f.c for f in frames}}
        pts, px, labels = registration.read_correspondences(config.correspondences, centres)
        reg = registration.register(pts, px, labels, config.meters_per_pixel)
        T = reg.T
    if T is None and config.floorplan is not None:
        raise MappingError('a floor plan needs its transform: give --correspondences '
                           '(>= 3 pairs) or --transform, or floor-plan poses (CSV)')
    return T, reg


def _frame_key(name: str) -> str:
    """Frame name of a pose-file entry: an image file name without its suffix."""
    path = Path(name)
    return path.stem if path.suffix.lower() in IMAGE_SUFFIXES else name


def _all_centres(config: MapConfig, source: FrameSource) -> Dict[str, np.ndarray]:
    """Centres of every input frame with a TUM pose (correspondences may name any)."""
    if config.poses is None or config.poses.suffix.lower() == '.csv':
        return {}
    tum = pose_io.read_tum(config.poses)
    if len(tum) != len(source):
        return {}
    return {ref.name: tum[ref.index][1] for ref in source.refs}


def _feature_options(config: MapConfig, extractor) -> Dict:
    """Return what a frame's views and features depend on besides its pixels (cache key)."""
    return {'photos': config.photos is not None, 'theta': config.theta_deg,
            'beta': config.beta, 'fov': config.fov_deg, 'size': list(config.size),
            'min_orb': config.min_orb_keypoints, 'extractor': extractor.describe_model(),
            'code': build_cache.source_digest('models', 'mapping/slicing.py')}


def _views_and_features(config: MapConfig, source: FrameSource, frames: Sequence[FramePose],
                        extractor, report, cache: BuildCache
                        ) -> Tuple[List[ViewPlan], list, int, List[str]]:
    """Cut, filter and describe the views of every frame; also each view's feature key."""
    offsets = [(0, 0.0)] if config.photos else view_offsets_deg(config.theta_deg, config.beta)
    offset_of = dict(offsets)
    count_orb = OrbCounter()
    slicer = ViewSlicer(config.fov_deg, config.size)
    by_name = {f.ref.name: f for f in frames}
    options = _feature_options(config, extractor)
    plans, feats, keys, dropped = [], [], [], 0
    for n, (ref, pano) in enumerate(source.read([f.ref for f in frames])):
        frame = by_name[ref.name]
        if config.photos:
            intr = np.concatenate([[pano.shape[1], pano.shape[0]], frame.intrinsics])
        else:
            intr = view_intrinsics(config.fov_deg, config.size)
        key = build_cache.digest(pano, intr, options)
        entry = cache.get('features', key)
        if entry is None:
            images = [pano] if config.photos else slicer(pano, [off for _, off in offsets])
            kept, got = [], []
            for (k, _), image in zip(offsets, images):
                if count_orb(image) >= config.min_orb_keypoints:
                    kept.append(k)
                    got.append(extractor.extract(image))
            entry = _feature_entry(kept, got, len(offsets) - len(kept), images[0].shape)
            cache.put('features', key, **entry)
        dropped += int(entry['dropped'])
        for k, f in zip(entry['k'].tolist(), _entry_features(entry)):
            pose = None
            if frame.R is not None:
                pose = pose_io.pose_matrix(*view_pose(frame.R, frame.c, offset_of[k]))
            plans.append(ViewPlan(frame, k, offset_of[k], pose, intr))
            feats.append(f)
            keys.append(f'{key}/{k}')
        report(n + 1, len(frames))
    return plans, feats, dropped, keys


def _feature_entry(kept: List[int], feats: list, dropped: int, shape) -> Dict[str, np.ndarray]:
    counts = [len(f) for f in feats]
    dim = feats[0].descriptors.shape[1] if feats else 0
    return {'k': np.array(kept, np.int64), 'dropped': np.array(dropped),
            'offsets': np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
            'keypoints': np.concatenate([f.keypoints for f in feats]) if feats
            else np.zeros((0, 2), np.float32),
            'descriptors': np.concatenate([f.descriptors for f in feats]) if feats
            else np.zeros((0, dim), np.float32),
            'scores': np.concatenate([f.scores for f in feats]) if feats
            else np.zeros(0, np.float32),
            'image_size': np.array(feats[0].image_size if feats else (shape[1], shape[0]))}


def _entry_features(entry: Dict[str, np.ndarray]) -> list:
    o, size = entry['offsets'], tuple(int(v) for v in entry['image_size'])
    return [Features(entry['keypoints'][a:b], entry['descriptors'][a:b], entry['scores'][a:b],
                     size) for a, b in zip(o[:-1], o[1:])]


def _global_model(config: MapConfig):
    conf = dict(config.global_conf)
    model = get_global_descriptor(config.global_model, conf)
    if 'extractor' in model.conf and 'extractor' not in conf:
        # a feature-based global model must describe queries with the map's extractor
        conf.update(extractor=config.extractor, extractor_conf=dict(config.extractor_conf))
        model = get_global_descriptor(config.global_model, conf)
    return model


def _describe_all(config: MapConfig, source: FrameSource, plans: Sequence[ViewPlan],
                  feats: list, model, report) -> np.ndarray:
    """Global descriptor of every kept view (frames are read and sliced again)."""
    rows_of: Dict[str, List[int]] = {}
    for i, p in enumerate(plans):
        rows_of.setdefault(p.frame.ref.name, []).append(i)
    out: List[Optional[np.ndarray]] = [None] * len(plans)
    refs = [plans[rows[0]].frame.ref for rows in rows_of.values()]
    slicer = ViewSlicer(config.fov_deg, config.size)
    for n, (ref, pano) in enumerate(source.read(refs)):
        rows = rows_of[ref.name]
        images = [pano] if config.photos else slicer(pano, [plans[i].offset_deg for i in rows])
        desc = model.describe_batch(images, [feats[i] for i in rows])
        for i, d in zip(rows, desc):
            out[i] = d
        report(n + 1, len(refs))
    return np.stack(out).astype(np.float32)


def _boundaries(floorplan: np.ndarray, edits_path: Optional[Path], threshold: Optional[int],
                min_wall_px: int, meters_per_pixel: Optional[float]) -> np.ndarray:
    segs = boundary_stage.extract_boundaries(floorplan, threshold, min_wall_px,
                                             meters_per_pixel)
    if edits_path is not None:
        segs = boundary_stage.apply_edits(segs, boundary_stage.read_edits(edits_path))
    return segs


def navigable_graph(views: Views, boundaries_px: np.ndarray, meters_per_pixel: float,
                    clearance_m: float, max_edge_m: Optional[float]) -> nx.Graph:
    """
    Build the navigable graph over the reference positions (one per frame) and doors.

    Door waypoints (:mod:`unav_ros.mapping.doors`, ids ``door_<k>_a``/``_b``) let
    the graph pass through door gaps that no straight line between two reference
    positions clears.
    """
    return graph_over_positions(mapfile.reference_positions_px(views), boundaries_px,
                                meters_per_pixel, clearance_m, max_edge_m)


def graph_over_positions(positions_px: Dict[str, Tuple[float, float]], boundaries_px: np.ndarray,
                         meters_per_pixel: float, clearance_m: float,
                         max_edge_m: Optional[float]) -> nx.Graph:
    """:func:`navigable_graph` over named floor-plan positions instead of a map's views."""
    positions = {**door_waypoints(boundaries_px, meters_per_pixel, clearance_m=clearance_m),
                 **positions_px}
    return build_navigable_graph(positions, boundaries_px, meters_per_pixel, clearance_m,
                                 max_edge_m)


def graph_summary(graph: nx.Graph) -> Dict[str, int]:
    """Return nodes, edges and connected components of a graph."""
    return {'nodes': graph.number_of_nodes(), 'edges': graph.number_of_edges(),
            'components': nx.number_connected_components(graph) if len(graph) else 0}


def rebuild_navigation(map_dir: Path, boundary_edits: Optional[Path] = None,
                       destinations: Optional[Path] = None, extract_boundaries: bool = True,
                       clearance_m: float = 0.25, max_edge_m: Optional[float] = 12.0,
                       wall_threshold: Optional[int] = None, min_wall_px: int = 8) -> Dict:
    """
    Re-run boundaries (from the map's floor plan), destinations and the graph of a map.

    Without ``destinations`` the map's destinations are kept (re-tied to their views);
    with ``extract_boundaries=False`` the stored boundaries are kept.
    """
    data = mapfile.load_map(map_dir, with_features=False)
    if data.floorplan_path is None or data.T is None:
        raise MappingError(f'{map_dir}: the map has no floor plan or no T; navigation needs '
                           f'both')
    segs = data.boundaries_px
    if extract_boundaries:
        segs = _boundaries(_read_floorplan(data.floorplan_path), boundary_edits,
                           wall_threshold, min_wall_px, data.meters_per_pixel)
    elif boundary_edits is not None:
        segs = boundary_stage.apply_edits(segs, boundary_stage.read_edits(boundary_edits))
    if destinations is not None:
        dests = destination_stage.tie_to_views(
            destination_stage.read_destinations(destinations), data.views, segs)
    else:
        dests = destination_stage.tie_to_views(
            [{'name': d.name, 'x_px': d.x_px, 'y_px': d.y_px, 'view': d.view}
             for d in data.destinations], data.views, segs)
    graph = navigable_graph(data.views, segs, data.meters_per_pixel, clearance_m, max_edge_m)
    mapfile.save_boundaries(map_dir, segs)
    mapfile.save_destinations(map_dir, dests)
    mapfile.save_graph(map_dir, graph)
    return {'boundaries': len(segs), 'destinations': [d.name for d in dests],
            'graph': graph_summary(graph)}


def realign(map_dir: Path, correspondences: Optional[Path] = None,
            transform: Optional[Path] = None, clearance_m: float = 0.25,
            max_edge_m: Optional[float] = 12.0) -> Dict:
    """Replace a map's T (from correspondences or a transform file), then rebuild its graph."""
    data = mapfile.load_map(map_dir, with_features=False)
    reg = None
    if transform is not None:
        T = registration.read_transform(transform)
    elif correspondences is not None:
        centres = {f: data.views.cam_to_world[data.views.frames.index(f), :, 3]
                   for f in set(data.views.frames)}
        pts, px, labels = registration.read_correspondences(correspondences, centres)
        reg = registration.register(pts, px, labels, data.meters_per_pixel)
        T = reg.T
    else:
        raise MappingError('realign needs --correspondences or --transform')
    mapfile.save_transform(map_dir, T, None if reg is None else reg.residuals_px)
    out = rebuild_navigation(map_dir, extract_boundaries=False, clearance_m=clearance_m,
                             max_edge_m=max_edge_m)
    out['registration'] = None if reg is None else reg.to_json()
    return out
