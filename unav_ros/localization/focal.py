"""
The camera's focal length, learned once from confident PnP fixes (ROS-free).

A backpack camera keeps one focal length all day, but PnP with an unknown focal
length estimates it per frame, and a wrong one gives "dolly zoom" poses metres off.
:class:`FocalLearner` collects the free-focal estimates of confident fixes (PnP
position published, at least ``min_inliers`` inliers, focal estimated rather than
the field-of-view fallback) and, after ``fixes`` of them, fixes the focal length at
their median. It is stored scale-free, as focal length / image width, so a resized
image keeps working.

Reset rule, while a focal length is known:

* ``reset_failures`` consecutive frames whose calibrated PnP gives no confident pose
  while a free-focal PnP on the same points does (the localizer tries one whenever the
  calibrated pose is not confident) reset it; frames where neither finds a pose (a
  wall, too few matches: nothing to do with the focal length) or that did not match at
  all leave the count alone. In the closed-loop trials, counting every frame without
  a calibrated pose reset a correct focal length (0.763 x width, true 0.764) whenever
  the traveller faced a wall, and the next one learned was 10 % off;
* every ``check_every``-th frame the localizer also estimates the focal length freely
  on the same correspondences (:meth:`FocalLearner.check_due`). A check is evidence
  only when its free pose explains at least ``CHECK_INLIER_GAIN`` (1.2) times the
  inliers of the calibrated pose of the same frame: a wrong known focal length loses
  inliers, while a free focal length is often wrong along the dolly-zoom ambiguity
  with as many inliers (on the synthetic walks, checks 20 % off with no more inliers
  reset a correct focal length). When the median of the last such checks (at least
  ``MIN_CHECKS``, at most ``fixes``) differs from the known focal length by more than
  ``max_disagreement`` (a fraction), it is reset.

After a reset the learner collects ``fixes`` new fixes from scratch.

While it learns, the samples so far already say a lot: one camera's focal length does
not change between frames, yet a free-focal PnP on a wrong RANSAC minimum estimates
0.28 or 1.28 x width where the first two fixes said 0.716 (true 0.714), and its pose is
1.4-2.4 m off along the viewing axis (young tracks on the synthetic walks, the last
jumps of the tracking benchmark). Once ``PROVISIONAL_SAMPLES`` (2) samples agree within
``max_disagreement`` of their median, :meth:`FocalLearner.provisional` is that median
and the localizer treats a free estimate further off as it treats an implausible field
of view: it poses the frame again with the provisional focal length fixed
(``focal_source`` 'fallback', which is never a sample).

:func:`load_focals` / :func:`save_focal` / :func:`remove_focal` keep learned focal
lengths in a JSON file keyed by the camera's ``frame_id``, written atomically.
"""

from collections import deque
from dataclasses import dataclass
import json
import logging
import math
import os
from pathlib import Path
import time
from typing import Any, Deque, Dict, List, Optional, Union

import numpy as np

from unav_ros.fileio import atomic_write_text

LOG = logging.getLogger(__name__)

PathLike = Union[str, os.PathLike]
MIN_CHECKS = 3
PROVISIONAL_SAMPLES = 2
CHECK_INLIER_GAIN = 1.2
LEARNED, RESET = 'learned', 'reset'
STORE_VERSION = 1


class FocalStoreError(ValueError):
    """The focal-length store is damaged or holds an invalid entry."""


def fov_deg_of(focal_ratio: float) -> float:
    """Return the horizontal field of view (deg) of a focal length / image width ratio."""
    return math.degrees(2.0 * math.atan(0.5 / float(focal_ratio)))


def check_focal_ratio(value: Any, what: str = 'focal ratio') -> float:
    """Return ``value`` as a plausible focal / width ratio (FOV 10-170 deg) or raise ValueError."""
    try:
        ratio = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{what} must be a number, got {value!r}') from None
    if not math.isfinite(ratio) or ratio <= 0 or not 10.0 <= fov_deg_of(ratio) <= 170.0:
        raise ValueError(f'{what} must be a focal length / image width with a field of view '
                         f'of 10-170 deg, got {value!r}')
    return ratio


@dataclass
class FocalObservation:
    """
    What one localization says about the focal length.

    ``focal_px`` at an image ``image_width`` pixels wide; ``pnp_used``: the published
    position is the PnP one; ``focal_source`` as in
    :class:`~unav_ros.localization.pnp.PnPResult`; ``matched``: the frame matched the
    map (a localization result, PnP or not); ``checked``: a free-focal check ran, with
    ``check_focal_px`` / ``check_inliers`` its outcome (None / 0 when it found no pose).
    """

    focal_px: Optional[float]
    image_width: int
    num_inliers: int
    pnp_used: bool
    focal_source: str = 'estimated'
    matched: bool = True
    checked: bool = False
    check_focal_px: Optional[float] = None
    check_inliers: int = 0

    @classmethod
    def from_result(cls, result) -> 'FocalObservation':
        """Read a :class:`~unav_ros.localization.result.LocalizationResult`."""
        width = int(result.image_size[0]) if result.image_size else 0
        return cls(result.focal_px, width, int(result.num_inliers),
                   result.ok and result.position_source == 'pnp', result.focal_source or '',
                   bool(result.ok), bool(result.focal_checked), result.focal_check_px,
                   int(result.focal_check_inliers))


class FocalLearner:
    """Learns the focal length once from confident fixes and resets it when fixes disagree."""

    def __init__(self, fixes: int = 10, min_inliers: int = 30, reset_failures: int = 5,
                 check_every: int = 10, max_disagreement: float = 0.15,
                 focal_ratio: Optional[float] = None) -> None:
        """
        Set the rule's thresholds (see the module docstring).

        :param fixes: confident fixes whose median becomes the focal length (>= 1).
        :param focal_ratio: a focal length already known (e.g. from the store), or None.
        """
        if int(fixes) < 1 or int(min_inliers) < 1 or int(reset_failures) < 0 \
                or int(check_every) < 0 or not float(max_disagreement) > 0:
            raise ValueError('FocalLearner: need fixes >= 1, min_inliers >= 1, '
                             'reset_failures >= 0, check_every >= 0, max_disagreement > 0')
        self.fixes, self.min_inliers = int(fixes), int(min_inliers)
        self.reset_failures, self.check_every = int(reset_failures), int(check_every)
        self.max_disagreement = float(max_disagreement)
        self.samples: List[float] = []  # focal / width of the confident fixes so far
        self.checks: Deque[float] = deque(maxlen=self.fixes)
        self.failures = 0
        self.frames_since_check = 0
        self.last_reset_reason = ''
        self.focal_ratio: Optional[float] = None
        if focal_ratio is not None:
            self.set_known(focal_ratio)

    @property
    def known(self) -> bool:
        """Tell whether the focal length is fixed."""
        return self.focal_ratio is not None

    def focal_px(self, image_width: int) -> Optional[float]:
        """Return the known focal length at an image ``image_width`` pixels wide, or None."""
        return None if self.focal_ratio is None else self.focal_ratio * float(image_width)

    def set_known(self, focal_ratio: Optional[float]) -> None:
        """Fix the focal length (focal / width; None: unknown, start learning)."""
        self.focal_ratio = None if focal_ratio is None else check_focal_ratio(focal_ratio)
        self.samples.clear()
        self.checks.clear()
        self.failures = self.frames_since_check = 0

    def reset(self, reason: str = 'requested') -> None:
        """Forget the focal length and learn it again from new fixes."""
        if self.focal_ratio is not None:
            LOG.info('focal length %.4f x width reset: %s', self.focal_ratio, reason)
        self.last_reset_reason = reason
        self.set_known(None)

    def check_due(self) -> bool:
        """Tell whether the next frame should also estimate the focal length freely."""
        return (self.known and self.check_every > 0
                and self.frames_since_check + 1 >= self.check_every)

    def update(self, result) -> str:
        """Feed one LocalizationResult; return '', 'learned' or 'reset' (what changed)."""
        return self.add(FocalObservation.from_result(result))

    def provisional(self) -> Optional[float]:
        """
        While learning: the median of the samples so far, once it has support; else None.

        Support: at least ``PROVISIONAL_SAMPLES`` samples within ``max_disagreement`` of
        the median. The localizer takes a free-focal estimate further off than that as
        implausible and poses that frame with the provisional focal length instead.
        """
        if self.known or len(self.samples) < PROVISIONAL_SAMPLES:
            return None
        median = float(np.median(self.samples))
        agree = sum(abs(s - median) <= self.max_disagreement * median for s in self.samples)
        return median if agree >= PROVISIONAL_SAMPLES else None

    def add(self, obs: FocalObservation) -> str:
        """Feed one observation; return '', 'learned' or 'reset' (what changed)."""
        if self.known:
            return self._monitor(obs)
        if (obs.pnp_used and obs.focal_source == 'estimated' and obs.image_width > 0
                and obs.num_inliers >= self.min_inliers and _positive(obs.focal_px)):
            self.samples.append(float(obs.focal_px) / obs.image_width)
            if len(self.samples) >= self.fixes:
                ratio = float(np.median(self.samples))
                n = len(self.samples)
                self.set_known(ratio)
                LOG.info('focal length learned from %d fixes: %.4f x width (FOV %.1f deg)',
                         n, ratio, fov_deg_of(ratio))
                return LEARNED
        return ''

    def _monitor(self, obs: FocalObservation) -> str:
        if obs.checked:
            self.frames_since_check = 0
            if obs.check_inliers >= self.min_inliers and _positive(obs.check_focal_px) \
                    and obs.image_width > 0 \
                    and obs.check_inliers >= CHECK_INLIER_GAIN * obs.num_inliers:
                self.checks.append(float(obs.check_focal_px) / obs.image_width)
        elif obs.matched:
            self.frames_since_check += 1
        if obs.matched:
            calibrated_ok = (obs.pnp_used and obs.focal_source == 'known'
                             and obs.num_inliers >= self.min_inliers)
            free_ok = obs.checked and obs.check_inliers >= self.min_inliers
            if calibrated_ok:
                self.failures = 0
            elif free_ok:   # the free focal length finds the pose the known one cannot
                self.failures += 1
        if self.reset_failures and self.failures >= self.reset_failures:
            self.reset(f'{self.failures} frames in a row posed by a free focal length only')
            return RESET
        if len(self.checks) >= MIN_CHECKS:
            free = float(np.median(self.checks))
            off = abs(free - self.focal_ratio) / self.focal_ratio
            if off > self.max_disagreement:
                self.reset(f'free-focal checks give {free:.4f} x width, {100 * off:.0f} % off')
                return RESET
        return ''


def _positive(value: Optional[float]) -> bool:
    return value is not None and math.isfinite(float(value)) and float(value) > 0


# --- persistence -------------------------------------------------------------------------

def load_focals(path: PathLike, strict: bool = False) -> Dict[str, Dict[str, Any]]:
    """
    Read the store: ``{frame_id: {'focal_ratio': f / w, 'fixes': n, 'updated': unix s}}``.

    A missing file is an empty store. A damaged file (not JSON, wrong layout) or an
    invalid entry raises :class:`FocalStoreError` with ``strict``; otherwise it is
    logged as a warning and skipped (the whole file, or that entry), never a crash.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except FileNotFoundError:
        return {}
    except OSError as exc:
        return _damaged(path, f'cannot read it: {exc}', strict)
    try:
        data = json.loads(text)
    except ValueError as exc:
        return _damaged(path, f'not JSON ({exc})', strict)
    if not isinstance(data, dict) or not isinstance(data.get('cameras'), dict):
        return _damaged(path, 'no "cameras" object', strict)
    out: Dict[str, Dict[str, Any]] = {}
    for camera_id, entry in data['cameras'].items():
        try:
            if not isinstance(entry, dict):
                raise ValueError('not an object')
            ratio = check_focal_ratio(entry.get('focal_ratio'), 'focal_ratio')
        except ValueError as exc:
            if strict:
                raise FocalStoreError(f'{path}: camera {camera_id!r}: {exc}') from None
            LOG.warning('focal store %s: ignoring camera %r: %s', path, camera_id, exc)
            continue
        out[str(camera_id)] = {**entry, 'focal_ratio': ratio}
    return out


def _damaged(path: Path, why: str, strict: bool) -> Dict[str, Dict[str, Any]]:
    if strict:
        raise FocalStoreError(f'focal store {path} is damaged: {why}')
    LOG.warning('focal store %s is damaged (%s): ignoring it', path, why)
    return {}


def load_focal(path: PathLike, camera_id: str) -> Optional[float]:
    """Return the stored focal / width ratio of one camera, or None (damage: a warning)."""
    entry = load_focals(path).get(str(camera_id))
    return None if entry is None else float(entry['focal_ratio'])


def save_focal(path: PathLike, camera_id: str, focal_ratio: float, fixes: int = 0,
               **extra: Any) -> None:
    """
    Store one camera's focal / width ratio, keeping the other cameras' entries.

    Written to a temporary file in the same folder, then renamed over the store, so a
    crash or a full disk never leaves it half-written. A damaged store is replaced
    (with a warning). Raises OSError when the folder is not writable.
    """
    ratio = check_focal_ratio(focal_ratio)
    cameras = load_focals(path)
    cameras[str(camera_id)] = {'focal_ratio': ratio, 'fov_deg': round(fov_deg_of(ratio), 3),
                               'fixes': int(fixes), 'updated': round(time.time(), 3), **extra}
    _write(Path(path), cameras)


def remove_focal(path: PathLike, camera_id: str) -> bool:
    """Remove one camera's entry (after a reset); return whether there was one."""
    cameras = load_focals(path)
    if cameras.pop(str(camera_id), None) is None:
        return False
    _write(Path(path), cameras)
    return True


def _write(path: Path, cameras: Dict[str, Dict[str, Any]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps({'version': STORE_VERSION, 'cameras': cameras},
                                       indent=1, sort_keys=True) + '\n')
