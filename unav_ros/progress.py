"""
Progress of long stages: one implementation for the map build, the simulator and evaluation.

:class:`StageProgress` is a ``progress(stage, done, total)`` callback. On a
terminal each stage gets a tqdm bar (count, rate, ETA); anywhere else (a log
file, a pipe, a test log) it writes a line every ``interval_s`` seconds while a
stage runs and one when it ends, in tqdm's format
(``views:  40%|####      | 120/300 [00:31<00:47, 3.81it/s]``), so no stage is
ever silent for long. ``write`` sends those lines elsewhere (e.g. a logger).
"""

import sys
import time
from typing import Callable, Dict, Optional, TextIO

from tqdm import tqdm


class StageProgress:
    """``progress(stage, done, total)``: a bar per stage on a terminal, log lines elsewhere."""

    def __init__(self, stream: Optional[TextIO] = None, interval_s: float = 5.0,
                 write: Optional[Callable[[str], None]] = None, tty: Optional[bool] = None,
                 unit: str = 'it'):
        self._stream = stream
        self.interval_s = float(interval_s)
        self.unit = unit
        self._write = write
        self._tty = tty
        self._bars: Dict[str, tqdm] = {}
        self._started: Dict[str, float] = {}
        self._last: Dict[str, float] = {}
        self.lines = 0

    @property
    def stream(self) -> TextIO:
        """Return the stream written to: the given one, else the current ``sys.stderr``."""
        return self._stream if self._stream is not None else sys.stderr

    @property
    def tty(self) -> bool:
        """Return whether bars are drawn (a terminal stream and no ``write``)."""
        if self._tty is not None:
            return self._tty
        isatty = getattr(self.stream, 'isatty', None)
        return self._write is None and bool(isatty and isatty())

    def __call__(self, stage: str, done: int, total: int) -> None:
        """Report ``done`` of ``total`` for ``stage`` (total 0: unknown)."""
        now = time.monotonic()
        first = stage not in self._started
        if first:
            self._started[stage] = now
        finished = bool(total) and done >= total
        if self.tty:
            bar = self._bars.get(stage)
            if bar is None:
                bar = self._bars[stage] = tqdm(total=total or None, desc=stage,
                                               file=self.stream, unit=self.unit,
                                               dynamic_ncols=True, leave=True)
            if total and bar.total != total:
                bar.total = total
            bar.update(done - bar.n)
            if finished:
                bar.close()
                del self._bars[stage]
            return
        # the first line after interval_s, or at the end: a stage that fails at once says
        # nothing (its error does)
        if first:
            self._last[stage] = now
        if not finished and (first or now - self._last[stage] < self.interval_s):
            return
        self._last[stage] = now
        line = tqdm.format_meter(done, total or None, now - self._started[stage], ncols=72,
                                 prefix=stage, unit=self.unit, ascii=True)
        self.lines += 1
        if self._write is not None:
            self._write(line)
        else:
            self.stream.write(line + '\n')
            self.stream.flush()
        if finished:
            self._started.pop(stage, None)
            self._last.pop(stage, None)

    def close(self) -> None:
        """Close the open bars (a stage left unfinished by an error)."""
        for bar in self._bars.values():
            bar.close()
        self._bars.clear()
