"""Options of the mapping pipeline, with the paper's defaults."""

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

PAIRINGS = ('covisible', 'parallel')
PAIR_MATCHINGS = ('guided', 'matcher')


@dataclass
class MapConfig:
    """
    Everything ``build_map`` needs; paths may be str or Path.

    Inputs: ``frames`` (a folder of equirectangular images or a video), or with
    ``photos`` (a CSV of camera-to-world poses and intrinsics, see
    :mod:`unav_ros.mapping.poses`) a folder of perspective photos, used unsliced.
    Poses: ``poses`` (TUM trajectory or a floor-plan CSV). Registration:
    ``correspondences`` (CSV, >= 3 pairs), ``transform`` (JSON ``{"T": 2x3}``) or
    implied by a floor-plan pose CSV.
    """

    out: Path
    frames: Optional[Path] = None
    photos: Optional[Path] = None
    floorplan: Optional[Path] = None
    meters_per_pixel: Optional[float] = None
    poses: Optional[Path] = None
    correspondences: Optional[Path] = None
    transform: Optional[Path] = None
    boundary_edits: Optional[Path] = None
    destinations: Optional[Path] = None
    site: str = ''
    floor: str = ''
    # slicing and view selection (paper: theta 20 deg, FOV 75 deg, 640x360, >= 100 ORB; here a
    # view every 30 degrees, the spacing of the synthetic building's accuracy map since
    # before presets: 2/3 of the views of theta 20; theta 20 itself was not compared)
    frame_step: int = 1
    alpha: int = 1
    beta: int = 1
    theta_deg: float = 30.0
    fov_deg: float = 75.0
    size: Tuple[int, int] = (640, 360)
    min_orb_keypoints: int = 100
    # models (names from unav_ros.models). The matcher is stored in the map for the
    # localizer's cascade and links the landmarks with pair_matching 'matcher' (preset
    # accurate): over co-visible pairs LighterGlue gives 50 % more triangulated landmarks
    # than guided matching on the small synthetic building, 5 % instead of 11 % of them
    # more than 0.3 m off any surface, for 8x the matching time.
    extractor: str = 'xfeat'
    extractor_conf: Dict[str, Any] = field(default_factory=dict)
    matcher: str = 'lighterglue'
    matcher_conf: Dict[str, Any] = field(default_factory=dict)
    global_model: str = 'vlad'
    global_conf: Dict[str, Any] = field(default_factory=dict)
    # pairs to match (unav_ros.mapping.covisibility): 'covisible', every view with its
    # pair_neighbours best partners of other frames by the share of what both see of the
    # floor plan's walls (at least pair_min_covisibility; needs the floor plan and T,
    # without them at assumed depths); 'parallel', every view with the most parallel view
    # (within pair_max_angle_deg) of each of its pair_neighbours nearest frames
    pairing: str = 'covisible'
    pair_neighbours: int = 6
    pair_min_covisibility: float = 0.2
    pair_max_angle_deg: float = 60.0
    # how a pair is matched: 'guided', mutual nearest descriptors among the keypoints
    # within epipolar_px of the epipolar line of the known poses (with Lowe's ratio
    # guided_ratio inside that band); 'matcher', the configured matcher (e.g.
    # LighterGlue), its matches then kept within epipolar_px (preset accurate)
    pair_matching: str = 'guided'
    guided_ratio: float = 0.9
    # processes for guided matching (0: one per available CPU; a learned matcher runs in
    # the build's process on its runtime's threads)
    workers: int = 0
    # the models' device (e.g. 'cuda') and the extractor's runtime ('onnxruntime'), for the
    # models that take them, unless their conf names them ('': each model's default)
    device: str = ''
    runtime: str = ''
    # triangulation
    epipolar_px: float = 3.0
    max_reprojection_px: float = 3.0
    min_triangulation_angle_deg: float = 2.0
    # drop the triangulated landmarks that one of their views sees through a wall of the
    # floor plan, more than occlusion_margin_m before the point (wrong matches;
    # unav_ros.mapping.occluded; needs the floor plan and T)
    drop_occluded: bool = True
    occlusion_margin_m: float = 0.3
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
    # the work cache (unav_ros.mapping.build_cache): features per frame, global descriptors,
    # matches per pair, in cache_dir (None: "<out>.cache" beside the map); cache False:
    # nothing read or kept
    cache: bool = True
    cache_dir: Optional[Path] = None

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in (Path, Optional[Path]) and value is not None:
                setattr(self, f.name, Path(value))
        self.size = (int(self.size[0]), int(self.size[1]))
        for name in ('frame_step', 'alpha', 'beta'):
            if int(getattr(self, name)) < 1:
                raise ValueError(f'{name} must be >= 1, got {getattr(self, name)}')
        if self.pairing not in PAIRINGS:
            raise ValueError(f'pairing must be one of {", ".join(PAIRINGS)}, '
                             f'got {self.pairing!r}')
        if self.pair_matching not in PAIR_MATCHINGS:
            raise ValueError(f'pair_matching must be one of {", ".join(PAIR_MATCHINGS)}, '
                             f'got {self.pair_matching!r}')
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
