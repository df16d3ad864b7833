"""
Boundaries: wall segments extracted from the floor-plan image, then edited by hand.

Extraction (walls dark on light, :func:`extract_boundaries`): threshold (Otsu
unless given); keep the strokes wider than a drawing line (an opening drops text,
door swings, fixtures, dimension lines) and fill the band between two close
parallel thin lines (walls drawn as two lines, windows); drop small blobs; thin
the wall mask to one-pixel centre lines (Zhang-Suen), find line segments
(probabilistic Hough), merge collinear pieces, and move their ends to where the
wall's stroke ends (less half its width).

Edit file (JSON, written by the map editor too)::

    {"add": [[[x0, y0], [x1, y1]], ...],
     "remove": [[[x0, y0], [x1, y1]], ...],
     "tolerance_px": 3}

A segment is removed when both its end points lie within ``tolerance_px`` of a
removal segment; additions are appended as they are.
"""

import json
import logging
import math
from pathlib import Path
from typing import Optional

import cv2
import numpy as np

from unav_ros.navigation.segments import SegmentIndex

LOG = logging.getLogger(__name__)


class BoundaryError(ValueError):
    """A floor plan or edit file cannot be used; the message names the file."""


def ink_mask(gray: np.ndarray, threshold: Optional[int] = None) -> np.ndarray:
    """Return the uint8 {0, 1} mask of dark pixels (Otsu's threshold unless given)."""
    if threshold is None:
        _, mask = cv2.threshold(gray, 0, 1, cv2.THRESH_BINARY_INV | cv2.THRESH_OTSU)
        return mask
    return (gray < threshold).astype(np.uint8)


def drop_small_blobs(mask: np.ndarray, min_blob_px: int = 40,
                     min_extent_px: float = 0.0) -> np.ndarray:
    """
    Remove the connected parts of a {0, 1} mask smaller than ``min_blob_px``.

    Parts whose bounding box is shorter than ``min_extent_px`` (diagonal) go too.
    """
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    diag = np.hypot(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT])
    keep = ((stats[:, cv2.CC_STAT_AREA] >= min_blob_px)
            & (diag >= max(math.sqrt(min_blob_px) * 2, min_extent_px)))
    keep[0] = False
    return keep[labels].astype(np.uint8)


def wall_mask(gray: np.ndarray, threshold: Optional[int] = None, min_blob_px: int = 40,
              line_px: int = 2, band_px: float = 14.0, min_band_px: float = 18.0,
              min_mark_px: float = 30.0) -> np.ndarray:
    """
    Return the uint8 {0, 1} mask of wall pixels of a plan (walls dark on light).

    Enclosed gaps no wider than ``band_px`` are filled first (the inside of a
    wall drawn as two lines, of a window between its faces and glass). Walls
    are then the strokes wider than ``line_px`` (a morphological opening removes
    the thin lines of text, door swings, fixtures and dimensions), plus the band
    between two parallel thin lines at most ``band_px`` apart that run side by
    side for at least ``min_band_px`` (such walls left open at an end). Marks
    left standing alone that are smaller than ``min_mark_px`` across (filled
    letters, small symbols) are removed: walls join into larger parts.
    """
    ink = fill_thin_holes(ink_mask(gray, threshold), band_px / 2.0)
    k = int(line_px) + 1
    thick = cv2.morphologyEx(ink, cv2.MORPH_OPEN, np.ones((k, k), np.uint8))
    lines = ink & (1 - cv2.dilate(thick, np.ones((3, 3), np.uint8)))
    return drop_small_blobs(thick | line_bands(lines, band_px, min_band_px), min_blob_px,
                            min_mark_px)


def fill_thin_holes(mask: np.ndarray, max_half_width_px: float) -> np.ndarray:
    """
    Fill the enclosed gaps of a {0, 1} mask no wider than ``2 * max_half_width_px``.

    The inside of a wall drawn as two lines, or a window's, is such a gap; a
    room, a corridor or a doorway's space is wider somewhere and stays, and so
    do gaps that once filled make a stroke wider than ``2 * max_half_width_px
    + 2`` with the lines round them (the strip between a wall and a dimension
    line drawn beside it).
    """
    from scipy import ndimage
    free = (1 - mask).astype(np.uint8)
    n, labels = cv2.connectedComponents(free, connectivity=4)
    if n <= 1:
        return mask
    dist = cv2.distanceTransform(free, cv2.DIST_L2, 3)
    widest = ndimage.maximum(dist, labels, index=np.arange(n))
    fill = widest <= max_half_width_px
    fill[0] = False
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    fill[border] = False
    # filled, a gap and the lines round it must still be no thicker than a wall (the strip
    # between a wall and a dimension line beside it is not the inside of a wall)
    filled = (mask | fill[labels]).astype(np.uint8)
    thickness = ndimage.maximum(cv2.distanceTransform(filled, cv2.DIST_L2, 3), labels,
                                index=np.arange(n))
    fill &= thickness <= max_half_width_px + 1.0
    return (mask | fill[labels]).astype(np.uint8)


def line_bands(lines: np.ndarray, band_px: float, min_band_px: float,
               angle_deg: float = 3.0) -> np.ndarray:
    """
    Fill the band between each two parallel line segments of a thin-line mask.

    Segments (probabilistic Hough, at least ``min_band_px`` long) that are
    parallel within ``angle_deg``, ``1.5`` to ``band_px`` apart and overlap for
    ``min_band_px`` along their direction give the quadrilateral between their
    overlapping parts.
    """
    out = np.zeros_like(lines)
    found = cv2.HoughLinesP(lines * 255, rho=1, theta=math.pi / 360,
                            threshold=max(4, int(min_band_px // 2)),
                            minLineLength=int(min_band_px), maxLineGap=2)
    if found is None or len(found) < 2:
        return out
    segs = found.reshape(-1, 2, 2).astype(np.float64)
    d = segs[:, 1] - segs[:, 0]
    length = np.linalg.norm(d, axis=1)
    u = d / np.maximum(length[:, None], 1e-9)
    i, j = np.triu_indices(len(segs), k=1)
    parallel = np.abs(np.einsum('ij,ij->i', u[i], u[j])) >= math.cos(math.radians(angle_deg))
    i, j = i[parallel], j[parallel]
    n = np.stack([-u[i, 1], u[i, 0]], axis=1)
    mid_j = segs[j].mean(axis=1)
    sep = np.abs(np.einsum('ij,ij->i', mid_j - segs[i, 0], n))
    ok = (sep >= 1.5) & (sep <= band_px)
    i, j, n = i[ok], j[ok], n[ok]
    ti = np.stack([np.zeros(len(i)), length[i]], axis=1)
    tj = np.einsum('kij,kj->ki', segs[j] - segs[i, 0][:, None], u[i])
    lo = np.maximum(ti.min(axis=1), tj.min(axis=1))
    hi = np.minimum(ti.max(axis=1), tj.max(axis=1))
    ok = hi - lo >= min_band_px
    for a, b, lo_k, hi_k, nk in zip(i[ok], j[ok], lo[ok], hi[ok], n[ok]):
        base, along = segs[a, 0], u[a]
        off = float(np.dot(segs[b].mean(axis=0) - base, nk))
        quad = np.array([base + lo_k * along, base + hi_k * along,
                         base + hi_k * along + off * nk, base + lo_k * along + off * nk])
        cv2.fillConvexPoly(out, np.round(quad).astype(np.int32), 1)
    return out


def thin(mask: np.ndarray, max_iterations: int = 100) -> np.ndarray:
    """Zhang-Suen thinning of a {0, 1} mask to one-pixel-wide lines."""
    img = np.pad(mask.astype(np.uint8), 1)
    for _ in range(max_iterations):
        changed = False
        for step in (0, 1):
            c = img[1:-1, 1:-1]
            p2, p3, p4 = img[:-2, 1:-1], img[:-2, 2:], img[1:-1, 2:]
            p5, p6, p7 = img[2:, 2:], img[2:, 1:-1], img[2:, :-2]
            p8, p9 = img[1:-1, :-2], img[:-2, :-2]
            ring = [p2, p3, p4, p5, p6, p7, p8, p9, p2]
            b = sum(p.astype(np.int32) for p in ring[:8])
            a = sum(((ring[k] == 0) & (ring[k + 1] == 1)).astype(np.int32) for k in range(8))
            if step == 0:
                side = (p2 * p4 * p6 == 0) & (p4 * p6 * p8 == 0)
            else:
                side = (p2 * p4 * p8 == 0) & (p2 * p6 * p8 == 0)
            remove = (c == 1) & (b >= 2) & (b <= 6) & (a == 1) & side
            if remove.any():
                c[remove] = 0
                changed = True
        if not changed:
            break
    return img[1:-1, 1:-1]


def merge_collinear(segments: np.ndarray, angle_deg: float = 4.0, offset_px: float = 2.5,
                    gap_px: float = 4.0, mask: Optional[np.ndarray] = None,
                    max_gap_px: float = 40.0, ink_share: float = 0.9) -> np.ndarray:
    """
    Merge segments lying on one line whose extents overlap or nearly touch.

    With a wall ``mask``, pieces up to ``max_gap_px`` apart also merge when at
    least ``ink_share`` of the line between them is wall (thinning breaks a
    centre line where a wall's stroke changes, e.g. at a window); a door's gap
    is paper and stays open.
    """
    segs = list(np.asarray(segments, np.float64).reshape(-1, 2, 2))
    segs.sort(key=lambda s: -np.linalg.norm(s[1] - s[0]))
    out = []
    remaining = np.array(segs).reshape(-1, 2, 2)
    cos_tol = math.cos(math.radians(angle_deg))
    while len(remaining):
        seed, rest = remaining[0], remaining[1:]
        d = seed[1] - seed[0]
        length = np.linalg.norm(d)
        if length < 1e-9:
            remaining = rest
            continue
        u = d / length
        n = np.array([-u[1], u[0]])
        dirs = rest[:, 1] - rest[:, 0]
        cos = np.abs(dirs @ u) / np.maximum(np.linalg.norm(dirs, axis=1), 1e-9)
        off = np.abs((rest - seed[0]) @ n).max(axis=1)
        cand = np.nonzero((cos >= cos_tol) & (off <= offset_px))[0]
        t = (rest[cand] - seed[0]) @ u
        lo_c, hi_c = t.min(axis=1), t.max(axis=1)
        lo, hi = 0.0, length
        merged = np.zeros(len(cand), bool)
        grew = True
        while grew:
            grew = False
            hit = ~merged & (lo_c <= hi + gap_px) & (hi_c >= lo - gap_px)
            if mask is not None and not hit.any():
                near = ~merged & (lo_c <= hi + max_gap_px) & (hi_c >= lo - max_gap_px)
                for k in np.nonzero(near)[0]:
                    a, b = (hi, lo_c[k]) if lo_c[k] > hi else (hi_c[k], lo)
                    if _ink_along(mask, seed[0] + a * u, seed[0] + b * u) >= ink_share:
                        hit[k] = True
            if hit.any():
                lo, hi = min(lo, lo_c[hit].min()), max(hi, hi_c[hit].max())
                merged |= hit
                grew = True
        out.append([seed[0] + lo * u, seed[0] + hi * u])
        keep = np.ones(len(rest), bool)
        keep[cand[merged]] = False
        remaining = rest[keep]
    return np.array(out, np.float64).reshape(-1, 2, 2)


def _ink_along(mask: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Share of the pixels on the line a->b that are set in ``mask`` (1 for a point)."""
    n = max(2, int(np.ceil(np.linalg.norm(b - a))) + 1)
    px = np.round(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)).astype(int)
    h, w = mask.shape
    ok = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
    return float((mask[px[ok, 1], px[ok, 0]] > 0).sum() / n)


def extract_boundaries(floorplan_bgr: np.ndarray, threshold: Optional[int] = None,
                       min_length_px: int = 8,
                       meters_per_pixel: Optional[float] = None) -> np.ndarray:
    """
    Return wall centre-line segments (B, 2, 2) in floor-plan pixels.

    With ``meters_per_pixel`` the sizes of :func:`wall_mask` are in metres
    (walls up to 0.35 m thick, two-line walls drawn side by side for 0.45 m,
    free-standing marks under 0.75 m across are not walls); without it, in
    pixels for a plan of about 2.5 cm per pixel.
    """
    gray = floorplan_bgr
    if gray.ndim == 3:
        gray = cv2.cvtColor(gray, cv2.COLOR_BGR2GRAY)
    band_px, min_band_px, min_mark_px = 14.0, 18.0, 30.0
    if meters_per_pixel:
        band_px, min_band_px, min_mark_px = (v / meters_per_pixel for v in (0.35, 0.45, 0.75))
    mask = wall_mask(gray, threshold, band_px=band_px, min_band_px=min_band_px,
                     min_mark_px=min_mark_px)
    skeleton = thin(mask)
    lines = skeleton_lines(skeleton, min_length_px)
    if not len(lines):
        return np.zeros((0, 2, 2))
    segs = merge_collinear(lines, mask=mask)
    keep = np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1) >= min_length_px
    segs = fit_ends(segs[keep], mask)
    LOG.info('boundaries: %d Hough segments merged into %d', len(lines), len(segs))
    return segs


def skeleton_lines(skeleton: np.ndarray, min_length_px: int) -> np.ndarray:
    """
    Line segments (N, 2, 2) of a one-pixel skeleton: probabilistic Hough, then the rest.

    Hough misses short spurs (a 0.5 m wall between a corner and a door is a
    dozen pixels); each connected piece of the skeleton pixels no Hough
    segment covers that is straight (within 1 px of its fitted line) and at
    least ``min_length_px`` long becomes a segment too.
    """
    lines = cv2.HoughLinesP(skeleton * 255, rho=1, theta=math.pi / 360,
                            threshold=max(4, min_length_px // 2), minLineLength=min_length_px,
                            maxLineGap=2)
    found = np.zeros((0, 2, 2)) if lines is None else lines.reshape(-1, 2, 2).astype(np.float64)
    covered = np.zeros_like(skeleton, dtype=np.uint8)
    for p, q in found.astype(int):
        cv2.line(covered, (int(p[0]), int(p[1])), (int(q[0]), int(q[1])), 1, 3)
    rest = (skeleton > 0) & (covered == 0)
    n, labels = cv2.connectedComponents(rest.astype(np.uint8), connectivity=8)
    extra = []
    for k in range(1, n):
        ys, xs = np.nonzero(labels == k)
        if len(xs) < min_length_px:
            continue
        pts = np.stack([xs, ys], axis=1).astype(np.float64)
        centre = pts.mean(axis=0)
        u = np.linalg.svd(pts - centre, full_matrices=False)[2][0]
        t = (pts - centre) @ u
        off = (pts - centre) @ np.array([-u[1], u[0]])
        if np.abs(off).max() <= 1.0 and t.max() - t.min() >= min_length_px - 1:
            extra.append([centre + t.min() * u, centre + t.max() * u])
    if extra:
        found = np.concatenate([found, np.array(extra)])
    return found


def fit_ends(segments: np.ndarray, mask: np.ndarray, max_grow_px: float = 20.0) -> np.ndarray:
    """
    Move each end of each centre line to where the wall stroke ends, less half its width.

    Thinning shortens a wall at its free ends and junctions by about half its
    width; a wall drawn to its end reaches half its width past the centre
    line's end (a drawn wall is a rectangle round its centre line), so the end
    is the last wall pixel along the line, less the stroke's half width there
    (measured by the distance transform). Ends move by at most ``max_grow_px``.
    """
    segs = np.asarray(segments, np.float64).reshape(-1, 2, 2).copy()
    if not len(segs):
        return segs
    dist = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
    h, w = mask.shape
    steps = np.arange(0.0, max_grow_px + 0.5, 0.5)
    for s in segs:
        d = s[1] - s[0]
        length = np.linalg.norm(d)
        if length < 1e-9:
            continue
        u = d / length
        mid = s.mean(axis=0)
        x, y = np.round(mid).astype(int)
        half = float(dist[min(max(y, 0), h - 1), min(max(x, 0), w - 1)]) if 0 <= x < w and \
            0 <= y < h else 1.0
        for end, sign in ((0, -1.0), (1, 1.0)):
            pts = s[end] + sign * steps[:, None] * u
            px = np.round(pts).astype(int)
            inside = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
            ink = np.zeros(len(px), bool)
            ink[inside] = mask[px[inside, 1], px[inside, 0]] > 0
            run = int(np.argmin(ink)) if not ink.all() else len(ink)
            last = steps[run - 1] if run > 0 else 0.0
            s[end] = s[end] + sign * (last - max(half - 0.5, 0.0)) * u
    return segs


def read_edits(path: Path) -> dict:
    """Read and check a boundary edit file."""
    try:
        raw = json.loads(Path(path).read_text(encoding='utf-8'))
    except FileNotFoundError:
        raise BoundaryError(f'{path}: missing') from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BoundaryError(f'{path}: not valid JSON ({exc})') from None
    if not isinstance(raw, dict):
        raise BoundaryError(f'{path}: expected an object with "add" and/or "remove"')
    out = {'tolerance_px': float(raw.get('tolerance_px', 3.0))}
    for key in ('add', 'remove'):
        try:
            out[key] = np.asarray(raw.get(key, []), np.float64).reshape(-1, 2, 2)
        except ValueError:
            raise BoundaryError(f'{path}: "{key}" must be a list of [[x0, y0], [x1, y1]]') \
                from None
        if not np.all(np.isfinite(out[key])):
            raise BoundaryError(f'{path}: "{key}" holds non-finite coordinates')
    return out


def apply_edits(segments: np.ndarray, edits: dict) -> np.ndarray:
    """Remove the segments covered by ``edits['remove']``, then append ``edits['add']``."""
    segs = np.asarray(segments, np.float64).reshape(-1, 2, 2)
    remove = edits.get('remove', np.zeros((0, 2, 2)))
    if len(remove) and len(segs):
        index = SegmentIndex(remove, edits['tolerance_px'])
        d0 = index.min_distance(segs[:, 0], segs[:, 0])
        d1 = index.min_distance(segs[:, 1], segs[:, 1])
        segs = segs[~((d0 <= edits['tolerance_px']) & (d1 <= edits['tolerance_px']))]
    return np.concatenate([segs, edits.get('add', np.zeros((0, 2, 2)))])


def coverage(segments: np.ndarray, reference: np.ndarray, tolerance_px: float,
             step_px: float = 1.0) -> float:
    """Return the share of ``segments``' length lying within ``tolerance_px`` of ``reference``."""
    segs = np.asarray(segments, np.float64).reshape(-1, 2, 2)
    lengths = np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1)
    if lengths.sum() == 0:
        return 0.0
    n = np.maximum(1, np.ceil(lengths / step_px)).astype(np.int64)
    seg_of = np.repeat(np.arange(len(segs)), n)
    k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    t = (k + 0.5) / np.repeat(n, n)
    pts = segs[seg_of, 0] + t[:, None] * (segs[seg_of, 1] - segs[seg_of, 0])
    d = SegmentIndex(np.asarray(reference, np.float64).reshape(-1, 2, 2),
                     tolerance_px).min_distance(pts, pts)
    weight = lengths[seg_of] / n[seg_of]
    return float(weight[d <= tolerance_px].sum() / lengths.sum())
