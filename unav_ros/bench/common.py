"""Helpers shared by the benchmarks: timing statistics, test images, data folders."""

from pathlib import Path
import time
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

# Where the shared real test data lives in a development checkout (../shared/data).
DEV_DATA = Path(__file__).resolve().parents[3] / 'shared' / 'data'
SCANNET_PAIR = ('scene0711_00_frame-001680.jpg', 'scene0711_00_frame-001995.jpg')


def time_calls(fn: Callable[[], object], repeat: int, warmup: int = 1) -> Dict[str, float]:
    """Call ``fn`` warmup + repeat times; return median and p90 of the timed calls in ms."""
    for _ in range(warmup):
        fn()
    times: List[float] = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1000.0)
    return {'median_ms': float(np.median(times)), 'p90_ms': float(np.percentile(times, 90)),
            'runs': repeat}


def bench_images(size: Tuple[int, int], data_dir: Optional[Path] = None) -> List[np.ndarray]:
    """
    Return two overlapping BGR images of ``size`` (w, h): a real ScanNet pair if present.

    Without the data, a smooth random texture and a shifted copy stand in.
    """
    import cv2
    folder = Path(data_dir or DEV_DATA) / 'scannet_pairs'
    paths = [folder / name for name in SCANNET_PAIR]
    if all(p.is_file() for p in paths):
        return [cv2.resize(cv2.imread(str(p)), size, interpolation=cv2.INTER_AREA)
                for p in paths]
    rng = np.random.default_rng(0)
    w, h = size
    noise = rng.random((h // 4 + 8, w // 4 + 8)).astype(np.float32)
    texture = cv2.resize(noise, (w + 32, h + 32), interpolation=cv2.INTER_CUBIC)
    texture = (255 * (texture - texture.min()) / np.ptp(texture)).astype(np.uint8)
    gray = [texture[:h, :w], texture[16:16 + h, 24:24 + w]]
    return [cv2.cvtColor(g, cv2.COLOR_GRAY2BGR) for g in gray]


def peak_rss_mb() -> float:
    """Return this process's peak resident memory in MiB (Linux ru_maxrss is in KiB)."""
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def format_table(rows: List[Dict[str, object]], columns: List[str]) -> str:
    """Format rows as a fixed-width text table with the given columns."""
    def cell(v: object) -> str:
        if isinstance(v, float):
            return 'inf' if not np.isfinite(v) else f'{v:.1f}'
        return '' if v is None else str(v)
    cells = [[cell(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) if cells else len(c)
              for i, c in enumerate(columns)]
    lines = ['  '.join(c.ljust(w) for c, w in zip(columns, widths)),
             '  '.join('-' * w for w in widths)]
    lines += ['  '.join(v.ljust(w) for v, w in zip(row, widths)) for row in cells]
    return '\n'.join(lines)


def add_site_arguments(parser) -> None:
    """Add the synthetic-building arguments: ``--seeds``, ``--size``, ``--cache``, ``--preset``."""
    parser.add_argument('--seeds', default='0', help='generator seeds, comma-separated (0)')
    parser.add_argument('--size', default='small', help='site size (small)')
    parser.add_argument('--cache', default=str(Path.home() / '.cache' / 'unav_ros' / 'bench'),
                        help='where sites and maps are built once (default %(default)s)')
    parser.add_argument('--preset', default='accurate', choices=('quick', 'default', 'accurate'),
                        help='map build preset (unav map build --preset; default %(default)s)')
    parser.add_argument('--quick', dest='preset', action='store_const', const='quick',
                        help='the same as --preset quick (the ORB test map)')


def parse_seeds(text) -> List[int]:
    """Return the seeds of a comma-separated ``--seeds`` value."""
    return [int(s) for s in str(text).split(',') if s.strip()]
