"""Camera imperfections for query photos: exposure gain, white balance, blur and noise."""

from typing import Optional, Sequence

import cv2
import numpy as np


def degrade(image: np.ndarray, rng: np.random.Generator, gain: float = 1.0,
            noise_sigma: float = 0.0, blur_sigma: float = 0.0,
            channel_gain: Optional[Sequence[float]] = None) -> np.ndarray:
    """
    Apply Gaussian blur (sigma px), exposure ``gain``, white balance, Gaussian noise.

    ``channel_gain``: (B, G, R) factors after the exposure gain (None = 1);
    ``noise_sigma`` in grey levels.
    """
    out = image.astype(np.float32)
    if blur_sigma > 0:
        out = cv2.GaussianBlur(out, (0, 0), blur_sigma)
    out *= gain
    if channel_gain is not None:
        out *= np.asarray(channel_gain, np.float32)
    if noise_sigma > 0:
        out += rng.normal(0.0, noise_sigma, out.shape).astype(np.float32)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)
