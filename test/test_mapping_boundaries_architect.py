"""Boundaries of architect-style plans: text, swings, fixtures, windows, two-line walls."""

import cv2
import numpy as np
import pytest

from unav_ros.bench.floorplan import ground_truth_walls_px, measure
from unav_ros.mapping.boundaries import coverage, extract_boundaries, wall_mask
from unav_ros.mapping.doors import door_waypoints
from unav_ros.sim.floorplan import draw_floorplan, plan_frame
from unav_ros.sim.layout import generate_layout, OUTSIDE

MPP = 0.025


def _crafted() -> np.ndarray:
    """
    Draw a 10 x 6 m plan at 2.5 cm/px.

    A thick outer wall with a window, a two-line inner wall with a door gap
    and its swing, a room name, a desk drawn against a wall.
    """
    img = np.full((240, 400), 255, np.uint8)
    # outer box, 0.3 m thick, with a window (faces and glass as thin lines) at x 150-230 on top
    for (x0, y0), (x1, y1) in (((20, 20), (150, 20)), ((230, 20), (380, 20)),
                               ((380, 20), (380, 220)), ((380, 220), (20, 220)),
                               ((20, 220), (20, 20))):
        cv2.line(img, (x0, y0), (x1, y1), 0, 12)
    for y in (14, 20, 26):
        cv2.line(img, (150, y), (230, y), 0, 1)
    # inner wall at x = 200 from y 20 to 220, drawn as two lines 5 px apart, door gap y 100-140
    for x in (197, 202):
        cv2.line(img, (x, 20), (x, 100), 0, 1)
        cv2.line(img, (x, 140), (x, 220), 0, 1)
    for y in (100, 140):
        cv2.line(img, (197, y), (202, y), 0, 1)
    cv2.ellipse(img, (200, 100), (40, 40), 0, 0, 90, 0, 1)   # the swing
    cv2.line(img, (200, 100), (240, 100), 0, 1)              # the open leaf
    cv2.putText(img, 'OFFICE 3.50 x 4.00', (230, 180), cv2.FONT_HERSHEY_SIMPLEX, 0.5, 0, 1)
    cv2.rectangle(img, (40, 26), (100, 54), 0, 1)             # a desk against the top wall
    return img


CRAFTED_WALLS = np.array([[[20, 20], [380, 20]], [[380, 20], [380, 220]],
                          [[380, 220], [20, 220]], [[20, 220], [20, 20]],
                          [[200, 20], [200, 100]], [[200, 140], [200, 220]]], np.float64)


def test_crafted_plan_walls_windows_and_two_line_walls_found_text_and_symbols_not():
    """Every wall is found, the window is a wall, text, swing and desk are not."""
    segs = extract_boundaries(_crafted(), meters_per_pixel=MPP)
    assert coverage(CRAFTED_WALLS, segs, 4.0) > 0.97
    assert coverage(segs, CRAFTED_WALLS, 4.0) > 0.97
    window = np.array([[[152.0, 20.0], [228.0, 20.0]]])
    assert coverage(window, segs, 2.0) > 0.95
    mask = wall_mask(_crafted(), band_px=0.35 / MPP, min_band_px=0.45 / MPP,
                     min_mark_px=0.75 / MPP)
    assert mask[168:186, 226:360].sum() == 0          # the printed name and dimensions
    assert mask[60:100, 206:240].sum() == 0           # the swing
    assert mask[30:54, 40:100].sum() == 0             # the desk


def test_crafted_plan_door_gap_stays_open():
    """The door between the two rooms is a gap with waypoints on both sides."""
    segs = extract_boundaries(_crafted(), meters_per_pixel=MPP)
    gap = np.array([[[200.0, 104.0], [200.0, 136.0]]])
    assert coverage(gap, segs, 2.0) == 0.0
    doors = door_waypoints(segs, MPP)
    sides = np.array(list(doors.values()))
    assert len(sides) == 2 and np.allclose(sorted(sides[:, 0]), [180.0, 220.0], atol=2.0)
    assert np.allclose(sides[:, 1], 120.0, atol=2.0)


def test_architect_plan_draws_what_it_says():
    """Thick exterior and thin interior walls, windows, labels and fixtures inside rooms."""
    layout = generate_layout(0, 'small')
    clean = draw_floorplan(layout, 'clean')
    plan = draw_floorplan(layout, 'architect', seed=0)
    assert plan.shape == clean.shape and not np.array_equal(plan, clean)
    assert np.array_equal(plan, draw_floorplan(layout, 'architect', seed=0))
    frame = plan_frame(layout)
    ink = (plan < 128).astype(np.uint8)
    dist = cv2.distanceTransform(ink, cv2.DIST_L2, 3)

    def stroke_px(wall):  # the widest stroke along the wall (a window is thin lines)
        d = (np.asarray(wall.p1) - wall.p0) / wall.length_m  # probes 0.35 m clear of the ends
        pts = [np.asarray(wall.p0) + t * d for t in np.arange(0.35, wall.length_m - 0.3, 0.1)]
        px = np.round(frame.m_to_px(np.array(pts))).astype(int)
        return max(2 * dist[y - 2:y + 3, x - 2:x + 3].max() for x, y in px)
    solid = [w for w in layout.walls if w.door < 0 and w.length_m >= 1.0]
    exterior = [stroke_px(w) for w in solid if OUTSIDE in (w.left, w.right)]
    interior = [stroke_px(w) for w in solid if OUTSIDE not in (w.left, w.right)]
    assert min(exterior) >= 0.25 / MPP - 2
    assert max(interior) <= 0.15 / MPP + 2 < min(exterior)
    # printed labels: ink near every room's centre, which the clean plan leaves light grey
    for space in layout.spaces[1:]:
        cx, cy = np.round(frame.m_to_px(space.centre)).astype(int)
        assert ink[cy - 15:cy + 15, cx - 40:cx + 40].sum() > 50, space.name
        assert (clean[cy - 15:cy + 15, cx - 40:cx + 40] < 128).sum() == 0
    # windows: stretches of exterior wall lines with paper between the faces
    gt = ground_truth_walls_px(layout, frame)
    assert coverage(gt, extract_boundaries(plan, meters_per_pixel=MPP), 4.0) > 0.99
    with pytest.raises(ValueError, match='style'):
        draw_floorplan(layout, 'sketch')


@pytest.mark.parametrize('seed,size', [(0, 'small'), (1, 'small'), (2, 'medium')])
def test_architect_plan_gives_the_walls_and_one_connected_graph(seed, size):
    """
    Meet issue 22's targets on a generated architect plan.

    Wall recall and precision >= 0.95, every destination reachable, no edge
    outside the building or through a wall.
    """
    row = measure(seed, size, 'architect')
    assert row['recall'] >= 0.95 and row['precision'] >= 0.95, (row['recall'], row['precision'])
    assert row['components'] == 1
    assert row['untied'] == 0 and row['no_route'] == 0
    assert row['outside'] == 0 and row['through_wall'] == 0


def test_clean_plan_short_wall_between_corner_and_door_is_found():
    """
    Find a 0.5 m wall between a corner and a door (a spur that Hough misses).

    No route cuts through it (medium seed 0: 7 edges did).
    """
    row = measure(0, 'medium', 'clean')
    assert row['through_wall'] == 0 and row['recall'] >= 0.999
