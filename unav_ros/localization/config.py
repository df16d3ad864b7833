"""
Options of the localizer, with the paper's defaults.

Every field is a plain ``int``, ``float``, ``bool``, ``str`` or ``dict`` so that a
ROS node can declare one parameter per field (``dataclasses.fields``) and build the
config with :meth:`LocalizerConfig.from_dict`.
"""

from dataclasses import asdict, dataclass, field, fields
from typing import Any, Dict, Mapping

from unav_ros.localization.focal import check_focal_ratio

RETRIEVAL_METHODS = ('exact', 'ivf')
VERIFICATION_METHODS = ('fundamental', 'homography', 'none')
POSITION_RULES = ('auto', 'pnp', 'weighted')
PNP_CANDIDATES = ('accepted', 'matched')


class ConfigError(ValueError):
    """A localizer option has an invalid value."""


@dataclass
class LocalizerConfig:
    """
    Localizer options; names follow the issue and the paper.

    Retrieval: the ``top_k`` nearest reference views by global descriptor; ``ivf``
    searches ``ivf_probe`` of ``ivf_lists`` k-means cells (0: about sqrt(N)) instead of
    every view, for maps past ~100k views.

    Location (paper): views with more than ``min_matches`` verified matches are averaged
    with weights m_j / sum(m); else the best one if it has more than
    ``fallback_matches``; else K grows by ``k_step`` up to ``k_max``. Matching:
    ``matcher`` ('' = the matcher that built the map's landmarks) with ``matcher_conf``;
    the mutual-NN matcher gets Lowe's ratio test ``mnn_ratio_threshold`` unless its conf
    sets one (0: off), so that m_j counts real matches as the paper's thresholds assume.
    Matcher cascade (:mod:`unav_ros.localization.cascade`): when the best verified m_j
    of a photo's candidates is below ``cascade_min_matches``, the learned
    ``cascade_matcher`` ('' = the matcher that built the map's landmarks, e.g.
    LighterGlue; the cascade is off when that is ``matcher`` itself) with
    ``cascade_matcher_conf`` also matches its best-ranked candidates, at most
    ``cascade_k`` calls per photo (0: off, the cheap matcher alone, as before issue 22);
    a candidate keeps the matcher with more verified matches. Hard synthetic building
    (seed 0, ``unav bench hard``): 3 calls below 75 matches localize 29 of 30 photos
    instead of 24 at 1.6 s instead of 0.8 s median (LighterGlue on every candidate: 30,
    8.3 s); on the original building it never runs (every photo has > 75).

    Pose: PnP with unknown focal length on the pooled 2D-3D matches of the
    ``pnp_candidates``: 'accepted' (those the location rule used) or 'matched' (every
    candidate with more than ``fallback_matches``). A focal length whose horizontal field
    of view falls outside [``min_fov_deg``, ``max_fov_deg``] is replaced by the one of
    ``initial_fov_deg`` and the pose estimated again with it fixed. LO-RANSAC runs
    ``pnp_ransac_runs`` times (seeds from ``ransac_seed``) and the pose with most inliers
    wins: one run's free focal length is often a worse hypothesis than another run finds
    (synthetic building, seed 0: 26 -> 28 of 30 queries within 1 m together with the weak
    poses below). A pose needs ``pnp_min_inliers``; when even the last K of the
    escalation gives none, the pose with most inliers (at least ``pnp_weak_min_inliers``)
    seen along the way is used if it lies inside the weighted average's 95 % region
    (chi-square on its floor covariance), else the weighted average is published. With
    ``refine_local_map`` (off by default: it changed nothing on the synthetic accuracy map
    and made the ORB test map's walk worse, median 0.75 -> 1.07 m) the first pose is
    refined against the local map
    (:mod:`unav_ros.localization.local_map`): the landmarks it sees within
    ``refine_max_distance_m`` and ``refine_max_view_angle_deg`` are projected, matched
    to the query keypoints within ``refine_radius_px`` and then
    ``refine_final_radius_px`` (ratio test ``refine_ratio``), and PnP runs again at
    ``refine_max_error_px``; the first pose then needs ``pnp_seed_min_inliers`` inliers,
    the refined one ``pnp_min_inliers``. With ``pnp_escalation``, a query whose
    candidates give no pose has K grown by ``k_step`` (up to ``k_max``) and the rule and
    PnP applied again (the paper grows K only when no candidate has enough matches).
    A pose with fewer than ``pnp_sure_inliers`` inliers (0: off) is thin: K grows the
    same way, and the pose of the larger K replaces it only with more inliers.
    With ``triangulate_matches``, query keypoints without a landmark that match two
    candidates (each with at least ``triangulation_min_matches`` verified matches) seen
    from different places get a 3D point from the two views' known poses
    (:mod:`unav_ros.localization.query_tracks`; rays at least
    ``triangulation_min_angle_deg`` apart, reprojection within
    ``triangulation_max_error_px``), pooled with the landmark matches for PnP.

    Published position: ``position_rule`` 'auto' (default) publishes the PnP position
    when PnP succeeded and lies within ``pnp_max_disagreement_m`` of the paper's
    weighted average, else the weighted average; 'pnp' publishes PnP whenever it
    succeeded; 'weighted' always the weighted average.

    Input: images larger than ``max_image_side`` pixels (0: the map's reference view
    size) are resized. ``num_threads`` (torch intra-op threads of the extractor, 0: the
    models' default) is 1 because two threads on two busy cores spin: on this shared
    2-core machine a query took 136 ms median with one thread and 2.6 s with two.

    Repeatability: ``ransac_seed`` seeds pycolmap's LO-RANSAC and orders the matches
    given to OpenCV's verification (0: their natural order), so one image, map and seed
    always give the same result; other seeds show the spread a different RANSAC draw
    causes (``unav bench synthetic``).

    Evolution (off by default): a localization with at least ``evolution_min_inliers``
    PnP inliers, ``evolution_max_disagreement_m`` agreement and no reference view within
    ``evolution_min_spacing_m`` / ``evolution_min_heading_deg`` joins the map, up to
    ``evolution_max_views`` added views.

    Focal length (:mod:`unav_ros.localization.focal`): ``known_focal`` (focal length /
    image width; 0: unknown, the default) makes PnP calibrated (P3P with the focal
    fixed, no field-of-view fallback). With ``focal_learn_fixes`` N > 0 (0: off, the
    default; a single camera, e.g. the backpack node, should turn it on) the localizer
    learns it: after N confident fixes (PnP published, at least ``pnp_min_inliers``
    inliers, focal estimated) their median becomes the known focal length; it is reset
    after ``focal_reset_failures`` matched frames in a row without a calibrated pose
    (0: never), or when the median of the free-focal checks run every
    ``focal_check_every`` frames (0: none) differs by more than
    ``focal_max_disagreement`` (a fraction).

    Prior (``Localizer.localize(image, prior)``): retrieval candidates are the views
    within ``prior_sigmas`` sigma + ``prior_margin_m`` of the predicted position and
    within ``prior_max_yaw_deg`` + ``prior_sigmas`` sigma of its heading, ranked by
    descriptor distance; ``prior_top_k`` of them are matched first, growing by
    ``prior_top_k`` up to ``prior_k_max``. When they give no pose with
    ``pnp_min_inliers`` inliers, the unguided search runs in the same call. A guided
    pose on fewer than ``prior_min_views`` accepted candidates is checked by the
    unguided search too; its PnP pose wins only with more inliers.

    Pose support (:mod:`unav_ros.localization.pose_support`): a PnP pose is checked
    against every matched candidate's verified matches (Sampson distance within
    ``pose_support_px`` under the fundamental matrix the two known poses give). A
    candidate supports it when ``pose_support_share`` of its matches agree; when the
    supporting candidates hold less than that share of the accepted candidates'
    matches, the next ``k_step`` candidates are matched (up to ``k_max``), a pose is
    estimated from each candidate with more than ``min_matches`` alone, the pose that
    most matches agree with wins, and PnP runs again on the candidates that support it
    (0: off, the pooled pose as before).
    """

    top_k: int = 10
    min_matches: int = 75
    fallback_matches: int = 30
    k_step: int = 10
    k_max: int = 30
    retrieval: str = 'exact'
    ivf_lists: int = 0
    ivf_probe: int = 8
    matcher: str = 'mnn'
    matcher_conf: Dict[str, Any] = field(default_factory=dict)
    mnn_ratio_threshold: float = 0.9
    cascade_k: int = 3
    cascade_min_matches: int = 75
    cascade_matcher: str = ''
    cascade_matcher_conf: Dict[str, Any] = field(default_factory=dict)
    extractor_conf: Dict[str, Any] = field(default_factory=dict)
    num_threads: int = 1
    global_conf: Dict[str, Any] = field(default_factory=dict)
    verification: str = 'fundamental'
    verification_px: float = 3.0
    verification_confidence: float = 0.999
    ransac_seed: int = 0
    pnp_max_error_px: float = 8.0
    pnp_min_inliers: int = 30
    pnp_weak_min_inliers: int = 15
    pnp_ransac_runs: int = 3
    pnp_max_disagreement_m: float = 5.0
    pnp_candidates: str = 'matched'
    position_rule: str = 'auto'
    pnp_escalation: bool = True
    pnp_sure_inliers: int = 150
    triangulate_matches: bool = True
    triangulation_min_matches: int = 15
    triangulation_min_angle_deg: float = 2.0
    triangulation_max_error_px: float = 3.0
    refine_local_map: bool = False
    pnp_seed_min_inliers: int = 12
    refine_radius_px: float = 16.0
    refine_final_radius_px: float = 6.0
    refine_max_distance_m: float = 15.0
    refine_max_view_angle_deg: float = 60.0
    refine_ratio: float = 0.9
    refine_max_error_px: float = 4.0
    initial_fov_deg: float = 65.0
    min_fov_deg: float = 30.0
    max_fov_deg: float = 130.0
    max_image_side: int = 0
    min_image_side: int = 32
    min_mean_intensity: float = 12.0
    max_mean_intensity: float = 243.0
    min_contrast: float = 4.0
    evolution: bool = False
    evolution_min_inliers: int = 150
    evolution_max_disagreement_m: float = 0.5
    evolution_min_spacing_m: float = 0.5
    evolution_min_heading_deg: float = 30.0
    evolution_max_views: int = 500
    known_focal: float = 0.0
    focal_learn_fixes: int = 0
    focal_reset_failures: int = 5
    focal_check_every: int = 10
    focal_max_disagreement: float = 0.15
    prior_top_k: int = 4
    prior_k_max: int = 8
    prior_sigmas: float = 3.0
    prior_margin_m: float = 2.0
    prior_max_yaw_deg: float = 60.0
    prior_min_views: int = 2
    pose_support_share: float = 0.5
    pose_support_px: float = 4.0

    def __post_init__(self) -> None:
        """Check every option; raise ConfigError naming the first bad one."""
        for name in ('top_k', 'k_step', 'k_max', 'ivf_probe', 'pnp_min_inliers',
                     'pnp_seed_min_inliers', 'pnp_weak_min_inliers', 'pnp_ransac_runs',
                     'min_image_side', 'prior_top_k', 'prior_min_views'):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f'{name} must be >= 1, got {getattr(self, name)}')
        for name in ('min_matches', 'fallback_matches', 'ivf_lists', 'max_image_side',
                     'num_threads', 'ransac_seed', 'evolution_min_inliers', 'evolution_max_views',
                     'triangulation_min_matches', 'focal_learn_fixes', 'focal_reset_failures',
                     'focal_check_every', 'cascade_k', 'cascade_min_matches',
                     'pnp_sure_inliers'):
            if int(getattr(self, name)) < 0:
                raise ConfigError(f'{name} must be >= 0, got {getattr(self, name)}')
        if self.k_max < self.top_k:
            raise ConfigError(f'k_max ({self.k_max}) must be >= top_k ({self.top_k})')
        if self.pnp_weak_min_inliers > self.pnp_min_inliers:
            raise ConfigError(f'pnp_weak_min_inliers ({self.pnp_weak_min_inliers}) must be <= '
                              f'pnp_min_inliers ({self.pnp_min_inliers})')
        if self.prior_k_max < self.prior_top_k:
            raise ConfigError(f'prior_k_max ({self.prior_k_max}) must be >= prior_top_k '
                              f'({self.prior_top_k})')
        if self.known_focal:
            try:
                check_focal_ratio(self.known_focal, 'known_focal')
            except ValueError as exc:
                raise ConfigError(f'{exc} (0: unknown)') from None
        if not 0.0 <= self.pose_support_share <= 1.0:
            raise ConfigError(f'pose_support_share must be in [0, 1], got '
                              f'{self.pose_support_share}')
        for name in ('prior_sigmas', 'prior_margin_m', 'prior_max_yaw_deg'):
            if not float(getattr(self, name)) >= 0:
                raise ConfigError(f'{name} must be >= 0, got {getattr(self, name)}')
        if self.fallback_matches > self.min_matches:
            raise ConfigError(f'fallback_matches ({self.fallback_matches}) must be <= '
                              f'min_matches ({self.min_matches})')
        _one_of('retrieval', self.retrieval, RETRIEVAL_METHODS)
        _one_of('verification', self.verification, VERIFICATION_METHODS)
        _one_of('position_rule', self.position_rule, POSITION_RULES)
        _one_of('pnp_candidates', self.pnp_candidates, PNP_CANDIDATES)
        for name in ('verification_px', 'pnp_max_error_px', 'pnp_max_disagreement_m',
                     'refine_radius_px', 'refine_final_radius_px', 'refine_max_distance_m',
                     'refine_max_view_angle_deg', 'refine_max_error_px',
                     'triangulation_min_angle_deg', 'triangulation_max_error_px',
                     'focal_max_disagreement', 'pose_support_px'):
            if not float(getattr(self, name)) > 0:
                raise ConfigError(f'{name} must be > 0, got {getattr(self, name)}')
        if not 0.0 < self.verification_confidence < 1.0:
            raise ConfigError(f'verification_confidence must be in (0, 1), got '
                              f'{self.verification_confidence}')
        if not 0.0 < self.refine_ratio <= 1.0:
            raise ConfigError(f'refine_ratio must be in (0, 1], got {self.refine_ratio}')
        if not 0.0 <= self.mnn_ratio_threshold <= 1.0:
            raise ConfigError(f'mnn_ratio_threshold must be in [0, 1], got '
                              f'{self.mnn_ratio_threshold}')
        if not 10.0 <= self.min_fov_deg <= self.initial_fov_deg <= self.max_fov_deg <= 170.0:
            raise ConfigError(f'need 10 <= min_fov_deg <= initial_fov_deg <= max_fov_deg <= '
                              f'170, got {self.min_fov_deg}, {self.initial_fov_deg}, '
                              f'{self.max_fov_deg}')
        if self.max_image_side and self.max_image_side < self.min_image_side:
            raise ConfigError(f'max_image_side ({self.max_image_side}) must be 0 or >= '
                              f'min_image_side ({self.min_image_side})')
        for name in ('matcher_conf', 'extractor_conf', 'global_conf', 'cascade_matcher_conf'):
            if not isinstance(getattr(self, name), dict):
                raise ConfigError(f'{name} must be a dict, got {type(getattr(self, name))}')

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> 'LocalizerConfig':
        """Build a config from a mapping (e.g. ROS parameters); unknown keys are an error."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigError(f'unknown localizer option(s): {", ".join(unknown)}')
        return cls(**dict(values))

    def to_dict(self) -> Dict[str, Any]:
        """Return the options as a JSON-ready dict."""
        return asdict(self)


def _one_of(name: str, value: str, allowed: tuple) -> None:
    if value not in allowed:
        raise ConfigError(f'{name} must be one of {", ".join(allowed)}; got {value!r}')
