"""
The map build's work cache: features per frame, global descriptors, matches per pair, landmarks.

Entries live in a folder beside the map (``<map>.cache`` unless ``cache_dir`` is
given), one file each, named by a hash of everything they depend on (the
frame's pixels and the slicing and model options; the two views' features and
poses and the matching options; all the matches, poses and triangulation
options), like hloc's per-image entries. A re-run after
an edit of boundaries or destinations, or with a changed option of a later
stage, reads what did not change; a killed build resumes with every entry
written before it died. Every file is written to a temporary name and renamed,
so a killed build never leaves half an entry; an unreadable entry is recomputed.
"""

import hashlib
import json
import logging
import os
from pathlib import Path
import tempfile
from typing import Any, Dict, Optional

import numpy as np

LOG = logging.getLogger(__name__)


def digest(*parts: Any) -> str:
    """Return a short hash of JSON-able parts and arrays."""
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            h.update(str((part.dtype, part.shape)).encode())
            h.update(np.ascontiguousarray(part).tobytes())
        else:
            h.update(json.dumps(part, sort_keys=True, default=str).encode())
        h.update(b'|')
    return h.hexdigest()[:20]


class BuildCache:
    """Named ``.npz`` entries under ``root`` (None: a cache that keeps nothing)."""

    def __init__(self, root: Optional[Path]):
        self.root = Path(root) if root is not None else None
        self.counts: Dict[str, Dict[str, int]] = {}

    def _count(self, kind: str, what: str) -> None:
        self.counts.setdefault(kind, {'reused': 0, 'computed': 0})[what] += 1

    def get(self, kind: str, key: str) -> Optional[Dict[str, np.ndarray]]:
        """Return the arrays of entry ``kind/key``, or None (counted as computed)."""
        if self.root is not None:
            path = self.root / kind / f'{key}.npz'
            if path.is_file():
                try:
                    with np.load(path, allow_pickle=False) as data:
                        arrays = {k: data[k] for k in data.files}
                    self._count(kind, 'reused')
                    return arrays
                except (OSError, ValueError, EOFError) as exc:
                    LOG.warning('%s: unreadable cache entry, recomputed (%s)', path, exc)
        self._count(kind, 'computed')
        return None

    def put(self, kind: str, key: str, **arrays: np.ndarray) -> None:
        """Write entry ``kind/key`` atomically (nothing without a root)."""
        if self.root is None:
            return
        folder = self.root / kind
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix='.tmp-', suffix='.npz', dir=folder)
        try:
            with os.fdopen(fd, 'wb') as fh:
                np.savez(fh, **arrays)
            os.replace(tmp, folder / f'{key}.npz')
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise


def source_digest(*names: str) -> str:
    """Return a hash of package sources (folders or files under ``unav_ros``) an entry uses."""
    pkg = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for name in names:
        path = pkg / name
        for src in (sorted(path.glob('*.py')) if path.is_dir() else [path]):
            h.update(src.name.encode())
            h.update(src.read_bytes())
    return h.hexdigest()[:12]
