"""The three model roles (local features, matching, global description) and their data."""

import copy
from dataclasses import dataclass
import hashlib
import logging
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

LOG = logging.getLogger(__name__)


class ModelError(RuntimeError):
    """A model cannot be built or run: missing weights, bad option, bad input."""


@dataclass
class Features:
    """
    Local features of one image.

    keypoints: (N, 2) float32 pixel (x, y); descriptors: (N, D) float32;
    scores: (N,) float32 detection scores; image_size: (width, height) in pixels.
    """

    keypoints: np.ndarray
    descriptors: np.ndarray
    scores: np.ndarray
    image_size: Tuple[int, int]

    def __post_init__(self) -> None:
        self.keypoints = np.ascontiguousarray(self.keypoints, dtype=np.float32).reshape(-1, 2)
        n = len(self.keypoints)
        desc = np.ascontiguousarray(self.descriptors, dtype=np.float32)
        # (0, D) stays (0, D); an empty array of unknown width becomes (0, 0)
        dim = desc.shape[-1] if desc.ndim == 2 else (desc.size // n if n else 0)
        self.descriptors = desc.reshape(n, dim)
        self.scores = np.ascontiguousarray(self.scores, dtype=np.float32).reshape(n)
        self.image_size = (int(self.image_size[0]), int(self.image_size[1]))

    def __len__(self) -> int:
        return len(self.keypoints)


@dataclass
class Matches:
    """
    Correspondences between two feature sets.

    indices: (M, 2) int64, column 0 into the first Features, column 1 into the
    second; scores: (M,) float32, higher is more confident.
    """

    indices: np.ndarray
    scores: np.ndarray

    def __post_init__(self) -> None:
        self.indices = np.ascontiguousarray(self.indices, dtype=np.int64).reshape(-1, 2)
        n = len(self.indices)
        self.scores = np.ascontiguousarray(self.scores, dtype=np.float32).reshape(n)

    def __len__(self) -> int:
        return len(self.indices)


def sha256_of_file(path: Path) -> str:
    """Return the hex SHA-256 of a file."""
    digest = hashlib.sha256()
    with open(path, 'rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            digest.update(block)
    return digest.hexdigest()


class BaseModel:
    """
    A model selected by name, configured by ``default_conf`` merged with the user's conf.

    Unknown options are an error (a typo must not silently fall back to a
    default). Weight-backed models set ``self.weights_path``; their
    ``weights_sha256`` is computed on first use.
    """

    name = ''
    runtime_label = 'torch'  # what runs it when conf has no 'runtime' (for benchmarks)
    default_conf: Dict[str, Any] = {}

    def __init__(self, conf: Optional[Dict[str, Any]] = None) -> None:
        conf = dict(conf or {})
        unknown = sorted(set(conf) - set(self.default_conf))
        if unknown:
            raise ModelError(f'model {self.name!r}: unknown option(s) {", ".join(unknown)} '
                             f'(known: {", ".join(sorted(self.default_conf))})')
        self.conf = {**copy.deepcopy(self.default_conf), **conf}
        self.weights_path: Optional[Path] = None
        self._sha256: Optional[str] = None
        self._init()

    def _init(self) -> None:
        """Build the model from ``self.conf`` (subclasses)."""

    @property
    def weights_sha256(self) -> Optional[str]:
        """SHA-256 of the weight file, or None for a model without weights."""
        if self.weights_path is None:
            return None
        if self._sha256 is None:
            self._sha256 = sha256_of_file(self.weights_path)
        return self._sha256

    def describe_model(self) -> Dict[str, Any]:
        """Return name, conf and weights checksum, JSON-ready (for manifests)."""
        return {'name': self.name, 'conf': _jsonable(self.conf),
                'weights': str(self.weights_path) if self.weights_path else None,
                'weights_sha256': self.weights_sha256}


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)


def check_image(image: np.ndarray) -> np.ndarray:
    """Validate an HxW uint8 gray or HxWx3 uint8 BGR image; return it unchanged."""
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or not (
            image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)):
        desc = (f'{image.dtype} array of shape {image.shape}' if isinstance(image, np.ndarray)
                else type(image).__name__)
        raise ModelError(f'image must be an HxW uint8 gray or HxWx3 uint8 BGR array, got {desc}')
    if min(image.shape[:2]) < 16:
        raise ModelError(f'image too small: {image.shape[1]}x{image.shape[0]} pixels')
    return image


def to_gray(image: np.ndarray) -> np.ndarray:
    """Return an HxW uint8 gray image from a gray or BGR one."""
    image = check_image(image)
    if image.ndim == 2:
        return image
    import cv2
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


def to_rgb(image: np.ndarray) -> np.ndarray:
    """Return an HxWx3 uint8 RGB image from a gray or BGR one."""
    image = check_image(image)
    if image.ndim == 2:
        return np.repeat(image[:, :, None], 3, axis=2)
    return np.ascontiguousarray(image[:, :, ::-1])


def image_size(image: np.ndarray) -> Tuple[int, int]:
    """Return (width, height) of an image array."""
    return int(image.shape[1]), int(image.shape[0])


class Extractor(BaseModel):
    """Local feature extractor: image -> Features."""

    def extract(self, image: np.ndarray) -> Features:
        """Detect and describe local features of one image."""
        return self.extract_batch([image])[0]

    def extract_batch(self, images: Sequence[np.ndarray]) -> List[Features]:
        """Extract features of several images (batched where the model allows)."""
        return [self.extract(im) for im in images]


class Matcher(BaseModel):
    """Matcher: two feature sets -> Matches; ``features``: the extractor it needs (None: any)."""

    features: Optional[str] = None

    def match(self, features0: Features, features1: Features) -> Matches:
        """Match two feature sets."""
        raise NotImplementedError

    def match_batch(self, pairs: Sequence[Tuple[Features, Features]]) -> List[Matches]:
        """Match several pairs."""
        return [self.match(f0, f1) for f0, f1 in pairs]


class GlobalDescriptor(BaseModel):
    """Global descriptor: image -> (D,) float32 L2-normalised vector."""

    requires_fit = False

    def fit(self, descriptors: Sequence[np.ndarray]) -> None:
        """Fit per-map parameters from local descriptors of the map's images."""
        if self.requires_fit:
            raise NotImplementedError

    def state_dict(self) -> Dict[str, np.ndarray]:
        """Return the fitted per-map state as named arrays (for NPZ)."""
        return {}

    def load_state_dict(self, state: Dict[str, np.ndarray]) -> None:
        """Load a state returned by ``state_dict``."""

    @property
    def dim(self) -> int:
        """Length of the output vector."""
        raise NotImplementedError

    def describe(self, image: np.ndarray, features: Optional[Features] = None) -> np.ndarray:
        """Return the global descriptor of one image."""
        return self.describe_batch([image], None if features is None else [features])[0]

    def describe_batch(self, images: Sequence[np.ndarray],
                       features: Optional[Sequence[Optional[Features]]] = None) -> np.ndarray:
        """Return an (N, D) float32 array of global descriptors."""
        feats = list(features) if features is not None else [None] * len(images)
        return np.stack([self.describe(im, f) for im, f in zip(images, feats)])


def l2_normalize(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Return x / ||x|| along axis (zero vectors stay zero), float32."""
    x = np.asarray(x, dtype=np.float32)
    norm = np.linalg.norm(x, axis=axis, keepdims=True)
    return x / np.maximum(norm, 1e-12)
