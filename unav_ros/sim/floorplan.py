"""Floor-plan image (architect style: dark walls on light paper) and the overview picture."""

import math
from typing import Optional, Sequence, Tuple

import cv2
import numpy as np

from unav_ros.geometry import FloorPlanFrame
from unav_ros.sim.layout import Layout
from unav_ros.sim.plan_architect import draw_architect_plan

WALL_THICKNESS_M = 0.15
PAPER = 250
INK = 25


def plan_frame(layout: Layout) -> FloorPlanFrame:
    """Pixel frame of the floor-plan image of ``layout``."""
    mpp = layout.spec.meters_per_pixel
    return FloorPlanFrame(mpp, int(round(layout.depth_m / mpp)))


def plan_size_px(layout: Layout) -> Tuple[int, int]:
    """(width, height) of the floor-plan image in pixels."""
    mpp = layout.spec.meters_per_pixel
    return int(round(layout.width_m / mpp)), int(round(layout.depth_m / mpp))


PLAN_STYLES = ('clean', 'architect')


def draw_floorplan(layout: Layout, style: str = 'clean', seed: int = 0) -> np.ndarray:
    """
    Greyscale floor plan of ``layout`` in ``style``.

    'clean': dark walls 0.15 m thick, door swings and room labels in light grey.
    'architect': :mod:`unav_ros.sim.plan_architect` (varying wall thickness,
    windows, swings, names and dimensions, fixtures in black; drawn from ``seed``).
    """
    frame = plan_frame(layout)
    w, h = plan_size_px(layout)
    if style == 'architect':
        return draw_architect_plan(layout, frame, (w, h), seed)
    if style != 'clean':
        raise ValueError(f'unknown floor-plan style {style!r}; choose from {PLAN_STYLES}')
    img = np.full((h, w), PAPER, np.uint8)
    half = WALL_THICKNESS_M / 2.0
    for wall in layout.walls:
        if wall.door >= 0:
            continue
        a, b = np.asarray(wall.p0), np.asarray(wall.p1)
        d = (b - a) / max(wall.length_m, 1e-12)
        n = np.array([-d[1], d[0]])
        corners = [a - d * half + n * half, b + d * half + n * half,
                   b + d * half - n * half, a - d * half - n * half]
        px = frame.m_to_px(np.array(corners))
        cv2.fillConvexPoly(img, np.round(px * 16).astype(np.int32), INK, cv2.LINE_AA, 4)
    for door in layout.doors:  # quarter-circle swing into the room, thin and grey
        hinge = np.asarray(door.p0)
        leaf = door.width_m
        inward = -np.asarray(door.outward)
        along = (np.asarray(door.p1) - hinge) / leaf
        arc = [hinge + leaf * (math.cos(t) * along + math.sin(t) * inward)
               for t in np.linspace(0, math.pi / 2, 12)]
        pts = np.round(frame.m_to_px(np.array(arc))).astype(np.int32)
        cv2.polylines(img, [pts], False, 160, 1, cv2.LINE_AA)
        end = np.round(frame.m_to_px(hinge + leaf * inward)).astype(int)
        cv2.line(img, tuple(np.round(frame.m_to_px(hinge)).astype(int)), tuple(end), 140, 1,
                 cv2.LINE_AA)
    scale = 0.35 if layout.spec.meters_per_pixel >= 0.04 else 0.45
    for space in layout.spaces[1:]:
        cx, cy = np.round(frame.m_to_px(space.centre)).astype(int)
        (tw, th), _ = cv2.getTextSize(space.name, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        cv2.putText(img, space.name, (cx - tw // 2, cy + th // 2), cv2.FONT_HERSHEY_SIMPLEX,
                    scale, 150, 1, cv2.LINE_AA)
    return img


def draw_overview(floorplan: np.ndarray, mapping_px: Sequence[Sequence[float]],
                  queries_px: Sequence[Sequence[float]], walk_px: Sequence[Sequence[float]],
                  destinations: Sequence[Tuple[str, float, float]],
                  mapping_yaw_deg: Optional[Sequence[float]] = None,
                  mapping_path_px: Optional[Sequence[Sequence[float]]] = None) -> np.ndarray:
    """
    Colour overview: plan, mapping walk and panoramas (blue), test points (red), walk (green).

    ``mapping_path_px`` is the walked path (drawn thin); without it consecutive
    panoramas are joined.
    """
    img = cv2.cvtColor(floorplan, cv2.COLOR_GRAY2BGR) if floorplan.ndim == 2 else floorplan.copy()
    scale = 2 if max(img.shape[:2]) < 1200 else 1
    img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    band = 84  # legend strip above the plan
    img = cv2.copyMakeBorder(img, band, 0, 0, 0, cv2.BORDER_CONSTANT, value=(255, 255, 255))

    def pt(p):
        return (int(round(p[0] * scale)), int(round(p[1] * scale)) + band)
    path = mapping_path_px if mapping_path_px is not None else mapping_px
    if len(path) > 1:
        cv2.polylines(img, [np.array([pt(p) for p in path], np.int32)], False,
                      (220, 140, 40), 1, cv2.LINE_AA)
    for k, p in enumerate(mapping_px):
        cv2.circle(img, pt(p), 4, (200, 90, 0), -1, cv2.LINE_AA)
        if mapping_yaw_deg is not None:
            yaw = math.radians(mapping_yaw_deg[k])
            tip = (p[0] + 12 * math.cos(yaw), p[1] + 12 * math.sin(yaw))
            cv2.line(img, pt(p), pt(tip), (200, 90, 0), 1, cv2.LINE_AA)
    if len(walk_px) > 1:
        cv2.polylines(img, [np.array([pt(p) for p in walk_px], np.int32)], False,
                      (40, 170, 40), 2, cv2.LINE_AA)
    for k, p in enumerate(queries_px):
        cv2.drawMarker(img, pt(p), (30, 30, 220), cv2.MARKER_TILTED_CROSS, 14, 2, cv2.LINE_AA)
        cv2.putText(img, str(k), (pt(p)[0] + 6, pt(p)[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                    (30, 30, 220), 1, cv2.LINE_AA)
    for name, x, y in destinations:
        cv2.circle(img, pt((x, y)), 5, (0, 160, 230), 2, cv2.LINE_AA)
    legend = [('mapping panoramas', (200, 90, 0)), ('test points', (30, 30, 220)),
              ('traveller walk', (40, 170, 40)), ('destinations', (0, 160, 230))]
    for k, (text, colour) in enumerate(legend):
        y = 18 + 18 * k
        cv2.rectangle(img, (8, y - 10), (20, y), colour, -1)
        cv2.putText(img, text, (26, y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1,
                    cv2.LINE_AA)
    return img
