"""Generate a whole synthetic site on disk (see the package docstring for the layout)."""

from concurrent.futures import ThreadPoolExecutor
import csv
import json
import logging
import math
import os
from pathlib import Path
import shutil
import tempfile
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Union

import cv2
import numpy as np

from unav_ros import cameras
from unav_ros.sim import render, trajectories
from unav_ros.sim.floorplan import draw_floorplan, draw_overview, plan_frame, plan_size_px
from unav_ros.sim.furniture import boxes_json, place_furniture
from unav_ros.sim.layout import generate_layout, Layout
from unav_ros.sim.options import CONFIGS, SimOptions
from unav_ros.sim.photometric import degrade
from unav_ros.sim.site_dir import SITE_FORMAT, SITE_FORMAT_VERSION
from unav_ros.sim.slam_frame import make_slam_frame, tum_line
from unav_ros.sim.textures import build_world, lookalike_rooms
from unav_ros.sim.version import code_version

LOG = logging.getLogger(__name__)


# Per-size settings of the cameras and walks.
PLANS: Dict[str, Dict[str, Any]] = {
    'small': {'pano_spacing_m': 3.5, 'query_points': 10, 'headings': 3, 'walk_length_m': 15.0},
    'medium': {'pano_spacing_m': 1.5, 'query_points': 17, 'headings': 3, 'walk_length_m': 40.0},
}
PANO_SIZE = (2048, 1024)
QUERY_SIZES = ((640, 360), (640, 480))
QUERY_FOV_DEG = (50.0, 90.0)
WALK_SIZE = (640, 360)
WALK_FOV_DEG = 70.0
WALK_RATE_HZ = 10.0
WALK_SPEED_M_S = 1.2
MAPPING_HEIGHT_M = 1.6
MAPPING_STREAM = 11  # the seed's main random stream starts with the mapping walk
QUERY_HEIGHT_M = (1.35, 1.65)
WALK_HEIGHT_M = 1.45
JPEG_QUALITY = 95


def _write_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)


def _imwrite(path: Path, image: np.ndarray) -> None:
    params = [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY] if path.suffix == '.jpg' else []
    if not cv2.imwrite(str(path), image, params):
        raise OSError(f'cannot write image {path}')


def _r(x: float, nd: int = 4) -> float:
    return round(float(x), nd)


def _walls_json(layout: Layout) -> List[Dict[str, Any]]:
    frame = plan_frame(layout)
    out = []
    for w in layout.walls:
        (x0, y0), (x1, y1) = frame.m_to_px(np.array([w.p0, w.p1]))
        out.append({
            'id': w.index, 'x0_px': _r(x0), 'y0_px': _r(y0), 'x1_px': _r(x1), 'y1_px': _r(y1),
            'x0_m': _r(w.p0[0], 6), 'y0_m': _r(w.p0[1], 6),
            'x1_m': _r(w.p1[0], 6), 'y1_m': _r(w.p1[1], 6),
            'z0_m': w.z0, 'z1_m': w.z1, 'door': w.door,
            'left_space': w.left, 'right_space': w.right})
    return out


def _doors_json(layout: Layout) -> List[Dict[str, Any]]:
    frame = plan_frame(layout)
    out = []
    for d in layout.doors:
        (x0, y0), (x1, y1), (cx, cy) = frame.m_to_px(np.array([d.p0, d.p1, d.centre]))
        out.append({
            'id': d.index, 'room': d.room, 'name': layout.spaces[d.room].name,
            'x_px': _r(cx), 'y_px': _r(cy),
            'x0_px': _r(x0), 'y0_px': _r(y0), 'x1_px': _r(x1), 'y1_px': _r(y1),
            'x_m': _r(d.centre[0], 6), 'y_m': _r(d.centre[1], 6), 'width_m': _r(d.width_m, 6)})
    return out


Progress = Callable[[str, int, int], None]


def _render_all(jobs: Sequence[Callable[[], None]], workers: int, stage: str,
                progress: Optional[Progress]) -> None:
    """Run render jobs (threads: numpy and OpenCV release the GIL); report each completion."""
    total = len(jobs)
    if workers <= 1:
        for k, job in enumerate(jobs, start=1):
            job()
            if progress:
                progress(stage, k, total)
        return
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for k, future in enumerate([pool.submit(job) for job in jobs], start=1):
            future.result()
            if progress:
                progress(stage, k, total)


def _white_balance(rng: Optional[np.random.Generator], amount: float) -> List[float]:
    """(B, G, R) channel gains: blue and red in [1 - amount, 1 + amount], green 1."""
    if rng is None:
        return [1.0, 1.0, 1.0]
    return [_r(rng.uniform(1.0 - amount, 1.0 + amount), 3), 1.0,
            _r(rng.uniform(1.0 - amount, 1.0 + amount), 3)]


def mapping_walk(layout, seed: int, size: str, options: SimOptions,
                 rng: Optional[np.random.Generator] = None,
                 obstacles: Sequence = ()) -> List[trajectories.CameraPose]:
    """
    Return the panorama poses of the site's mapping walk.

    ``rng`` is the site's main stream (``[seed, MAPPING_STREAM]``, made here when not
    given; the site draws from it after the walk too); ``obstacles`` its furniture.
    """
    rng = np.random.default_rng([seed, MAPPING_STREAM]) if rng is None else rng
    return trajectories.mapping_poses(
        layout, rng, options.pano_spacing_m or PLANS[size]['pano_spacing_m'],
        height_m=MAPPING_HEIGHT_M, room_panoramas=options.room_panoramas,
        room_rng=np.random.default_rng([seed, 59]), obstacles=obstacles)


def _write_site(tmp: Path, seed: int, size: str, image_ext: str, mp4: bool,
                workers: int, progress: Optional[Progress],
                query_tilt_deg: float, options: SimOptions, config: str) -> Dict[str, Any]:
    t_start = time.monotonic()
    plan = PLANS[size]
    layout = generate_layout(seed, size)
    frame = plan_frame(layout)
    width_px, height_px = plan_size_px(layout)
    floorplan = draw_floorplan(layout, style=options.plan_style, seed=seed)
    _imwrite(tmp / 'floorplan.png', floorplan)
    world = build_world(layout, seed, options)
    boxes = place_furniture(layout, seed, options.furniture_per_room)
    # New randomness of the options comes from streams of its own (the defaults draw none).
    wb_rng = (np.random.default_rng([seed, 61]) if options.white_balance > 0 else None)
    LOG.info('layout and textures: %d walls, %d rooms, %.1f s', len(layout.walls),
             len(layout.spaces) - 1, time.monotonic() - t_start)
    rng = np.random.default_rng([seed, MAPPING_STREAM])

    # Mapping walk: panoramas, TUM trajectory in the SLAM frame, poses in pixels.
    poses = mapping_walk(layout, seed, size, options, rng, boxes)
    first = poses[0]
    slam = make_slam_frame(first.heading_deg, (first.x_m, first.y_m, first.height_m), rng)
    T = slam.floorplan_transform(frame)
    (tmp / 'mapping').mkdir()
    names = [f'frame_{k:04d}.{image_ext}' for k in range(len(poses))]
    tum_rows, pose_rows = [], []
    for name, p in zip(names, poses):
        R, t = slam.camera_to_slam(cameras.camera_rotation(p.heading_deg),
                                   np.array([p.x_m, p.y_m, p.height_m]))
        tum_rows.append(tum_line(p.stamp_s, R, t))
        x_px, y_px = frame.m_to_px([p.x_m, p.y_m])
        pose_rows.append([name, _r(x_px), _r(y_px), _r(p.heading_deg), _r(p.height_m)])
    (tmp / 'mapping' / 'trajectory.tum').write_text(
        '# timestamp tx ty tz qx qy qz qw (camera-to-world, SLAM frame)\n'
        + '\n'.join(tum_rows) + '\n')
    _write_csv(tmp / 'mapping' / 'poses.csv', ['name', 'x_px', 'y_px', 'yaw_deg', 'height_m'],
               pose_rows)

    def pano_job(name, p):
        def job():
            img = render.render_panorama_m(world, (p.x_m, p.y_m), p.height_m, p.heading_deg,
                                           *PANO_SIZE)
            _imwrite(tmp / 'mapping' / name, img)
        return job
    t0 = time.monotonic()
    _render_all([pano_job(n, p) for n, p in zip(names, poses)], workers, 'mapping', progress)
    LOG.info('mapping: %d panoramas %dx%d, %.1f s', len(poses), *PANO_SIZE, time.monotonic() - t0)
    video = None
    if mp4:
        video = 'mapping/mapping.mp4'
        writer = cv2.VideoWriter(str(tmp / video), cv2.VideoWriter_fourcc(*'mp4v'), 2.0,
                                 PANO_SIZE)
        for name in names:
            writer.write(cv2.imread(str(tmp / 'mapping' / name)))
        writer.release()

    # Queries at unseen test points.
    points = trajectories.query_points(layout, rng, plan['query_points'],
                                       [(p.x_m, p.y_m) for p in poses],
                                       min_avoid_m=options.query_min_pano_m,
                                       max_avoid_m=options.query_max_pano_m, obstacles=boxes)
    (tmp / 'queries').mkdir()
    query_rows, query_jobs = [], []
    for k, xy in enumerate(points):
        for j, heading in enumerate(trajectories.query_headings(layout, rng, xy,
                                                                plan['headings'])):
            w, h = QUERY_SIZES[int(rng.integers(len(QUERY_SIZES)))]
            fov = _r(rng.uniform(*QUERY_FOV_DEG), 3)
            cam_h = _r(rng.uniform(*QUERY_HEIGHT_M), 3)
            gain = _r(rng.uniform(*options.query_gain_range), 3)
            noise = _r(rng.uniform(*options.query_noise_range), 2)
            blur = _r(rng.uniform(0.5, 1.5), 2) if rng.random() < 0.3 else 0.0
            pitch = roll = 0.0
            if query_tilt_deg > 0:  # hand-held: tilted up/down, a little rolled
                pitch = _r(rng.uniform(-query_tilt_deg, query_tilt_deg), 3)
                roll = _r(rng.uniform(-query_tilt_deg, query_tilt_deg) / 2.0, 3)
            name = f'q{k:02d}_{j}.{image_ext}'
            x_px, y_px = frame.m_to_px(xy)
            query_rows.append([name, _r(x_px), _r(y_px), heading, fov, k, w, h,
                               _r(cameras.pinhole_focal_px(w, fov)), cam_h, pitch,
                               _r(xy[0], 6), _r(xy[1], 6), gain, noise, blur, roll])
            wb = None
            if wb_rng is not None:
                wb = _white_balance(wb_rng, options.white_balance)
                query_rows[-1] += wb
            seed_q = int(rng.integers(2 ** 31))

            def job(xy=xy, heading=heading, fov=fov, w=w, h=h, cam_h=cam_h, gain=gain,
                    noise=noise, blur=blur, name=name, seed_q=seed_q, pitch=pitch, roll=roll,
                    wb=wb):
                img = render.render_perspective_m(world, xy, cam_h, heading, fov, w, h,
                                                  pitch_deg=pitch, roll_deg=roll)
                img = degrade(img, np.random.default_rng(seed_q), gain, noise, blur, wb)
                _imwrite(tmp / 'queries' / name, img)
            query_jobs.append(job)
    _write_csv(tmp / 'queries' / 'queries.csv',
               ['image', 'x_px', 'y_px', 'heading_deg', 'fov_deg', 'point', 'width', 'height',
                'focal_px', 'height_m', 'pitch_deg', 'x_m', 'y_m', 'gain', 'noise_sigma',
                'blur_sigma', 'roll_deg']
               + (['wb_b', 'wb_g', 'wb_r'] if wb_rng is not None else []),
               query_rows)
    t0 = time.monotonic()
    _render_all(query_jobs, workers, 'queries', progress)
    LOG.info('queries: %d images at %d points, %.1f s', len(query_rows), len(points),
             time.monotonic() - t0)

    # The traveller's walk between two destinations.
    start, goal, node_path = trajectories.choose_walk_route(layout, plan['walk_length_m'])
    walk = trajectories.walk_poses(layout, rng, node_path, WALK_RATE_HZ, WALK_SPEED_M_S,
                                   WALK_HEIGHT_M)
    (tmp / 'walk').mkdir()
    walk_rows, walk_jobs = [], []
    walk_light = None
    if options.walk_lighting:  # one exposure, white balance and noise level for the walk
        light_rng = np.random.default_rng([seed, 67])
        walk_light = {'gain': _r(light_rng.uniform(*options.query_gain_range), 3),
                      'noise_sigma': _r(light_rng.uniform(*options.query_noise_range), 2),
                      'white_balance_bgr': _white_balance(
                          light_rng if options.white_balance > 0 else None,
                          options.white_balance)}
    for k, p in enumerate(walk):
        name = f'frame_{k:04d}.{image_ext}'
        x_px, y_px = frame.m_to_px([p.x_m, p.y_m])
        walk_rows.append([name, _r(p.stamp_s, 6), _r(x_px), _r(y_px), p.heading_deg,
                          WALK_FOV_DEG, _r(p.x_m, 6), _r(p.y_m, 6), _r(p.height_m), 0.0,
                          *WALK_SIZE])
        seed_f = None
        if walk_light is not None:
            walk_rows[-1] += [walk_light['gain'], walk_light['noise_sigma'],
                              *walk_light['white_balance_bgr']]
            seed_f = int(light_rng.integers(2 ** 31))

        def job(p=p, name=name, seed_f=seed_f):
            img = render.render_perspective_m(world, (p.x_m, p.y_m), p.height_m, p.heading_deg,
                                              WALK_FOV_DEG, *WALK_SIZE)
            if seed_f is not None:
                img = degrade(img, np.random.default_rng(seed_f), walk_light['gain'],
                              walk_light['noise_sigma'], 0.0, walk_light['white_balance_bgr'])
            _imwrite(tmp / 'walk' / name, img)
        walk_jobs.append(job)
    _write_csv(tmp / 'walk' / 'walk.csv',
               ['image', 'stamp_s', 'x_px', 'y_px', 'heading_deg', 'fov_deg', 'x_m', 'y_m',
                'height_m', 'pitch_deg', 'width', 'height']
               + (['gain', 'noise_sigma', 'wb_b', 'wb_g', 'wb_r'] if walk_light else []),
               walk_rows)
    t0 = time.monotonic()
    _render_all(walk_jobs, workers, 'walk', progress)
    LOG.info('walk: %d frames from %s to %s, %.1f s', len(walk), start, goal,
             time.monotonic() - t0)
    route_len = sum(math.dist(layout.nodes[a], layout.nodes[b])
                    for a, b in zip(node_path[:-1], node_path[1:]))

    destinations = []
    for d in layout.destinations:
        x_px, y_px = frame.m_to_px(d.xy)
        destinations.append({'name': d.name, 'x_px': _r(x_px), 'y_px': _r(y_px),
                             'x_m': _r(d.xy[0], 6), 'y_m': _r(d.xy[1], 6), 'space': d.space})
    overview = draw_overview(floorplan, [r[1:3] for r in pose_rows],
                             [frame.m_to_px(p) for p in points], [r[2:4] for r in walk_rows],
                             [(d['name'], d['x_px'], d['y_px']) for d in destinations],
                             [r[3] for r in pose_rows],
                             [frame.m_to_px(p) for p, _ in trajectories.mapping_tour(layout)])
    _imwrite(tmp / 'overview.png', overview)
    test_points = []
    for k, p in enumerate(points):
        x_px, y_px = frame.m_to_px(p)
        test_points.append({'id': k, 'x_px': _r(x_px), 'y_px': _r(y_px),
                            'x_m': _r(p[0], 6), 'y_m': _r(p[1], 6)})
    meta = {
        'format': SITE_FORMAT, 'format_version': SITE_FORMAT_VERSION,
        'seed': seed, 'size': size, 'code_version': code_version(),
        'meters_per_pixel': frame.meters_per_pixel, 'floorplan': 'floorplan.png',
        'floorplan_width_px': width_px, 'floorplan_height_px': height_px,
        'wall_height_m': layout.spec.wall_height_m, 'door_height_m': layout.spec.door_height_m,
        'walls': _walls_json(layout), 'doors': _doors_json(layout),
        'spaces': [{'id': s.index, 'name': s.name, 'kind': s.kind,
                    'rects_m': [list(r) for r in s.rects]} for s in layout.spaces],
        'destinations': destinations,
        'T': T.tolist(),
        'slam_frame': {'scale': slam.scale, 'R_slam_from_floor': slam.R.tolist(),
                       'origin_floor_m': slam.origin.tolist(),
                       'slam_from_floor': slam.matrix().tolist()},
        'mapping': {'dir': 'mapping', 'trajectory': 'mapping/trajectory.tum',
                    'poses': 'mapping/poses.csv', 'count': len(poses),
                    'width': PANO_SIZE[0], 'height': PANO_SIZE[1],
                    'camera_height_m': MAPPING_HEIGHT_M, 'video': video},
        'queries': {'dir': 'queries', 'csv': 'queries/queries.csv', 'count': len(query_rows),
                    'test_points': test_points, 'fov_deg_range': list(QUERY_FOV_DEG),
                    'tilt_deg': float(query_tilt_deg)},
        'walk': {'dir': 'walk', 'csv': 'walk/walk.csv', 'count': len(walk),
                 'start': start, 'goal': goal, 'rate_hz': WALK_RATE_HZ,
                 'speed_m_s': WALK_SPEED_M_S, 'fov_deg': WALK_FOV_DEG,
                 'width': WALK_SIZE[0], 'height': WALK_SIZE[1],
                 'route_length_m': _r(route_len, 3),
                 'route_px': [[_r(v) for v in frame.m_to_px(layout.nodes[n])]
                              for n in node_path]},
        'overview': 'overview.png',
        'config': config, 'options': options.to_dict(),
        'furniture': boxes_json(boxes),
        'lookalike_rooms': [list(pair) for pair in lookalike_rooms(layout, seed,
                                                                   options.lookalike_pairs)],
        'generation_s': round(time.monotonic() - t_start, 2),
    }
    if walk_light is not None:
        meta['walk']['lighting'] = walk_light
    (tmp / 'site.json').write_text(json.dumps(meta, indent=1) + '\n')
    return meta


def generate_site(out_dir: Union[str, Path], seed: int = 0, size: str = 'small',
                  image_format: str = 'jpg', mp4: bool = False,
                  workers: Optional[int] = None, progress: Optional[Progress] = None,
                  query_tilt_deg: float = 0.0, options: Optional[SimOptions] = None,
                  config: Optional[str] = None) -> Path:
    """
    Generate the site for ``seed`` and ``size`` into ``out_dir``; return ``out_dir``.

    Everything is written into a temporary sibling directory first and moved
    into place at the end, so ``out_dir`` is either the complete previous
    content or the complete new site. An existing ``out_dir`` must be empty or
    hold a previous site (a ``site.json``). ``progress(stage, done, total)``
    is called after every rendered image (stages 'mapping', 'queries',
    'walk'). ``query_tilt_deg`` > 0 tilts each query up or down by up to that
    many degrees and rolls it by up to half of it (hand-held photos; slower to
    render). ``options`` (default ``SimOptions()``, the original building)
    make the building harder (:mod:`unav_ros.sim.options`); ``config`` is the
    name recorded in ``site.json`` (default: the ``CONFIGS`` name of
    ``options``, else 'custom'). Raises ``ValueError`` for an
    unknown size or image format, or an ``out_dir`` that holds something else.
    """
    if size not in PLANS:
        raise ValueError(f'unknown size {size!r}; choose from {sorted(PLANS)}')
    if image_format not in ('jpg', 'png'):
        raise ValueError(f'image_format must be jpg or png, got {image_format!r}')
    options = options if options is not None else SimOptions()
    if config is None:
        config = next((k for k, v in CONFIGS.items() if v == options), 'custom')
    out = Path(out_dir)
    if out.exists() and (not out.is_dir() or (any(out.iterdir())
                                              and not (out / 'site.json').is_file())):
        raise ValueError(f'{out} exists and is not an empty directory or a generated site; '
                         'refusing to overwrite it')
    out.parent.mkdir(parents=True, exist_ok=True)
    workers = workers or min(2, os.cpu_count() or 1)
    tmp = Path(tempfile.mkdtemp(prefix=f'.{out.name}.tmp-', dir=out.parent))
    os.chmod(tmp, 0o755)
    try:
        _write_site(tmp, int(seed), size, image_format, mp4, workers, progress,
                    float(query_tilt_deg), options, str(config))
        if out.exists():
            old = out.with_name(f'.{out.name}.old-{os.getpid()}')
            os.replace(out, old)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return out
