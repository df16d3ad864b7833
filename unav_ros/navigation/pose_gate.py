"""
The pose gate: localizations that jump farther than a walker can move are held back.

A single wrong localization (a look-alike corridor, a poster seen in another
room) would otherwise move the traveller by metres in one frame and trigger a
spoken re-plan. The gate believes a pose when it lies within
``slack_m + max_speed_mps * elapsed`` of the last believed one; a pose beyond
that is held back until ``confirmations`` poses in a row agree with each other
in the same way, so a genuine re-localization costs ``confirmations - 1``
extra frames. ``confirmations`` 1 believes every pose (no gate). Distances are
in metres, times in seconds; the gate is ROS-free.
"""

from dataclasses import dataclass, field
import math
from typing import List, Optional, Tuple

_Fix = Tuple[float, float, float]  # x (m), y (m), time (s)


@dataclass
class PoseGate:
    """Believe poses a walker could reach; hold back jumps until confirmed."""

    max_speed_mps: float = 2.0
    slack_m: float = 3.0
    confirmations: int = 2
    _last: Optional[_Fix] = field(default=None, init=False, repr=False)
    _pending: List[_Fix] = field(default_factory=list, init=False, repr=False)

    def __post_init__(self) -> None:
        """Check the thresholds (ValueError names the bad one)."""
        if not self.max_speed_mps >= 0:
            raise ValueError(f'max_speed_mps must be >= 0, got {self.max_speed_mps}')
        if not self.slack_m >= 0:
            raise ValueError(f'slack_m must be >= 0, got {self.slack_m}')
        if int(self.confirmations) < 1:
            raise ValueError(f'confirmations must be >= 1, got {self.confirmations}')
        self.confirmations = int(self.confirmations)

    def admit(self, x_m: float, y_m: float, now: float) -> bool:
        """Return whether to believe the pose at (x_m, y_m) taken at ``now``."""
        fix = (float(x_m), float(y_m), float(now))
        if self._last is None or self._reachable(self._last, fix):
            self._believe(fix)
            return True
        if self._pending and not self._reachable(self._pending[-1], fix):
            self._pending = []   # the held-back poses disagree: start counting again
        self._pending.append(fix)
        if len(self._pending) >= self.confirmations:
            self._believe(fix)
            return True
        return False

    def distance_m(self, x_m: float, y_m: float) -> float:
        """Return the distance from the last believed pose (inf before the first)."""
        if self._last is None:
            return math.inf
        return math.hypot(x_m - self._last[0], y_m - self._last[1])

    def reset(self) -> None:
        """Forget the believed pose: the next one is believed whatever it is."""
        self._last, self._pending = None, []

    def _reachable(self, a: _Fix, b: _Fix) -> bool:
        elapsed = max(b[2] - a[2], 0.0)
        return math.hypot(b[0] - a[0], b[1] - a[1]) <= self.slack_m + self.max_speed_mps * elapsed

    def _believe(self, fix: _Fix) -> None:
        self._last, self._pending = fix, []
