"""
Architect-style floor plan: what a real plan holds besides the walls, with the walls still known.

Drawn from the layout and a seed (black ink on white paper, anti-aliased):

* walls of varying thickness: exterior walls 0.25-0.32 m, interior ones
  0.10-0.15 m (at least 4 px), each centred on its ground-truth line; a share
  of the interior walls drawn as two thin parallel lines (unfilled), as CAD
  plans often draw partitions;
* window symbols in exterior walls: the wall's two faces as thin lines, the
  glass as a thin line between them, thin jambs across; a window is a wall;
* door swings in the walls' ink: the open leaf and its quarter arc;
* room names and their dimensions ("3.50 x 4.00") printed inside the rooms;
* fixtures drawn in thin lines: desks against walls, round tables with chairs,
  toilets and basins in restrooms;
* dimension lines with ticks and figures outside the building, and a title.

The ground truth stays the layout's walls (door gaps open, windows closed).
"""

import math
from typing import Tuple

import cv2
import numpy as np

from unav_ros.geometry import FloorPlanFrame
from unav_ros.sim.layout import Layout, OUTSIDE

PAPER = 255
INK = 0
EXTERIOR_M = (0.25, 0.32)
INTERIOR_M = (0.10, 0.15)
MIN_WALL_PX = 4.0
OUTLINE_SHARE = 0.3
WINDOW_SHARE = 0.6
_SHIFT = 4


def _px(frame: FloorPlanFrame, pts_m) -> np.ndarray:
    return np.round(frame.m_to_px(np.asarray(pts_m, np.float64)) * (1 << _SHIFT)).astype(
        np.int32)


def _line(img, frame, a, b, thickness: int = 1) -> None:
    cv2.line(img, tuple(_px(frame, a)), tuple(_px(frame, b)), INK, thickness, cv2.LINE_AA,
             _SHIFT)


def _band(a: np.ndarray, b: np.ndarray, half: float, extend: float) -> np.ndarray:
    """Corners of the rectangle of half-width ``half`` around a->b, ends grown by ``extend``."""
    d = (b - a) / max(np.linalg.norm(b - a), 1e-12)
    n = np.array([-d[1], d[0]])
    return np.array([a - d * extend + n * half, b + d * extend + n * half,
                     b + d * extend - n * half, a - d * extend - n * half])


def _text(img, frame, text: str, centre_m, scale: float) -> None:
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    cx, cy = np.round(frame.m_to_px(np.asarray(centre_m))).astype(int)
    cv2.putText(img, text, (int(cx - tw // 2), int(cy + th // 2)), cv2.FONT_HERSHEY_SIMPLEX,
                scale, INK, 1, cv2.LINE_AA)


def _walls(img, frame: FloorPlanFrame, layout: Layout, rng: np.random.Generator) -> None:
    mpp = layout.spec.meters_per_pixel
    min_m = MIN_WALL_PX * mpp
    ext = max(float(rng.uniform(*EXTERIOR_M)), min_m)
    hollow = np.zeros_like(img)
    windows = []
    for wall in layout.walls:
        if wall.door >= 0:
            continue
        a, b = np.asarray(wall.p0, np.float64), np.asarray(wall.p1, np.float64)
        exterior = OUTSIDE in (wall.left, wall.right)
        t = ext if exterior else max(float(rng.uniform(*INTERIOR_M)), min_m)
        half = t / 2.0
        length = wall.length_m
        pieces = [(a, b, half, half)]  # solid parts, with how far they reach past each end
        if exterior and length >= 2.0 and rng.random() < WINDOW_SHARE:
            w = float(rng.uniform(0.8, min(1.8, length - 0.8)))
            s = float(rng.uniform(0.4, length - 0.4 - w))
            d = (b - a) / length
            w0, w1 = a + d * s, a + d * (s + w)
            pieces = [(a, w0, half, 0.0), (w1, b, 0.0, half)]
            windows.append((w0, w1, half))
        for p, q, grow_p, grow_q in pieces:
            d = (q - p) / np.linalg.norm(q - p)
            band = _band(p - d * grow_p, q + d * grow_q, half, 0.0)
            cv2.fillConvexPoly(img, _px(frame, band), INK, cv2.LINE_AA, _SHIFT)
        if not exterior and rng.random() < OUTLINE_SHARE:
            line_m = 1.5 * mpp  # keep the faces, clear the inside short of the junctions
            inner = _band(a, b, half - line_m, -(half + line_m))
            if length > 2 * (half + line_m):
                cv2.fillConvexPoly(hollow, _px(frame, inner), 255, cv2.LINE_AA, _SHIFT)
    img[:] = np.maximum(img, hollow)
    for w0, w1, half in windows:
        d = (w1 - w0) / np.linalg.norm(w1 - w0)
        n = np.array([-d[1], d[0]])
        for off in (half, -half, 0.0):
            _line(img, frame, w0 + n * off, w1 + n * off)
        for end in (w0, w1):
            _line(img, frame, end + n * half, end - n * half)


def _doors(img, frame: FloorPlanFrame, layout: Layout) -> None:
    for door in layout.doors:
        hinge = np.asarray(door.p0, np.float64)
        leaf = door.width_m
        inward = -np.asarray(door.outward, np.float64)
        along = (np.asarray(door.p1) - hinge) / leaf
        arc = [hinge + leaf * (math.cos(t) * along + math.sin(t) * inward)
               for t in np.linspace(0, math.pi / 2, 16)]
        cv2.polylines(img, [_px(frame, arc)], False, INK, 1, cv2.LINE_AA, _SHIFT)
        _line(img, frame, hinge, hinge + leaf * inward)


def _fixtures(img, frame: FloorPlanFrame, layout: Layout, rng: np.random.Generator) -> None:
    door_of = {d.room: d for d in layout.doors}
    for space in layout.spaces[1:]:
        x0, y0, x1, y1 = space.rects[0]
        door = door_of.get(space.index)
        # the side opposite the door: fixtures stand against it
        out = np.asarray(door.outward) if door is not None else np.array([0.0, -1.0])
        centre = np.array(space.centre)
        if space.name == 'Restroom':
            for k in range(2):
                cx = x0 + 0.6 + 0.9 * k
                cy = y1 - 0.05 if out[1] < 0 else y0 + 0.05
                s = -1 if out[1] < 0 else 1
                tank = _band(np.array([cx - 0.25, cy + s * 0.1]),
                             np.array([cx + 0.25, cy + s * 0.1]), 0.1, 0.0)
                cv2.polylines(img, [_px(frame, tank)], True, INK, 1, cv2.LINE_AA, _SHIFT)
                bowl = [np.array([cx + 0.18 * math.cos(t), cy + s * (0.45 + 0.25 * math.sin(t))])
                        for t in np.linspace(0, 2 * math.pi, 20)]
                cv2.polylines(img, [_px(frame, bowl)], True, INK, 1, cv2.LINE_AA, _SHIFT)
            continue
        if rng.random() < 0.7:  # a desk against the wall opposite the door
            if abs(out[1]) > 0.5:
                yw = y1 if out[1] < 0 else y0
                s = -1 if out[1] < 0 else 1
                xa = float(rng.uniform(x0 + 0.3, max(x0 + 0.31, x1 - 1.9)))
                desk = [[xa, yw], [xa + 1.6, yw], [xa + 1.6, yw + s * 0.7], [xa, yw + s * 0.7]]
            else:
                xw = x1 if out[0] < 0 else x0
                s = -1 if out[0] < 0 else 1
                ya = float(rng.uniform(y0 + 0.3, max(y0 + 0.31, y1 - 1.9)))
                desk = [[xw, ya], [xw, ya + 1.6], [xw + s * 0.7, ya + 1.6], [xw + s * 0.7, ya]]
            cv2.polylines(img, [_px(frame, desk)], True, INK, 1, cv2.LINE_AA, _SHIFT)
        table = rng.random() < 0.5
        c = _table_place(layout, space, centre) if table else None
        if c is not None:  # a round table with 4 chairs, clear of the room's label
            circle = [c + 0.45 * np.array([math.cos(t), math.sin(t)])
                      for t in np.linspace(0, 2 * math.pi, 24)]
            cv2.polylines(img, [_px(frame, circle)], True, INK, 1, cv2.LINE_AA, _SHIFT)
            for t in np.arange(4) * math.pi / 2:
                u = np.array([math.cos(t), math.sin(t)])
                chair = _band(c + 0.55 * u, c + 1.0 * u, 0.225, 0.0)
                cv2.polylines(img, [_px(frame, chair)], True, INK, 1, cv2.LINE_AA, _SHIFT)


def _label_scale(layout: Layout) -> Tuple[float, float]:
    """Font scale of the room names and the height in metres of one label line."""
    scale = 0.4 if layout.spec.meters_per_pixel >= 0.04 else 0.5
    return scale, 22 * layout.spec.meters_per_pixel * scale / 0.5


def _table_place(layout: Layout, space, centre: np.ndarray):
    """Centre of a table (1 m round with its chairs) beside the label, or None if none fits."""
    x0, y0, x1, y1 = space.rects[0]
    scale, line_m = _label_scale(layout)
    (tw, _), _ = cv2.getTextSize(space.name.upper(), cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    half_w = tw * layout.spec.meters_per_pixel / 2.0
    for off in ((0.0, -(line_m + 1.15)), (0.0, line_m + 1.15), (half_w + 1.15, 0.0),
                (-(half_w + 1.15), 0.0)):
        c = centre + np.array(off)
        if x0 + 1.1 <= c[0] <= x1 - 1.1 and y0 + 1.1 <= c[1] <= y1 - 1.1:
            return c
    return None


def _labels(img, frame: FloorPlanFrame, layout: Layout) -> None:
    scale, line_m = _label_scale(layout)
    for space in layout.spaces[1:]:
        x0, y0, x1, y1 = space.rects[0]
        cx, cy = space.centre
        _text(img, frame, space.name.upper(), (cx, cy + 0.5 * line_m), scale)
        _text(img, frame, f'{x1 - x0:.2f} x {y1 - y0:.2f}', (cx, cy - 0.5 * line_m),
              scale * 0.8)


def _dimensions(img, frame: FloorPlanFrame, layout: Layout) -> Tuple[float, float]:
    xs = [p[0] for w in layout.walls for p in (w.p0, w.p1)]
    ys = [p[1] for w in layout.walls for p in (w.p0, w.p1)]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    off = 0.55
    tick = 0.12
    scale = 0.35
    _line(img, frame, (x0, y1 + off), (x1, y1 + off))
    for x in (x0, x1):
        _line(img, frame, (x - tick, y1 + off - tick), (x + tick, y1 + off + tick))
        _line(img, frame, (x, y1 + 0.15), (x, y1 + off + 0.2))
    _text(img, frame, f'{x1 - x0:.2f}', ((x0 + x1) / 2, y1 + off + 0.25), scale)
    _line(img, frame, (x0 - off, y0), (x0 - off, y1))
    for y in (y0, y1):
        _line(img, frame, (x0 - off - tick, y - tick), (x0 - off + tick, y + tick))
        _line(img, frame, (x0 - 0.15, y), (x0 - off - 0.2, y))
    _text(img, frame, 'GROUND FLOOR PLAN  1:100', ((x0 + x1) / 2, y0 - 0.6), scale)
    return x1 - x0, y1 - y0


def draw_architect_plan(layout: Layout, frame: FloorPlanFrame, size_px: Tuple[int, int],
                        seed: int) -> np.ndarray:
    """Greyscale architect-style plan of ``layout`` (deterministic in ``seed``)."""
    rng = np.random.default_rng([int(seed), 23])
    w, h = size_px
    img = np.full((h, w), PAPER, np.uint8)
    _walls(img, frame, layout, rng)
    _doors(img, frame, layout)
    _fixtures(img, frame, layout, rng)
    _labels(img, frame, layout)
    _dimensions(img, frame, layout)
    return img
