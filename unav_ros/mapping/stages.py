"""Per-stage wall time and peak memory (resident set size) of the mapping pipeline."""

from contextlib import contextmanager
import os
import threading
import time
from typing import Callable, Dict, Iterator, List, Optional

Progress = Optional[Callable[[str, int, int], None]]

_PAGE = os.sysconf('SC_PAGE_SIZE') if hasattr(os, 'sysconf') else 4096


def rss_bytes() -> int:
    """Return the current resident set size of this process (0 where unknown)."""
    try:
        with open('/proc/self/statm', encoding='ascii') as fh:
            return int(fh.read().split()[1]) * _PAGE
    except (OSError, ValueError, IndexError):
        return 0


class _PeakSampler(threading.Thread):
    """Samples the RSS every ``interval`` seconds and keeps the largest value."""

    def __init__(self, interval: float = 0.02):
        super().__init__(daemon=True)
        self.interval = interval
        self.peak = rss_bytes()
        self._stop_event = threading.Event()

    def run(self) -> None:
        while not self._stop_event.wait(self.interval):
            self.peak = max(self.peak, rss_bytes())

    def stop(self) -> int:
        self._stop_event.set()
        self.join()
        self.peak = max(self.peak, rss_bytes())
        return self.peak


class StageRecorder:
    """
    Records ``{name, seconds, peak_rss_mb}`` of each stage, in order.

    With ``progress`` (``progress(stage, done, total)``, e.g.
    :class:`unav_ros.progress.StageProgress`) every stage reports its start, what
    it reports itself, and its end.
    """

    def __init__(self, progress: Progress = None):
        self.records: List[Dict] = []
        self.progress = progress

    @contextmanager
    def stage(self, name: str) -> Iterator[Callable[[int, int], None]]:
        """Time a stage; yields a ``report(done, total)`` progress callback."""
        sampler = _PeakSampler()
        sampler.start()
        start = time.perf_counter()
        ended = [False]

        def report(done: int, total: int) -> None:
            if self.progress:
                ended[0] = bool(total) and done >= total
                self.progress(name, done, total)

        report(0, 0)   # every stage says when it starts, and (below) when it ends
        try:
            yield report
            if not ended[0]:
                report(1, 1)
        finally:
            peak = sampler.stop()
            self.records.append({'stage': name, 'seconds': round(time.perf_counter() - start, 3),
                                 'peak_rss_mb': round(peak / 2 ** 20, 1)})
