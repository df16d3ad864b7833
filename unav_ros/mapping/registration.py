"""
Floor-plan registration (UNav Eq. 1) from point pairs, with per-pair residuals.

Correspondence CSV, one pair per row, either a 3D map point or the camera centre of
a mapping frame against a floor-plan pixel::

    x,y,z,x_px,y_px              (a 3D point of the map frame)
    frame,x_px,y_px              (the centre of that frame's camera)

A transform file is JSON ``{"T": [[a, b, c], [d, e, f]]}``.
"""

import csv
from dataclasses import dataclass
import json
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from unav_ros.geometry import fit_floorplan_transform, transform_residuals_px


class RegistrationError(ValueError):
    """Correspondences or a transform file cannot be used; the message says why."""


@dataclass
class Registration:
    """Eq. 1's T and how well it fits its pairs."""

    T: np.ndarray
    labels: List[str]
    residuals_px: np.ndarray
    residuals_m: Optional[np.ndarray]

    def to_json(self) -> Dict:
        """Return a JSON-ready summary (stored in the map manifest's info)."""
        return {'pairs': self.labels, 'residuals_px': self.residuals_px.round(3).tolist(),
                'residuals_m': None if self.residuals_m is None
                else self.residuals_m.round(4).tolist(),
                'rmse_px': float(np.sqrt(np.mean(self.residuals_px ** 2)))
                if len(self.residuals_px) else None}


def read_correspondences(path: Path, frame_centres: Dict[str, np.ndarray]):
    """
    Return ``(points_3d (N, 3), pixels (N, 2), labels)`` from a correspondence CSV.

    A row naming a frame without a centre is an error.
    """
    try:
        rows = list(csv.DictReader(Path(path).read_text(encoding='utf-8').splitlines()))
    except FileNotFoundError:
        raise RegistrationError(f'{path}: missing') from None
    points, pixels, labels = [], [], []
    for lineno, row in enumerate(rows, 2):
        try:
            pixel = [float(row['x_px']), float(row['y_px'])]
            if row.get('frame'):
                if row['frame'] not in frame_centres:
                    raise RegistrationError(f'{path}:{lineno}: frame {row["frame"]!r} is not '
                                            f'a registered mapping frame')
                points.append(frame_centres[row['frame']])
                labels.append(row['frame'])
            else:
                points.append([float(row['x']), float(row['y']), float(row['z'])])
                labels.append(f'point {lineno - 1}')
            pixels.append(pixel)
        except RegistrationError:
            raise
        except (KeyError, TypeError, ValueError):
            raise RegistrationError(f'{path}:{lineno}: expected columns x,y,z,x_px,y_px or '
                                    f'frame,x_px,y_px with numbers, got {row}') from None
    return np.array(points, np.float64).reshape(-1, 3), np.array(pixels).reshape(-1, 2), labels


def read_transform(path: Path) -> np.ndarray:
    """Return T (2x3) from a JSON transform file."""
    try:
        T = np.asarray(json.loads(Path(path).read_text(encoding='utf-8'))['T'], np.float64)
    except FileNotFoundError:
        raise RegistrationError(f'{path}: missing') from None
    except (KeyError, TypeError, ValueError) as exc:
        raise RegistrationError(f'{path}: expected {{"T": [[a, b, c], [d, e, f]]}} ({exc})') \
            from None
    if T.shape != (2, 3) or not np.all(np.isfinite(T)):
        raise RegistrationError(f'{path}: T must be a finite 2x3 matrix, got shape {T.shape}')
    return T


def register(points_3d: np.ndarray, pixels: np.ndarray, labels: List[str],
             meters_per_pixel: Optional[float]) -> Registration:
    """Fit T by Eq. 1 and report each pair's residual in pixels and metres."""
    try:
        T = fit_floorplan_transform(points_3d, pixels)
    except ValueError as exc:
        raise RegistrationError(f'floor-plan registration: {exc}') from None
    res = transform_residuals_px(T, points_3d, pixels)
    return Registration(T, list(labels), res,
                        None if meters_per_pixel is None else res * meters_per_pixel)
