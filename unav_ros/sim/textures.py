"""
Procedural textures of the synthetic building, packed into one atlas.

Every visible wall side gets its own strip (paint colour, multi-scale surface
noise, baseboard, posters with shapes and text-like lines, notice boards,
windows on outer walls, door frames, room-name signs next to and above doors,
fire-safety items), the floor a per-space material (tiles, planks, carpet) and
the ceiling acoustic tiles with light panels and vents. All of it is drawn
once, deterministically from the seed, with numpy and OpenCV; lighting is
baked in (wall orientation, darker corners), so renders are view-independent
apart from perspective.
"""

import math
import string
from typing import Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from unav_ros.sim.furniture import Box, place_furniture
from unav_ros.sim.layout import CORRIDOR, Layout, OUTSIDE, Wall
from unav_ros.sim.options import SimOptions
from unav_ros.sim.render import World

WALL_PPM = 100.0
PLANE_PPM = 50.0
PAD = 8
ATLAS_WIDTH = 8192
MIP_LEVELS = 4
_FONTS = (cv2.FONT_HERSHEY_SIMPLEX, cv2.FONT_HERSHEY_DUPLEX, cv2.FONT_HERSHEY_COMPLEX,
          cv2.FONT_HERSHEY_TRIPLEX)


def _noise(rng: np.random.Generator, h: int, w: int,
           octaves: Tuple[Tuple[int, float], ...]) -> np.ndarray:
    """Sum of smooth random fields: each octave (cell size px, amplitude); zero mean."""
    out = np.zeros((h, w), np.float32)
    for cell, amp in octaves:
        gh, gw = max(2, h // cell + 2), max(2, w // cell + 2)
        grid = rng.standard_normal((gh, gw)).astype(np.float32)
        big = cv2.resize(grid, (gw * cell, gh * cell), interpolation=cv2.INTER_CUBIC)
        out += amp * big[:h, :w]
    return out


def _colour(rng: np.random.Generator, sat: Tuple[float, float],
            val: Tuple[float, float]) -> np.ndarray:
    """Draw a random BGR colour (float 0..255) from saturation and value ranges."""
    hsv = np.uint8([[[rng.integers(0, 180), rng.uniform(*sat) * 255, rng.uniform(*val) * 255]]])
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0].astype(np.float32)


def _put_text(img: np.ndarray, text: str, org: Tuple[int, int], font: int, scale: float,
              colour, thickness: int = 1) -> None:
    """Anti-aliased text on a float image (OpenCV draws text on 8-bit images only)."""
    (tw, th), base = cv2.getTextSize(text, font, scale, thickness)
    x0, y0 = max(0, org[0] - 2), max(0, org[1] - th - 2)
    x1, y1 = min(img.shape[1], org[0] + tw + 2), min(img.shape[0], org[1] + base + 2)
    if x1 <= x0 or y1 <= y0:
        return
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.putText(mask, text, (org[0] - x0, org[1] - y0), font, scale, 255, thickness, cv2.LINE_AA)
    alpha = (mask.astype(np.float32) / 255.0)[..., None]
    region = img[y0:y1, x0:x1]
    region *= 1.0 - alpha
    region += alpha * np.asarray(colour, np.float32)


def _words(rng: np.random.Generator, n: int) -> str:
    letters = string.ascii_uppercase + string.digits
    return ' '.join(''.join(rng.choice(list(letters), int(rng.integers(2, 8)))) for _ in range(n))


def _text_block(img: np.ndarray, rng: np.random.Generator, x0: int, y0: int, x1: int, y1: int,
                colour, line_px: int) -> None:
    """Lines of random 'words' filling a box (text-like texture)."""
    font = _FONTS[int(rng.integers(len(_FONTS)))]
    scale = max(0.25, line_px / 30.0)
    y = y0 + line_px
    while y < y1:
        text = _words(rng, int(rng.integers(2, 6)))
        (tw, _), _ = cv2.getTextSize(text, font, scale, 1)
        if tw > x1 - x0 and len(text) > 3:
            text = text[:max(2, int(len(text) * (x1 - x0) / tw))]
        _put_text(img, text, (x0, y), font, scale, colour, 1)
        y += int(line_px * rng.uniform(1.3, 1.8))


def _poster(rng: np.random.Generator, w: int, h: int) -> np.ndarray:
    """Paint a poster: coloured background, random shapes, a title, text lines, a frame."""
    bg = _colour(rng, (0.1, 0.9), (0.5, 1.0))
    img = np.empty((h, w, 3), np.float32)
    img[:] = bg
    kind = rng.integers(3)
    if kind == 0:  # photo-like smooth blobs
        for c in range(3):
            img[..., c] += _noise(rng, h, w, ((max(4, w // 4), 60.0), (max(2, w // 16), 25.0)))
    for _ in range(int(rng.integers(3, 10))):
        col = _colour(rng, (0.3, 1.0), (0.1, 0.95)).tolist()
        shape = rng.integers(4)
        cx, cy = int(rng.integers(0, w)), int(rng.integers(0, h))
        r = int(rng.integers(max(2, w // 12), max(3, w // 3)))
        if shape == 0:
            cv2.circle(img, (cx, cy), r, col, -1, cv2.LINE_AA)
        elif shape == 1:
            cv2.rectangle(img, (cx - r, cy - r // 2), (cx + r, cy + r // 2), col, -1)
        elif shape == 2:
            pts = rng.integers(0, [w, h], size=(3, 2)).astype(np.int32)
            cv2.fillConvexPoly(img, pts, col, cv2.LINE_AA)
        else:
            cv2.line(img, (cx, cy), (int(rng.integers(0, w)), int(rng.integers(0, h))), col,
                     int(rng.integers(1, 5)), cv2.LINE_AA)
    ink = (20.0, 20.0, 20.0) if bg.mean() > 110 else (240.0, 240.0, 240.0)
    title = _words(rng, int(rng.integers(1, 3)))
    font = _FONTS[int(rng.integers(len(_FONTS)))]
    scale = max(0.35, min(1.6, w / (cv2.getTextSize(title, font, 1.0, 2)[0][0] + 1) * 0.85))
    _put_text(img, title, (int(0.06 * w), int(0.16 * h) + 8), font, scale, ink, 2)
    if h > 40:
        _text_block(img, rng, int(0.08 * w), int(0.62 * h), int(0.92 * w), int(0.95 * h), ink,
                    max(7, h // 14))
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), (40.0, 40.0, 40.0), max(1, w // 60))
    return img


def _notice_board(rng: np.random.Generator, w: int, h: int) -> np.ndarray:
    """Cork board with pinned papers of text."""
    img = np.empty((h, w, 3), np.float32)
    img[:] = (70.0, 120.0, 170.0)
    img += _noise(rng, h, w, ((3, 18.0), (1, 10.0)))[..., None]
    for _ in range(int(rng.integers(4, 10))):
        pw, ph = int(rng.integers(w // 6, w // 3)), int(rng.integers(h // 5, h // 2))
        x, y = int(rng.integers(2, max(3, w - pw - 2))), int(rng.integers(2, max(3, h - ph - 2)))
        paper = _colour(rng, (0.0, 0.35), (0.85, 1.0))
        img[y:y + ph, x:x + pw] = paper
        _text_block(img, rng, x + 3, y + 2, x + pw - 3, y + ph - 2, (40.0, 40.0, 60.0), 7)
        cv2.circle(img, (x + pw // 2, y + 3), 2, _colour(rng, (0.8, 1), (0.6, 1)).tolist(), -1)
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), (30.0, 60.0, 90.0), 4)
    return img


def _window(rng: np.random.Generator, w: int, h: int) -> np.ndarray:
    """Paint a window: bright sky, clouds and far buildings, frame and mullions."""
    rows = np.linspace(0, 1, h, dtype=np.float32)[:, None, None]
    sky = (np.array([235.0, 200.0, 150.0], np.float32) * (1 - rows)
           + np.array([250.0, 240.0, 225.0], np.float32) * rows)
    img = np.broadcast_to(sky, (h, w, 3)).copy()
    img += np.clip(_noise(rng, h, w, ((max(4, w // 5), 40.0), (6, 12.0))), 0, None)[..., None]
    x = 0
    while x < w:
        bw = int(rng.integers(w // 8 + 1, w // 3 + 2))
        top = int(h * rng.uniform(0.45, 0.85))
        col = _colour(rng, (0.0, 0.3), (0.35, 0.75))
        img[top:, x:x + bw] = col
        for wy in range(top + 4, h - 3, 9):
            for wx in range(x + 3, min(w, x + bw) - 3, 8):
                if rng.random() < 0.6:
                    img[wy:wy + 4, wx:wx + 3] = col * 0.6
        x += bw
    frame = (235.0, 235.0, 230.0)
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), frame, 6)
    for k in range(1, int(rng.integers(2, 4))):
        cv2.line(img, (k * w // 3, 0), (k * w // 3, h), frame, 4)
    cv2.line(img, (0, int(h * 0.35)), (w, int(h * 0.35)), frame, 4)
    return img


def _sign(rng: np.random.Generator, text: str, w: int, h: int) -> np.ndarray:
    """Paint a room-name plaque."""
    bg = _colour(rng, (0.5, 0.9), (0.2, 0.5))
    img = np.empty((h, w, 3), np.float32)
    img[:] = bg
    font = cv2.FONT_HERSHEY_DUPLEX
    (tw, th), _ = cv2.getTextSize(text, font, 1.0, 1)
    scale = min(0.8 * w / max(tw, 1), 0.55 * h / max(th, 1))
    (tw, th), _ = cv2.getTextSize(text, font, scale, 1)
    _put_text(img, text, ((w - tw) // 2, (h + th) // 2), font, scale, (245.0, 245.0, 245.0),
              max(1, int(scale * 1.5)))
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), (230.0, 230.0, 230.0), 2)
    return img


def _paste(img: np.ndarray, patch: np.ndarray, x: int, y: int) -> None:
    h, w = patch.shape[:2]
    x0, y0 = max(0, x), max(0, y)
    x1, y1 = min(img.shape[1], x + w), min(img.shape[0], y + h)
    if x1 > x0 and y1 > y0:
        img[y0:y1, x0:x1] = patch[y0 - y:y1 - y, x0 - x:x1 - x]


class _WallPainter:
    """Paints one wall side; knows the layout for door ends, signs and outer walls."""

    def __init__(self, layout: Layout, rng: np.random.Generator):
        self.layout = layout
        self.rng = rng
        self.h = int(round(layout.spec.wall_height_m * WALL_PPM))
        self.door_ends = self._door_ends()
        # Per-space base paint so a room's walls agree; corridors vary per wall section.
        self.paint: Dict[int, np.ndarray] = {
            s.index: _colour(rng, (0.05, 0.35), (0.65, 0.92)) for s in layout.spaces}

    def _door_ends(self) -> Dict[Tuple[int, int], int]:
        """(wall id, 0 for p0 / 1 for p1) -> door id, for wall ends that touch a door jamb."""
        ends = {}
        for wall in self.layout.walls:
            if wall.door >= 0:
                continue
            for k, p in enumerate((wall.p0, wall.p1)):
                for door in self.layout.doors:
                    if min(math.dist(p, door.p0), math.dist(p, door.p1)) < 1e-6:
                        ends[(wall.index, k)] = door.index
        return ends

    def paint_side(self, wall: Wall, side: int, plain: bool = False) -> np.ndarray:
        """Texture of one side (0 = left of p0->p1) of ``wall``; ``plain``: flat paint only."""
        rng = self.rng
        space = wall.left if side == 0 else wall.right
        other = wall.right if side == 0 else wall.left
        length = wall.length_m
        w = max(1, int(math.ceil(length * WALL_PPM)))
        h = self.h
        ppm = WALL_PPM
        base = self.paint[space].copy()
        if space == CORRIDOR:
            base = _colour(rng, (0.05, 0.4), (0.6, 0.9))
        base *= rng.uniform(0.96, 1.04, 3).astype(np.float32)
        if plain:
            return self._paint_plain(wall, side, base, w)
        img = np.empty((h, w, 3), np.float32)
        img[:] = base
        lum = _noise(rng, h, w, ((160, 6.0), (40, 4.0), (8, 3.0), (2, 2.0)))
        grain = rng.normal(0.0, 2.5, (h, w)).astype(np.float32)
        img += (lum + grain)[..., None]
        if space == CORRIDOR and rng.random() < 0.6:  # wainscot / handrail
            top = int(h - rng.uniform(0.9, 1.1) * ppm)
            col = _colour(rng, (0.2, 0.6), (0.3, 0.7))
            img[top:] = col + _noise(rng, h - top, w, ((30, 8.0), (3, 4.0)))[..., None]
            img[top - 4:top + 2] = col * 0.7
        # Baseboard.
        img[h - int(0.1 * ppm):] = base * 0.45 + rng.normal(0, 2, (int(0.1 * ppm), w, 1))
        # Which wall ends touch doors, in texture u (0 = left as seen from this side).
        ends = {}
        for k in (0, 1):
            door = self.door_ends.get((wall.index, k))
            if door is not None:
                at_left = (k == 1) if side == 0 else (k == 0)
                ends['left' if at_left else 'right'] = door
        free = [0.0, length]
        frame_w = 0.08
        if wall.door >= 0:
            self._paint_lintel(img, wall, side, space)
            return img
        for where, door_id in ends.items():
            fw = int(frame_w * ppm)
            z_top = h - int((self.layout.spec.door_height_m + frame_w) * ppm)
            x0 = 0 if where == 'left' else w - fw
            img[z_top:, x0:x0 + fw] = (60.0, 80.0, 110.0) if door_id % 2 else (200.0, 200.0, 205.0)
            edge = x0 + fw - 2 if where == 'left' else x0
            img[z_top:, edge:edge + 2] *= 0.6  # shadow line between frame and wall
            if where == 'left':
                free[0] = 0.45
            else:
                free[1] = length - 0.45
            door = self.layout.doors[door_id]
            if space == CORRIDOR and length > 0.7:  # name plaque beside the door
                sign = _sign(rng, self.layout.spaces[door.room].name, int(0.34 * ppm),
                             int(0.16 * ppm))
                sx = int(0.14 * ppm) if where == 'left' else w - int(0.14 * ppm) - sign.shape[1]
                _paste(img, sign, sx, h - int(1.62 * ppm))
                if where == 'left':
                    free[0] = 0.6
                else:
                    free[1] = length - 0.6
        self._decorate(img, free, space, other)
        return img

    def _paint_plain(self, wall: Wall, side: int, base: np.ndarray, w: int) -> np.ndarray:
        """Flat paint with a faint gradient and grain, a skirting board and door frames."""
        rng = self.rng
        h, ppm = self.h, WALL_PPM
        img = np.empty((h, w, 3), np.float32)
        img[:] = base
        gx = np.linspace(-1.0, 1.0, w, dtype=np.float32)[None, :]
        gy = np.linspace(-1.0, 1.0, h, dtype=np.float32)[:, None]
        shade = (float(rng.uniform(-2.0, 2.0)) * gx + float(rng.uniform(-2.0, 2.0)) * gy
                 + _noise(rng, h, w, ((200, 1.2),))
                 + rng.normal(0.0, 0.6, (h, w)).astype(np.float32))
        img += shade[..., None]
        skirting = int(0.1 * ppm)
        colour = (np.float32(232.0) if rng.random() < 0.5 else base * np.float32(0.6))
        img[h - skirting:] = colour + rng.normal(0.0, 0.5, (skirting, w, 1)).astype(np.float32)
        img[h - skirting:h - skirting + 2] *= np.float32(0.85)
        fw = int(0.08 * ppm)
        if wall.door >= 0:
            y_door = h - int(self.layout.spec.door_height_m * ppm)
            img[y_door - fw:y_door + 2] = ((60.0, 80.0, 110.0) if wall.door % 2
                                           else (200.0, 200.0, 205.0))
            return img
        for k in (0, 1):
            door = self.door_ends.get((wall.index, k))
            if door is None:
                continue
            at_left = (k == 1) if side == 0 else (k == 0)
            z_top = h - int((self.layout.spec.door_height_m + 0.08) * ppm)
            x0 = 0 if at_left else w - fw
            img[z_top:, x0:x0 + fw] = (60.0, 80.0, 110.0) if door % 2 else (200.0, 200.0, 205.0)
        return img

    def _paint_lintel(self, img: np.ndarray, wall: Wall, side: int, space: int) -> None:
        ppm = WALL_PPM
        h, w = img.shape[:2]
        z_door = self.layout.spec.door_height_m
        y_door = h - int(z_door * ppm)
        fw = int(0.08 * ppm)
        frame = (60.0, 80.0, 110.0) if wall.door % 2 else (200.0, 200.0, 205.0)
        img[y_door - fw:y_door + 2] = frame
        if space == CORRIDOR:
            door = self.layout.doors[wall.door]
            sign = _sign(self.rng, self.layout.spaces[door.room].name, int(0.8 * w),
                         int(0.14 * ppm))
            _paste(img, sign, (w - sign.shape[1]) // 2, y_door - fw - int(0.2 * ppm))
        elif self.rng.random() < 0.5:  # exit sign inside rooms
            sign = _sign(self.rng, 'EXIT', int(0.3 * ppm), int(0.12 * ppm))
            sign[..., :] = sign * np.array([0.2, 1.0, 0.2], np.float32)
            _paste(img, sign, (w - sign.shape[1]) // 2, y_door - fw - int(0.18 * ppm))

    def _decorate(self, img: np.ndarray, free: List[float], space: int, other: int) -> None:
        """Posters, boards, windows, extinguishers, switches in the free span ``free`` (m)."""
        rng = self.rng
        ppm = WALL_PPM
        h = img.shape[0]
        x = free[0] + rng.uniform(0.1, 0.6)
        while x < free[1] - 0.3:
            kind = rng.random()
            if other == OUTSIDE and space != CORRIDOR and kind < 0.35:
                ww, wh, bottom = rng.uniform(0.9, 1.6), rng.uniform(1.0, 1.3), 0.9
                patch_fn = _window
            elif kind < 0.75:
                ww, wh = rng.uniform(0.4, 0.9), rng.uniform(0.5, 1.0)
                bottom = rng.uniform(1.0, 1.4)
                patch_fn = _poster
            elif kind < 0.9:
                ww, wh, bottom = rng.uniform(0.8, 1.4), rng.uniform(0.6, 0.9), 1.0
                patch_fn = _notice_board
            else:
                ww, wh, bottom = 0.3, 0.55, 0.75
                patch_fn = None
            if x + ww > free[1]:
                ww = free[1] - x
                if ww < 0.3:
                    break
            pw, ph = int(ww * ppm), int(wh * ppm)
            if patch_fn is None:  # fire extinguisher cabinet
                patch = np.empty((ph, pw, 3), np.float32)
                patch[:] = (30.0, 30.0, 200.0)
                cv2.rectangle(patch, (4, 4), (pw - 5, ph - 5), (220.0, 220.0, 230.0), 2)
                _put_text(patch, 'FIRE', (5, ph // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                          (240.0, 240.0, 240.0), 1)
            else:
                patch = patch_fn(rng, pw, ph)
            _paste(img, patch, int(x * ppm), h - int((bottom + wh) * ppm))
            if rng.random() < 0.3:  # light switch / socket
                sx = int((x + ww + 0.1) * ppm)
                cv2.rectangle(img, (sx, h - int(1.15 * ppm)), (sx + 7, h - int(1.03 * ppm)),
                              (235.0, 235.0, 235.0), -1)
            x += ww + rng.uniform(0.2, 1.4)


def _plane_texture(layout: Layout, rng: np.random.Generator, ceiling: bool,
                   copies: Sequence[Tuple[int, int]] = ()) -> np.ndarray:
    """
    Floor or ceiling image at PLANE_PPM over the whole floor plan (row 0 = top = max y).

    For each (a, b) in ``copies`` room b gets room a's patch (as far as it fits).
    """
    ppm = PLANE_PPM
    w = int(math.ceil(layout.width_m * ppm))
    h = int(math.ceil(layout.depth_m * ppm))
    img = np.full((h, w, 3), 128.0, np.float32)
    for space in layout.spaces:
        for x0, y0, x1, y1 in space.rects:
            c0, c1 = int(x0 * ppm), int(math.ceil(x1 * ppm))
            r0, r1 = int((layout.depth_m - y1) * ppm), int(math.ceil((layout.depth_m - y0) * ppm))
            patch = (_ceiling_patch if ceiling else _floor_patch)(
                rng, r1 - r0, c1 - c0, space.kind, int(r0), int(c0))
            img[r0:r1, c0:c1] = patch
    for a, b in copies:
        (ra, ca, ha, wa), (rb, cb, hb, wb) = (_plane_block(layout, a), _plane_block(layout, b))
        hh, ww = min(ha, hb), min(wa, wb)
        img[rb:rb + hh, cb:cb + ww] = img[ra:ra + hh, ca:ca + ww]
    img += _noise(rng, h, w, ((120, 5.0), (25, 3.0)))[..., None]
    return img


def _plane_block(layout: Layout, space: int) -> Tuple[int, int, int, int]:
    """(row, column, height, width) of a space's first rectangle in a plane image."""
    ppm = PLANE_PPM
    x0, y0, x1, y1 = layout.spaces[space].rects[0]
    c0, c1 = int(x0 * ppm), int(math.ceil(x1 * ppm))
    r0, r1 = int((layout.depth_m - y1) * ppm), int(math.ceil((layout.depth_m - y0) * ppm))
    return r0, c0, r1 - r0, c1 - c0


def _floor_patch(rng: np.random.Generator, h: int, w: int, kind: str,
                 r0: int, c0: int) -> np.ndarray:
    ppm = PLANE_PPM
    material = 0 if kind == 'corridor' else int(rng.integers(1, 4))
    base = (_colour(rng, (0.05, 0.3), (0.55, 0.8)) if material in (0, 3)
            else _colour(rng, (0.3, 0.7), (0.25, 0.6)))
    img = np.empty((h, w, 3), np.float32)
    img[:] = base
    rows, cols = np.indices((h, w))
    rows, cols = rows + r0, cols + c0
    if material in (0, 3):  # tiles with per-tile shade, grout and speckle
        size = int((0.5 if material == 0 else 0.3) * ppm)
        tile = (rows // size) * 10007 + cols // size
        shade = rng.uniform(0.88, 1.12, int(tile.max()) + 1).astype(np.float32)[tile]
        img *= shade[..., None]
        grout = (rows % size < 1) | (cols % size < 1)
        img[grout] *= 0.6
        img += rng.normal(0, 6, (h, w, 1)).astype(np.float32)
    elif material == 1:  # wood planks
        plank = int(0.15 * ppm)
        idx = rows // plank
        offset = rng.integers(0, 5 * ppm, int(idx.max()) + 1)[idx]
        seam = ((cols + offset) % int(1.2 * ppm) < 1) | (rows % plank < 1)
        img *= rng.uniform(0.8, 1.2, int(idx.max()) + 1).astype(np.float32)[idx][..., None]
        img += _noise(rng, h, w, ((2, 6.0),))[..., None]
        img[seam] *= 0.55
    else:  # carpet
        img += _noise(rng, h, w, ((1, 14.0), (4, 10.0)))[..., None]
    return img


def _ceiling_patch(rng: np.random.Generator, h: int, w: int, kind: str,
                   r0: int, c0: int) -> np.ndarray:
    ppm = PLANE_PPM
    img = np.empty((h, w, 3), np.float32)
    img[:] = _colour(rng, (0.0, 0.08), (0.82, 0.93))
    img += rng.normal(0, 7, (h, w, 1)).astype(np.float32)
    size = int(0.6 * ppm)
    rows, cols = np.indices((h, w))
    grid = ((rows + r0) % size < 2) | ((cols + c0) % size < 2)
    img[grid] *= 0.75
    step = int(rng.choice([3, 4, 5]))
    for r in range(size // 2, h - size, size * step):
        for c in range(size // 2, w - size, size * step):
            if rng.random() < 0.8:
                img[r:r + size - 2, c:c + size - 2] = (250.0, 250.0, 252.0)
                img[r + size // 2 - 1:r + size // 2 + 1, c:c + size - 2] = 225.0
            elif rng.random() < 0.5:
                for k in range(r + 3, r + size - 4, 4):
                    img[k:k + 2, c + 3:c + size - 5] = 90.0
    for _ in range(max(1, h * w // 4000)):
        cv2.circle(img, (int(rng.integers(0, w)), int(rng.integers(0, h))), 2,
                   (120.0, 120.0, 130.0), -1)
    return img


def _shelf_pack(sizes: List[Tuple[int, int]], width: int) -> Tuple[List[Tuple[int, int]], int]:
    """Positions (x, y) of rectangles (w, h) packed in rows of ``width``; also total height."""
    x = y = row_h = 0
    out = []
    for w, h in sizes:
        if x + w > width:
            x, y, row_h = 0, y + row_h, 0
        out.append((x, y))
        x += w
        row_h = max(row_h, h)
    return out, y + row_h


def side_key(layout: Layout, wall: Wall, side: int,
             twins: Optional[Dict[int, int]] = None) -> Tuple[int, ...]:
    """
    Integers naming a wall side by its place in its space, the seed of its texture.

    A room side is (room, which room wall 0-3 (south, east, north, west),
    offset and length in cm, faces outside, is a lintel), with ``twins``
    mapping a look-alike room to its pair's first room, so that the sides of
    look-alike rooms in the same place get the same texture; a corridor side
    is (0, wall id, side).
    """
    space = wall.left if side == 0 else wall.right
    other = wall.right if side == 0 else wall.left
    if space == CORRIDOR or space == OUTSIDE:
        return (0, wall.index, side, 0, 0, 0)
    x0, y0, x1, y1 = layout.spaces[space].rects[0]
    (ax, ay), (bx, by) = wall.p0, wall.p1
    if abs(ay - by) < 1e-9:
        where, offset = (0 if abs(ay - y0) < abs(ay - y1) else 2), min(ax, bx) - x0
    else:
        where, offset = (3 if abs(ax - x0) < abs(ax - x1) else 1), min(ay, by) - y0
    room = (twins or {}).get(space, space)
    return (room, where, int(round(offset * 100)), int(round(wall.length_m * 100)),
            int(other == OUTSIDE), int(wall.door >= 0))


def lookalike_rooms(layout: Layout, seed: int, count: int) -> List[Tuple[int, int]]:
    """
    Up to ``count`` disjoint pairs of room ids that get the same textures.

    Rooms of the same size with the door on the same side pair first, then
    rooms of the same size, then of the same depth; drawn from the stream
    ``[seed, 41]``.
    """
    if count <= 0:
        return []
    rng = np.random.default_rng([seed, 41])
    rooms = [s for s in layout.spaces if s.kind == 'room']
    door_side = {d.room: d.outward[1] for d in layout.doors}

    def size(s):
        x0, y0, x1, y1 = s.rects[0]
        return (round(x1 - x0, 3), round(y1 - y0, 3))
    signatures = (lambda s: (size(s), door_side.get(s.index)), size, lambda s: size(s)[1])
    used: set = set()
    pairs: List[Tuple[int, int]] = []
    for signature in signatures:
        groups: Dict[object, List[int]] = {}
        for s in rooms:
            if s.index not in used:
                groups.setdefault(signature(s), []).append(s.index)
        for key in sorted(groups, key=repr):
            members = [int(m) for m in rng.permutation(groups[key])]
            while len(members) >= 2 and len(pairs) < count:
                a, b = sorted((members.pop(), members.pop()))
                pairs.append((a, b))
                used.update((a, b))
        if len(pairs) >= count:
            break
    return sorted(pairs)


def plain_sides(layout: Layout, seed: int, share: float,
                twins: Optional[Dict[int, int]] = None) -> set:
    """
    (wall id, side) of the sides painted plain: ``share`` of the visible wall length.

    Whole groups of sides with the same :func:`side_key` are taken in an order
    drawn from the stream ``[seed, 43]`` until their length reaches ``share``
    of the total.
    """
    if share <= 0:
        return set()
    groups: Dict[Tuple[int, ...], List[Tuple[int, int, float]]] = {}
    total = 0.0
    for wall in layout.walls:
        for side, space in ((0, wall.left), (1, wall.right)):
            if space == OUTSIDE:
                continue
            groups.setdefault(side_key(layout, wall, side, twins), []).append(
                (wall.index, side, wall.length_m))
            total += wall.length_m
    keys = sorted(groups)
    rng = np.random.default_rng([seed, 43])
    chosen: set = set()
    length = 0.0
    for k in rng.permutation(len(keys)):
        if length >= share * total - 1e-9:
            break
        for wall_id, side, wall_len in groups[keys[int(k)]]:
            chosen.add((wall_id, side))
            length += wall_len
    return chosen


def _furniture_faces(rng: np.random.Generator, box: Box,
                     h: int) -> Tuple[List[np.ndarray], np.ndarray]:
    """Outer textures of a box's four sides (full wall-height strips) and its top colour."""
    ppm = WALL_PPM
    top = h - int(round(box.height_m * ppm))
    base = _colour(rng, (0.1, 0.45), (0.3, 0.8))
    top_colour = np.clip(base * np.float32(1.12) + 6.0, 0, 255).astype(np.float32)
    sizes = [box.x1 - box.x0, box.y1 - box.y0, box.x1 - box.x0, box.y1 - box.y0]
    faces = []
    for k, length in enumerate(sizes):
        w = max(1, int(math.ceil(length * ppm)))
        img = np.empty((h, w, 3), np.float32)
        img[:] = base
        grain = _noise(rng, h, w, ((3, 4.0),)) + _noise(rng, h, max(w, 1), ((40, 5.0),))
        img += grain[..., None]
        front = k == 0 or length > 0.55  # narrow ends of the box stay plain
        if box.kind == 'shelf' and front:
            board = base * np.float32(0.8)
            y = top
            while y < h - 12:
                img[y:y + 3] = board
                gap = int(rng.uniform(0.3, 0.42) * ppm)
                x = 3
                while x < w - 3 and y + gap < h:
                    bw = int(rng.integers(2, 6))
                    bh = int(gap * rng.uniform(0.6, 0.95))
                    if rng.random() < 0.85:
                        img[y + gap - bh:y + gap, x:x + bw] = _colour(rng, (0.2, 0.9),
                                                                      (0.2, 0.9))
                    x += bw + int(rng.integers(0, 2))
                y += gap
            img[:, :3] = board
            img[:, w - 3:] = board
        elif front:
            doors = max(1, int(round(length / 0.45)))
            for d in range(1, doors):
                x = int(d * w / doors)
                img[top:, x - 1:x + 1] *= np.float32(0.55)
            handle_y = top + int(0.12 * ppm) if box.kind == 'cabinet' else h - int(1.0 * ppm)
            for d in range(doors):
                x = int((d + 0.5) * w / doors) + (6 if d % 2 else -8)
                cv2.rectangle(img, (x, handle_y), (x + 2, handle_y + 10), (45.0, 45.0, 50.0),
                              -1)
        img[h - int(0.06 * ppm):] = base * np.float32(0.45)  # plinth
        img[top:top + 2] = top_colour * np.float32(0.9)
        img[:top] = top_colour  # above the box: never seen from outside
        faces.append(img)
    return faces, top_colour


def build_world(layout: Layout, seed: int, options: Optional[SimOptions] = None) -> World:
    """
    Paint every texture of ``layout`` from ``seed`` and pack them into a :class:`World`.

    ``options`` (default :class:`SimOptions`: the original textures) adds
    plain walls, look-alike rooms and furniture boxes (extra segments after
    the layout's walls, in the order of :func:`furniture.place_furniture`).
    """
    options = options or SimOptions()
    rng = np.random.default_rng([seed, 7])
    painter = _WallPainter(layout, rng)
    pairs = lookalike_rooms(layout, seed, options.lookalike_pairs)
    twins = {b: a for a, b in pairs}
    for a, b in pairs:
        painter.paint[b] = painter.paint[a].copy()
    plain = plain_sides(layout, seed, options.plain_wall_share, twins)
    patches: List[np.ndarray] = []
    owners: List[Optional[Tuple[int, int]]] = []
    for wall in layout.walls:
        for side, space in ((0, wall.left), (1, wall.right)):
            if space == OUTSIDE:
                continue
            if pairs:  # each side its own stream, so look-alike sides paint alike
                painter.rng = np.random.default_rng(
                    [seed, 47, *side_key(layout, wall, side, twins)])
            img = painter.paint_side(wall, side, (wall.index, side) in plain)
            # Baked lighting: walls facing a fixed direction are a little brighter.
            d = np.subtract(wall.p1, wall.p0) / max(wall.length_m, 1e-9)
            normal = (-d[1], d[0]) if side == 0 else (d[1], -d[0])
            light = 0.86 + 0.12 * (0.5 + 0.5 * (0.6 * normal[0] + 0.8 * normal[1]))
            rows = np.arange(img.shape[0], dtype=np.float32)[:, None, None] / img.shape[0]
            corner = 1.0 - 0.12 * np.exp(-rows / 0.03) - 0.15 * np.exp(-(1 - rows) / 0.03)
            patches.append(img * light * corner)
            owners.append((wall.index, side))
    if pairs:
        painter.rng = rng
    floor = _plane_texture(layout, rng, ceiling=False, copies=pairs)
    ceiling = _plane_texture(layout, rng, ceiling=True, copies=pairs)
    boxes = place_furniture(layout, seed, options.furniture_per_room)
    segments = [(w.p0, w.p1, w.z0, w.z1) for w in layout.walls]
    if boxes:
        box_rng = np.random.default_rng([seed, 53])
        h = int(round(layout.spec.wall_height_m * WALL_PPM))
        for box in boxes:
            faces, top_colour = _furniture_faces(box_rng, box, h)
            for (p0, p1), face in zip(box.segments(), faces):
                index = len(segments)
                segments.append((p0, p1, 0.0, box.height_m))
                d = np.subtract(p1, p0) / max(math.dist(p0, p1), 1e-9)
                light = 0.86 + 0.12 * (0.5 + 0.5 * (0.6 * d[1] - 0.8 * d[0]))
                inner = np.empty_like(face)
                inner[:] = top_colour
                patches += [inner, face * np.float32(light)]
                owners += [(index, 0), (index, 1)]
            # The floor under the box shows through its open top: paint it the top colour.
            ppm = PLANE_PPM
            c0, c1 = int(round(box.x0 * ppm)), int(round(box.x1 * ppm))
            r0 = int(round((layout.depth_m - box.y1) * ppm))
            r1 = int(round((layout.depth_m - box.y0) * ppm))
            floor[r0:r1, c0:c1] = top_colour
    patches += [floor, ceiling]
    owners += [None, None]
    sizes = [(p.shape[1] + 2 * PAD, p.shape[0] + 2 * PAD) for p in patches]
    positions, total_h = _shelf_pack(sizes, ATLAS_WIDTH)
    step = 2 ** (MIP_LEVELS - 1)
    atlas_h = int(math.ceil(total_h / step) * step)
    atlas = np.zeros((atlas_h, ATLAS_WIDTH, 3), np.uint8)
    strip_origin = np.zeros((len(segments), 2, 2))
    floor_origin = ceiling_origin = (0.0, 0.0)
    for patch, owner, (x, y) in zip(patches, owners, positions):
        padded = cv2.copyMakeBorder(np.clip(patch, 0, 255).astype(np.uint8), PAD, PAD, PAD, PAD,
                                    cv2.BORDER_REPLICATE)
        atlas[y:y + padded.shape[0], x:x + padded.shape[1]] = padded
        origin = (x + PAD - 0.5, y + PAD - 0.5)  # texel centres at +0.5 from the corner
        if owner is None:
            if patch is floor:
                floor_origin = origin
            else:
                ceiling_origin = origin
        else:
            strip_origin[owner[0], owner[1]] = origin
    levels = [atlas]
    for _ in range(MIP_LEVELS - 1):
        prev = levels[-1]
        levels.append(cv2.resize(prev, (prev.shape[1] // 2, prev.shape[0] // 2),
                                 interpolation=cv2.INTER_AREA))
    return World(
        p0=np.array([s[0] for s in segments], np.float64),
        p1=np.array([s[1] for s in segments], np.float64),
        z0=np.array([s[2] for s in segments], np.float64),
        z1=np.array([s[3] for s in segments], np.float64),
        ceiling_m=layout.spec.wall_height_m,
        atlas_levels=levels,
        wall_ppm=WALL_PPM,
        strip_origin=strip_origin,
        plane_ppm=PLANE_PPM,
        floor_origin=floor_origin,
        ceiling_origin=ceiling_origin,
        depth_m=layout.depth_m,
    )
