"""Benchmark of the mapping pipeline: median and p90 time per stage over repeated builds."""

import dataclasses
from pathlib import Path
import time
from typing import Dict, List

import numpy as np

from unav_ros.mapfile import load_map
from unav_ros.mapping.config import MapConfig
from unav_ros.mapping.pipeline import build_map


def run_bench(config: MapConfig, repeat: int = 3) -> str:
    """Build the map ``repeat`` times; return a table of time and peak RSS per stage."""
    runs: List[Dict[str, Dict]] = []
    for _ in range(max(1, repeat)):
        summary = build_map(dataclasses.replace(config, cache=False))  # every stage works
        runs.append({s['stage']: s for s in summary['stages']})
    loads = []
    for _ in range(max(3, repeat)):
        start = time.perf_counter()
        load_map(config.out, with_features=True)
        loads.append(time.perf_counter() - start)
    lines = [f'views {summary["views"]["kept"]}, landmarks {summary["landmarks"]["count"]}, '
             f'{repeat} builds',
             f'{"stage":<12} {"median s":>9} {"p90 s":>8} {"peak RSS MB (1st run)":>22}']
    for stage in runs[0]:
        t = np.array([r[stage]['seconds'] for r in runs if stage in r])
        lines.append(f'{stage:<12} {np.median(t):9.2f} {np.percentile(t, 90):8.2f} '
                     f'{runs[0][stage]["peak_rss_mb"]:22.1f}')
    total = np.array([sum(s['seconds'] for s in r.values()) for r in runs])
    lines.append(f'{"total":<12} {np.median(total):9.2f} {np.percentile(total, 90):8.2f}')
    lines.append(f'{"load_map":<12} {np.median(loads):9.3f} {np.percentile(loads, 90):8.3f}')
    return '\n'.join(lines)


def synthetic_map(n_views: int, keypoints_per_view: int, descriptor_dim: int,
                  global_dim: int, n_landmarks: int, seed: int = 0):
    """Return a random MapData of the given size (for load benchmarks)."""
    import networkx as nx

    from unav_ros.mapfile import FeatureShard, FeatureStore, MapData, Views
    rng = np.random.default_rng(seed)
    k = keypoints_per_view
    total = n_views * k
    shard = FeatureShard(
        offsets=np.arange(0, total + 1, k, dtype=np.int64),
        keypoints=rng.uniform(0, 640, (total, 2)).astype(np.float32),
        descriptors=rng.standard_normal((total, descriptor_dim), dtype=np.float32),
        scores=rng.uniform(size=total).astype(np.float32),
        landmark_ids=rng.integers(-1, n_landmarks, total))
    poses = np.tile(np.concatenate([np.eye(3), np.zeros((3, 1))], axis=1), (n_views, 1, 1))
    views = Views([f'v{i:06d}' for i in range(n_views)],
                  [f'f{i // 18:05d}' for i in range(n_views)],
                  rng.uniform(0, 1000, (n_views, 2)), rng.uniform(0, 360, n_views), poses,
                  np.tile([640, 360, 417, 417, 319.5, 179.5], (n_views, 1)))
    glob = rng.standard_normal((n_views, global_dim), dtype=np.float32)
    return MapData(site='bench', floor='1', meters_per_pixel=0.05, floorplan_size=(1000, 1000),
                   T=np.array([[20.0, 0, 0], [0, 20.0, 0]]), views=views,
                   features=FeatureStore([shard]),
                   landmarks_xyz=rng.standard_normal((n_landmarks, 3)),
                   global_descriptors=glob / np.linalg.norm(glob, axis=1, keepdims=True),
                   graph=nx.Graph())


def run_load_bench(map_dir, n_views: int = 5000, keypoints_per_view: int = 1024,
                   descriptor_dim: int = 64, global_dim: int = 4096, repeat: int = 5) -> str:
    """Write a synthetic map of the given size; return load times (median, p90) and memory."""
    from unav_ros.mapfile import save_map
    from unav_ros.mapping.stages import rss_bytes
    n_landmarks = n_views * keypoints_per_view // 4
    start = time.perf_counter()
    save_map(map_dir, synthetic_map(n_views, keypoints_per_view, descriptor_dim, global_dim,
                                    n_landmarks), floorplan=np.full((1000, 1000, 3), 255,
                                                                    np.uint8))
    save_s = time.perf_counter() - start
    times, rss = [], []
    for _ in range(max(1, repeat)):
        before = rss_bytes()
        start = time.perf_counter()
        data = load_map(map_dir, with_features=True)
        times.append(time.perf_counter() - start)
        rss.append((rss_bytes() - before) / 2 ** 20)
        del data
    touch = time.perf_counter()
    data = load_map(map_dir, with_features=True)
    checksum = sum(float(data.features[i].descriptors[:, 0].sum()) for i in range(0, n_views, 50))
    touch_s = time.perf_counter() - touch
    size_mb = sum(p.stat().st_size for p in Path(map_dir).rglob('*') if p.is_file()) / 2 ** 20
    return '\n'.join([
        f'synthetic map: {n_views} views x {keypoints_per_view} keypoints x {descriptor_dim}-D, '
        f'global {global_dim}-D, {n_landmarks} landmarks; {size_mb:.0f} MB on disk; '
        f'save {save_s:.1f} s',
        f'load_map(with_features=True): median {np.median(times):.3f} s, '
        f'p90 {np.percentile(times, 90):.3f} s over {len(times)} loads; '
        f'RSS growth median {np.median(rss):.0f} MB (features memory-mapped)',
        f'load + read every 50th view descriptors: {touch_s:.3f} s (checksum {checksum:.1f})'])
