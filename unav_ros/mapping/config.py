"""Options of the mapping pipeline, with the paper's defaults."""

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Dict, Optional, Tuple


@dataclass
class MapConfig:
    """
    Everything ``build_map`` needs; paths may be str or Path.

    Inputs: ``frames`` (a folder of equirectangular images or a video), or with
    ``photos`` (a CSV of camera-to-world poses and intrinsics, see
    :mod:`unav_ros.mapping.poses`) a folder of perspective photos, used unsliced.
    Poses: ``poses`` (TUM trajectory or a floor-plan CSV) or ``sfm``. Registration:
    ``correspondences`` (CSV, >= 3 pairs), ``transform`` (JSON ``{"T": 2x3}``) or
    implied by a floor-plan pose CSV.
    """

    out: Path
    frames: Optional[Path] = None
    photos: Optional[Path] = None
    floorplan: Optional[Path] = None
    meters_per_pixel: Optional[float] = None
    poses: Optional[Path] = None
    sfm: bool = False
    correspondences: Optional[Path] = None
    transform: Optional[Path] = None
    boundary_edits: Optional[Path] = None
    destinations: Optional[Path] = None
    site: str = ''
    floor: str = ''
    # slicing and view selection (paper: theta 20 deg, FOV 75 deg, 640x360, >= 100 ORB)
    frame_step: int = 1
    alpha: int = 1
    beta: int = 1
    theta_deg: float = 20.0
    fov_deg: float = 75.0
    size: Tuple[int, int] = (640, 360)
    min_orb_keypoints: int = 100
    # models (names from unav_ros.models). The matcher links keypoints into landmarks; the
    # learned LighterGlue gives 40 % more landmarks than mutual NN on the synthetic building,
    # and 6 % instead of 20 % of them more than 0.3 m off any surface.
    extractor: str = 'xfeat'
    extractor_conf: Dict[str, Any] = field(default_factory=dict)
    matcher: str = 'lighterglue'
    matcher_conf: Dict[str, Any] = field(default_factory=dict)
    global_model: str = 'vlad'
    global_conf: Dict[str, Any] = field(default_factory=dict)
    # matching and triangulation
    pair_neighbours: int = 6
    pair_max_angle_deg: float = 60.0
    epipolar_px: float = 3.0
    max_reprojection_px: float = 3.0
    min_triangulation_angle_deg: float = 2.0
    # keypoints no triangulation covers get the point where their ray meets a wall of the
    # floor plan, where the view's triangulated landmarks nearby lie on the walls too
    # (unav_ros.mapping.plan_landmarks; needs the floor plan and T)
    plan_landmarks: bool = True
    # ... and the floor's point below the camera (and the ceiling's, when its height is
    # given): camera_height_m, the mapping camera's height over the floor (0: fitted
    # from the triangulated landmarks, none when they show no floor); ceiling_height_m
    # over the floor (0: no ceiling plane, it is never fitted)
    camera_height_m: float = 0.0
    ceiling_height_m: float = 0.0
    # boundaries and graph
    wall_threshold: Optional[int] = None
    min_wall_px: int = 8
    clearance_m: float = 0.25
    max_edge_m: Optional[float] = 12.0
    seed: int = 0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in (Path, Optional[Path]) and value is not None:
                setattr(self, f.name, Path(value))
        self.size = (int(self.size[0]), int(self.size[1]))
        for name in ('frame_step', 'alpha', 'beta'):
            if int(getattr(self, name)) < 1:
                raise ValueError(f'{name} must be >= 1, got {getattr(self, name)}')
        if not 0.0 < self.theta_deg <= 360.0:
            raise ValueError(f'theta_deg must be in (0, 360], got {self.theta_deg}')
        for name in ('camera_height_m', 'ceiling_height_m'):
            if not float(getattr(self, name)) >= 0.0:
                raise ValueError(f'{name} must be >= 0 (0: unknown), got {getattr(self, name)}')
        if self.ceiling_height_m and self.camera_height_m \
                and self.ceiling_height_m <= self.camera_height_m:
            raise ValueError(f'ceiling_height_m ({self.ceiling_height_m}) must be above the '
                             f'camera ({self.camera_height_m} m)')
        if self.meters_per_pixel is not None and not self.meters_per_pixel > 0:
            raise ValueError(f'meters_per_pixel must be > 0, got {self.meters_per_pixel}')

    def to_json(self) -> Dict[str, Any]:
        """Return the options as JSON-ready values (stored in the map's manifest)."""
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(self).items()}
