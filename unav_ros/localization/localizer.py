"""
The Localizer facade: one query image -> floor-plan position, heading and 6-DoF pose.

Stages (``LocalizationResult.timings_ms``): ``prepare`` (check, convert, resize),
``extract`` (local features), ``global`` (global descriptor), ``retrieval`` (top-K
views, Eq. 2; with a prior, its gate and ranking too), ``match`` and ``verify`` (m_j,
summed over K escalation and over a prior's attempt), ``cascade`` (the learned
matcher and its verification, only when the matcher cascade ran,
:mod:`unav_ros.localization.cascade`), ``pnp`` (pose with unknown
focal length, or calibrated with a known one), ``support`` (the pose checked against
the candidates' verified matches, and other hypotheses when it is doubted,
:mod:`unav_ros.localization.pose_support`; the doubted photo's extra candidates are
matched under ``match`` and ``verify``), ``refine`` (guided matching against the local
map, when on), ``evolution`` (when on) and ``total``.

Published position (``position_rule='auto'``, the default): the PnP camera centre
when PnP succeeded with at least ``pnp_min_inliers`` inliers and lies within
``pnp_max_disagreement_m`` (5 m) of the paper's weighted average, else the weighted
average. Measured on the synthetic building (XFeat map with LighterGlue landmarks,
30 queries; see the package README): PnP poses have a median error of 0.05 m
against 1.5 m for the weighted average, and the 5 m agreement test rejects the
few PnP poses that are metres off (a wrong "dolly zoom" focal length) while keeping
every good one (their distance to the average was at most 3.2 m). The heading
comes from PnP when it succeeded, else from the best candidate view corrected by
the bearings of its matches. ``cam_to_world`` is the PnP pose, or (without one)
the best candidate's rotation at the weighted-average centre.

Known focal length (``known_focal``, focal / image width, learned by
:class:`~unav_ros.localization.focal.FocalLearner` when ``focal_learn_fixes`` > 0): PnP
runs calibrated. Prior (``localize(image, prior)``, :mod:`unav_ros.localization.prior`):
the candidates are the views near the predicted pose, ranked by descriptor distance,
fewer of them matched; without a confident pose from them the unguided search runs in
the same call (``result.guided`` says which answered). ``prior=None`` is the unguided
search alone.
"""

import logging
import math
import os
from pathlib import Path
import time
from typing import Dict, List, Optional, Tuple, Union

import numpy as np

from unav_ros.cameras import pinhole_matrix
from unav_ros.geometry import (
    apply_floorplan_transform, camera_heading_deg, FloorPlanFrame, heading_to_yaw)
from unav_ros.localization import evolution
from unav_ros.localization.bearing import heading_from_bearings
from unav_ros.localization.cascade import CascadeLog, MatcherCascade
from unav_ros.localization.config import LocalizerConfig
from unav_ros.localization.focal import check_focal_ratio, FocalLearner, fov_deg_of
from unav_ros.localization.local_map import GuidedMatchOptions, LandmarkIndex, refine_pose
from unav_ros.localization.location_rule import (
    escalate, FALLBACK, select_candidates, Selection, weighted_covariance, weighted_position)
from unav_ros.localization.pnp import estimate_pose, PnPResult, pool_correspondences
from unav_ros.localization.pose_support import epipolar_support, supported_share, supporting
from unav_ros.localization.prior import gate_views, Prior, rank_candidates
from unav_ros.localization.query_image import focal_from_fov, prepare_query, QueryImage
from unav_ros.localization.query_tracks import triangulate_query_matches
from unav_ros.localization.result import LocalizationResult
from unav_ros.localization.retrieval import GlobalIndex
from unav_ros.localization.verification import verify_matches
from unav_ros.mapfile import load_map, MapData, MapError
from unav_ros.models import (
    Features, get_extractor, get_global_descriptor, get_matcher, ModelError)

LOG = logging.getLogger(__name__)

PathLike = Union[str, os.PathLike]
MIN_QUERY_KEYPOINTS = 16
NO_SIMILAR_PLACE_MATCHES = 12
PNP_SIGMA_FLOOR_M = 0.05
WEIGHTED_SIGMA_FLOOR_M = 1.0  # the weighted average: 1.0-1.5 m median error, synthetic building
FALLBACK_SIGMA_M = 1.0
WEAK_POSE_CHI2 = 5.991  # chi-square quantile, 2 degrees of freedom, 95 %


class Localizer:
    """Localizes query images against one map with the models that built it."""

    def __init__(self, map_data: MapData, config: Optional[LocalizerConfig] = None) -> None:
        """
        Build the models recorded in the map's manifest and index its views.

        :raises MapError: the map lacks features, landmarks, global descriptors or a model
            record.
        :raises ModelError: a model cannot be built (unknown name, missing weights).
        """
        self.config = config or LocalizerConfig()
        self.map = map_data
        self._check_map(map_data)
        self.extractor, self.global_model, self.matcher = self._build_models(map_data)
        self.cascade = MatcherCascade(self.matcher, self._build_learned_matcher(map_data),
                                      self.config.cascade_k, self.config.cascade_min_matches)
        self.index = GlobalIndex(map_data.global_descriptors, self.config.retrieval,
                                 self.config.ivf_lists, self.config.ivf_probe)
        self._landmarks: Optional[LandmarkIndex] = None  # built on first use
        self.max_side = self.config.max_image_side or int(
            np.median(np.max(map_data.views.intrinsics[:, :2], axis=1)))
        self.frame = (FloorPlanFrame(float(map_data.meters_per_pixel),
                                     int(map_data.floorplan_size[1]))
                      if map_data.T is not None and map_data.meters_per_pixel
                      and map_data.floorplan_size else None)
        self._view_pose_cache: Optional[Tuple[np.ndarray, np.ndarray]] = None
        self._focal_check: Optional[Tuple[Optional[float], int]] = None
        cfg = self.config
        self.focal_learner = (FocalLearner(cfg.focal_learn_fixes, cfg.pnp_min_inliers,
                                           cfg.focal_reset_failures, cfg.focal_check_every,
                                           cfg.focal_max_disagreement)
                              if cfg.focal_learn_fixes else None)
        self._known_focal: Optional[float] = None
        self.known_focal = cfg.known_focal or None
        LOG.info('localizer ready: %d views, %d landmarks, models %s/%s/%s',
                 len(map_data.views), len(map_data.landmarks_xyz), self.extractor.name,
                 self.matcher.name, self.global_model.name)

    @classmethod
    def from_map_dir(cls, map_dir: PathLike,
                     config: Optional[LocalizerConfig] = None) -> 'Localizer':
        """Load a map directory and build the localizer (MapError / ModelError on faults)."""
        return cls(load_map(map_dir, with_features=True), config)

    # --- set-up ----------------------------------------------------------------------------

    @staticmethod
    def _check_map(data: MapData) -> None:
        where = data.map_dir or 'map'
        if not len(data.views):
            raise MapError(f'{where}: the map has no reference views')
        if data.features is None or data.landmarks_xyz is None:
            raise MapError(f'{where}: loaded without features; use load_map(with_features=True)')
        if data.global_descriptors is None:
            raise MapError(f'{where}: the map has no global descriptors; rebuild it')
        for role in ('local', 'global'):
            if not isinstance(data.models.get(role), dict) or 'name' not in data.models[role]:
                raise MapError(f'{where}/map.json: no record of the {role} model that built '
                               f'the map')

    def _build_models(self, data: MapData):
        cfg = self.config
        local, glob = data.models['local'], data.models['global']
        local_conf = {**local.get('conf', {}), **cfg.extractor_conf}
        if cfg.num_threads and 'num_threads' in local_conf \
                and 'num_threads' not in cfg.extractor_conf:
            local_conf['num_threads'] = cfg.num_threads
        extractor = get_extractor(local['name'], local_conf)
        global_model = get_global_descriptor(glob['name'],
                                             {**glob.get('conf', {}), **cfg.global_conf})
        if global_model.requires_fit:
            if not data.global_state:
                raise MapError(f'{data.map_dir}: global model {glob["name"]!r} needs its '
                               f'fitted state, which the map does not hold')
            global_model.load_state_dict(data.global_state)
        if global_model.dim != data.global_descriptors.shape[1]:
            raise ModelError(f'global model {glob["name"]!r} gives {global_model.dim}-D '
                             f'vectors, the map holds {data.global_descriptors.shape[1]}-D')
        stored = data.models.get('matcher') or {}
        name = cfg.matcher or stored.get('name') or 'mnn'
        conf = {**(stored.get('conf', {}) if stored.get('name') == name else {}),
                **cfg.matcher_conf}
        if name == 'mnn' and cfg.mnn_ratio_threshold and not conf.get('ratio_threshold') \
                and 'ratio_threshold' not in cfg.matcher_conf:
            conf['ratio_threshold'] = cfg.mnn_ratio_threshold
        return extractor, global_model, get_matcher(name, conf)

    def _build_learned_matcher(self, data: MapData):
        """
        Return the cascade's learned matcher, or None when the cascade is off.

        ``cascade_matcher`` '' takes the matcher that linked the map's landmarks (with
        its stored conf); when that is the cheap matcher itself there is nothing to
        fall back on and the cascade is off.
        """
        cfg = self.config
        if not cfg.cascade_k:
            return None
        stored = data.models.get('matcher') or {}
        name = cfg.cascade_matcher or stored.get('name') or ''
        if not cfg.cascade_matcher and name in ('', self.matcher.name):
            LOG.info('matcher cascade off: the map was built with the cheap matcher %r',
                     self.matcher.name)
            return None
        conf = {**(stored.get('conf', {}) if stored.get('name') == name else {}),
                **cfg.cascade_matcher_conf}
        if cfg.num_threads and 'num_threads' in conf \
                and 'num_threads' not in cfg.cascade_matcher_conf:
            conf['num_threads'] = cfg.num_threads
        return get_matcher(name, conf)

    # --- localization ----------------------------------------------------------------------

    @property
    def known_focal(self) -> Optional[float]:
        """Return the known focal length / image width (calibrated PnP), or None (free)."""
        return self._known_focal

    @known_focal.setter
    def known_focal(self, focal_ratio: Optional[float]) -> None:
        """
        Set the known focal length / image width (None: unknown, PnP estimates it).

        The focal learner, when there is one, takes it as known (and may reset it).
        :raises ValueError: an implausible value (field of view outside 10-170 deg).
        """
        ratio = None if focal_ratio is None else check_focal_ratio(focal_ratio, 'known_focal')
        self._known_focal = ratio
        if self.focal_learner is not None:
            self.focal_learner.set_known(ratio)

    def localize(self, image: Union[np.ndarray, PathLike],
                 prior: Optional[Prior] = None) -> LocalizationResult:
        """
        Localize one image (array or file path); never raises, failures carry a reason.

        :param prior: where a tracker expects the camera (see :mod:`.prior`); None: the
            unguided search, exactly as without one.
        """
        timings: Dict[str, float] = {}
        start = time.perf_counter()
        try:
            result = self._localize(image, timings, prior)
        except ModelError as exc:
            result = LocalizationResult.failure(f'model error: {exc}')
        except Exception as exc:  # the facade must not raise: log and report
            LOG.exception('localization failed unexpectedly')
            result = LocalizationResult.failure(f'internal error: {type(exc).__name__}: {exc}')
        timings['total'] = (time.perf_counter() - start) * 1000.0
        result.timings_ms = timings
        if self.focal_learner is not None:
            result.focal_event = self.focal_learner.update(result)
            self._known_focal = self.focal_learner.focal_ratio
        return result

    def _localize(self, image, timings: Dict[str, float],
                  prior: Optional[Prior] = None) -> LocalizationResult:
        cfg = self.config
        with _timer(timings, 'prepare'):
            query, reason = prepare_query(image, self.max_side, cfg.min_image_side,
                                          cfg.min_mean_intensity, cfg.max_mean_intensity,
                                          cfg.min_contrast)
        if query is None:
            return LocalizationResult.failure(reason)
        with _timer(timings, 'extract'):
            feats = self.extractor.extract(query.image)
        if len(feats) < MIN_QUERY_KEYPOINTS:
            return LocalizationResult.failure(
                f'not enough image features ({len(feats)} keypoints)')
        with _timer(timings, 'global'):
            gdesc = self.global_model.describe(query.image, feats)
        check = (self._known_focal is not None and self.focal_learner is not None
                 and self.focal_learner.check_due())
        guided = ''
        result = state = None
        log = CascadeLog()  # the matcher cascade's budget is per photo, guided search included
        if prior is not None:
            result, state, guided = self._guided_search(query, feats, gdesc, prior, timings,
                                                        check, log)
        few_views = None
        if result is not None and len(result.accepted) < cfg.prior_min_views:
            few_views, result = (result, state), None   # ask the unguided search too
        if result is None:
            with _timer(timings, 'retrieval'):
                rows, _ = self.index.search(gdesc, cfg.k_max)
            result, state = self._search(query, feats, rows, cfg.top_k, cfg.k_step, cfg.k_max,
                                         timings, check, log, cfg.pnp_sure_inliers)
        if few_views is not None:
            result, state, guided = self._second_opinion(few_views, (result, state))
        result.guided = guided
        result.learned_calls = log.learned_calls
        result.image_size = tuple(int(v) for v in query.original_size)
        if cfg.evolution and state is not None:
            pnp, q_idx, lm_ids, refs = state
            with _timer(timings, 'evolution'):
                result.added_view = self._evolve(result, pnp, feats, gdesc, q_idx, lm_ids, refs)
        return result

    def _guided_search(self, query: QueryImage, feats: Features, gdesc: np.ndarray,
                       prior: Prior, timings: Dict[str, float], check: bool,
                       log: Optional[CascadeLog] = None):
        """
        Search the prior's candidates; return (result, state, guided).

        ``result`` is None when the unguided search must answer (``guided`` says why):
        no floor plan, no view near the prior, or no pose with ``pnp_min_inliers``
        inliers from the prior's candidates.
        """
        cfg = self.config
        if self.frame is None:
            return None, None, 'fallback: the map has no floor plan'
        with _timer(timings, 'retrieval'):
            xy_m, yaws = self._view_poses()
            gated = gate_views(prior, xy_m, yaws, cfg.prior_sigmas, cfg.prior_margin_m,
                               cfg.prior_max_yaw_deg)
            rows = rank_candidates(gated, self.index.distances(gdesc, gated), cfg.prior_k_max)
        if not len(rows):
            return None, None, 'fallback: no view near the prior'
        result, state = self._search(query, feats, rows, cfg.prior_top_k, cfg.prior_top_k,
                                     cfg.prior_k_max, timings, check, log)
        if (result.ok and result.position_source == 'pnp'
                and result.num_inliers >= cfg.pnp_min_inliers):
            return result, state, 'guided'
        why = result.reason or result.pnp_reason or 'no confident pose'
        return None, None, f'fallback: {why} (prior candidates)'

    def _second_opinion(self, guided, unguided):
        """
        Choose between a guided pose on too few views and the unguided search's answer.

        Both are (result, state). A pose on fewer than ``prior_min_views`` accepted
        candidates cannot be checked against another view (pose support needs two):
        on the synthetic walks a quarter of such poses were metres off, yet most
        were right and the unguided search's answer for the same frame often had far
        fewer inliers and was worse. The unguided PnP pose wins only with more
        inliers; otherwise the guided one stands.
        """
        (g, g_state), (u, u_state) = guided, unguided
        if u.ok and u.position_source == 'pnp' and u.num_inliers > g.num_inliers:
            return u, u_state, (f'fallback: the unguided search found more inliers than the '
                                f"pose on {len(g.accepted)} of the prior's views "
                                f'(prior_min_views {self.config.prior_min_views})')
        return g, g_state, 'guided'

    def _view_poses(self) -> Tuple[np.ndarray, np.ndarray]:
        """Return the views' floor positions (N, 2, map metres) and yaws (N,), cached."""
        views = self.map.views
        if self._view_pose_cache is None or len(self._view_pose_cache[0]) != len(views):
            xy = self.frame.px_to_m(np.asarray(views.positions_px, np.float64).reshape(-1, 2))
            yaws = np.array([heading_to_yaw(float(h)) for h in views.headings_deg])
            self._view_pose_cache = (xy, yaws)
        return self._view_pose_cache

    def _search(self, query: QueryImage, feats: Features, rows: np.ndarray, top_k: int,
                k_step: int, k_max: int, timings: Dict[str, float], check: bool = False,
                log: Optional[CascadeLog] = None, sure_inliers: int = 0):
        """
        Match ranked candidates ``rows`` (growing K), estimate the pose and compose.

        Return (result, state): ``state`` is (pnp, query keypoint idx, landmark ids,
        [(matches, row)] of the accepted candidates) for map evolution, None on failure.
        ``log`` is the photo's matcher-cascade record (budget shared across calls);
        the result's ``matchers`` are this call's. A pose with fewer than
        ``sure_inliers`` inliers is thin: K grows as for no pose, and the pose of the
        larger K replaces it only with more inliers.
        """
        cfg = self.config
        matched: List[np.ndarray] = []
        log = CascadeLog() if log is None else log
        first_matcher = len(log.matchers)

        def count(first: int, end: int) -> List[int]:
            batch = self._match(feats, rows[first:end], timings, log)
            matched.extend(batch)
            return [len(m) for m in batch]

        selection = escalate(count, len(rows), top_k, k_step, k_max,
                             cfg.min_matches, cfg.fallback_matches)
        names = self.map.views.names
        if not selection.ok:
            candidates = [(names[int(r)], len(m)) for r, m in zip(rows, matched)]
            best = max((m for _, m in candidates), default=0)
            reason = ('no similar place in the map' if best < NO_SIMILAR_PLACE_MATCHES
                      else f'not enough matches (best {best}, need > {cfg.fallback_matches})')
            return LocalizationResult.failure(reason, candidates=candidates,
                                              k_used=selection.k,
                                              matchers=log.matchers[first_matcher:]), None
        weak = None  # the pose with most inliers below pnp_min_inliers, kept as a last resort
        sure = None  # the pose with most inliers at or above it
        self._focal_check = None
        while True:
            with _timer(timings, 'pnp'):
                pnp, q_idx, lm_ids = self._pose(query, feats, selection, matched, rows, check)
            if cfg.refine_local_map and pnp.ok:
                with _timer(timings, 'refine'):
                    pnp, q_idx, lm_ids = self._refine(query, feats, pnp, q_idx, lm_ids)
            strong = pnp.ok and pnp.num_inliers >= cfg.pnp_min_inliers
            # each kept with the focal check its PnP made, restored with it below
            if strong and (sure is None or pnp.num_inliers > sure[0].num_inliers):
                sure = (pnp, q_idx, lm_ids, selection, self._focal_check)
            if pnp.ok and not strong and (weak is None or pnp.num_inliers > weak[0].num_inliers):
                weak = (pnp, q_idx, lm_ids, selection, self._focal_check)
            end = min(len(matched) + k_step, k_max, len(rows))
            thin = sure is not None and sure[0].num_inliers < sure_inliers
            if (sure is not None and not thin) or not cfg.pnp_escalation \
                    or end <= len(matched):
                break
            # no pose, or a thin one: match the next k_step candidates too, apply the rule again
            count(len(matched), end)
            selection = select_candidates([len(m) for m in matched], cfg.min_matches,
                                          cfg.fallback_matches)
        if sure is not None:
            pnp, q_idx, lm_ids, selection, self._focal_check = sure
        elif weak is not None:
            pnp, q_idx, lm_ids, selection, self._focal_check = weak
        share, tried = None, 0
        if pnp.ok and cfg.pose_support_share > 0:
            with _timer(timings, 'support'):
                share = supported_share([len(m) for m in matched],
                                        self._agreeing(query, feats, pnp, matched, rows),
                                        cfg.pose_support_share, selection.accepted)
            if share < cfg.pose_support_share:
                # doubted: match the next candidates too (timed as match / verify) and
                # let the pose that most matches agree with win
                end = min(len(matched) + k_step, k_max, len(rows))
                if end > len(matched):
                    count(len(matched), end)
                with _timer(timings, 'support'):
                    pnp, q_idx, lm_ids, selection, share, tried = self._best_supported(
                        query, feats, selection, matched, rows, pnp, q_idx, lm_ids, check)
        candidates = [(names[int(r)], len(m)) for r, m in zip(rows, matched)]
        result = self._compose(query, feats, selection, rows, matched, candidates, pnp, q_idx)
        result.matchers = log.matchers[first_matcher:]
        result.support_share, result.hypotheses = share, tried
        if self._focal_check is not None:
            result.focal_checked = True
            result.focal_check_px, result.focal_check_inliers = self._focal_check
        state = None
        if pnp.ok:
            state = (pnp, q_idx, lm_ids, [(matched[j], int(rows[j])) for j in selection.accepted])
        return result, state

    def _agreeing(self, query: QueryImage, feats: Features, pnp: PnPResult,
                  matched: List[np.ndarray], rows: np.ndarray) -> np.ndarray:
        """Count, per matched candidate, the verified matches that agree with ``pnp``."""
        views = self.map.views
        idx = [int(r) for r in rows[:len(matched)]]
        return epipolar_support(
            pnp.cam_to_world, pinhole_matrix(pnp.focal_px, *query.size), feats.keypoints,
            matched, [self.map.features[r].keypoints for r in idx],
            [views.camera_matrix(r) for r in idx], [views.cam_to_world[r] for r in idx],
            self.config.pose_support_px)

    def _best_supported(self, query: QueryImage, feats: Features, selection: Selection,
                        matched: List[np.ndarray], rows: np.ndarray, pnp: PnPResult,
                        q_idx: np.ndarray, lm_ids: np.ndarray, check: bool):
        """
        Replace a doubted pose by the best-supported hypothesis over ``matched``.

        Return (pnp, q_idx, lm_ids, selection, support share, hypotheses tried). A pose is
        estimated from each candidate with more than ``min_matches`` alone; the pose
        (the doubted one included) most verified matches agree with wins, and PnP runs
        again on the candidates that support it (with more than ``fallback_matches``),
        which also become the accepted ones.
        """
        cfg = self.config
        want = cfg.pose_support_share
        counts = [len(m) for m in matched]
        agree = self._agreeing(query, feats, pnp, matched, rows)
        best = (int(agree.sum()), agree, pnp, q_idx, lm_ids)
        seeds = sorted((j for j, c in enumerate(counts) if c > cfg.min_matches),
                       key=lambda j: -counts[j])
        focal_check = self._focal_check
        for j in seeds:
            hyp, h_q, h_lm = self._pose(query, feats, selection, matched, rows, pool=[j])
            self._focal_check = focal_check  # the hypotheses are not focal evidence
            if hyp.ok:
                h_agree = self._agreeing(query, feats, hyp, matched, rows)
                if int(h_agree.sum()) > best[0]:
                    best = (int(h_agree.sum()), h_agree, hyp, h_q, h_lm)
        _, agree, pnp, q_idx, lm_ids = best
        ok = supporting(counts, agree, want) & (np.asarray(counts) > cfg.fallback_matches)
        kept = select_candidates([c if ok[j] else 0 for j, c in enumerate(counts)],
                                 cfg.min_matches, cfg.fallback_matches)
        if kept.ok:
            selection = kept
            again = self._pose(query, feats, selection, matched, rows, check,
                               pool=selection.accepted)
            if again[0].ok and again[0].num_inliers >= pnp.num_inliers:
                pnp, q_idx, lm_ids = again
                agree = self._agreeing(query, feats, pnp, matched, rows)
        else:
            selection = select_candidates(counts, cfg.min_matches, cfg.fallback_matches)
        share = supported_share(counts, agree, want, selection.accepted)
        return pnp, q_idx, lm_ids, selection, share, len(seeds)

    def _match(self, feats: Features, rows: np.ndarray, timings: Dict[str, float],
               log: CascadeLog) -> List[np.ndarray]:
        """Return, per candidate row, the (m_j, 2) verified matches (query, reference)."""
        cfg = self.config

        def verify(points0: np.ndarray, points1: np.ndarray) -> np.ndarray:
            return verify_matches(points0, points1, cfg.verification, cfg.verification_px,
                                  cfg.verification_confidence, cfg.ransac_seed)
        refs = [self._reference_features(int(r)) for r in rows]
        return self.cascade.match(feats, refs, verify, log, timings)

    def _reference_features(self, row: int) -> Features:
        vf = self.map.features[row]
        w, h = self.map.views.intrinsics[row, :2]
        return Features(vf.keypoints, vf.descriptors, vf.scores, (int(w), int(h)))

    def _pose(self, query: QueryImage, feats: Features, selection: Selection,
              matched: List[np.ndarray], rows: np.ndarray, check: bool = False,
              pool: Optional[List[int]] = None) -> Tuple[PnPResult, np.ndarray, np.ndarray]:
        """
        Estimate the pose from the pooled correspondences of the candidates.

        Calibrated (focal fixed) when the focal length is known; with ``check``, or when
        the calibrated pose is not confident, the focal length is also estimated freely on
        the same points, into ``_focal_check`` as (focal at the input resolution or None,
        inliers): the learner's evidence for or against the known focal length. ``pool``
        names the candidates whose matches are used (landmarks and triangulation); None:
        the ``pnp_candidates`` rule.
        """
        cfg = self.config
        given = pool is not None
        if not given:
            pool = (selection.accepted if cfg.pnp_candidates == 'accepted'
                    else [j for j, m in enumerate(matched) if len(m) > cfg.fallback_matches]
                    or selection.accepted)
        q_idx, lm_ids = pool_correspondences(
            [matched[j] for j in pool],
            [self.map.features[int(rows[j])].landmark_ids for j in pool])
        xyz = self.map.landmarks_xyz[lm_ids]
        if cfg.triangulate_matches:
            tri = [j for j, m in enumerate(matched) if len(m) >= cfg.triangulation_min_matches
                   and (not given or j in pool)]
            tri_q, tri_xyz = triangulate_query_matches(
                [matched[j] for j in tri], [int(rows[j]) for j in tri],
                [self.map.features[int(rows[j])].keypoints for j in tri],
                self.map.views.cam_to_world, self.map.views.intrinsics, q_idx,
                cfg.triangulation_min_angle_deg, cfg.triangulation_max_error_px)
            q_idx = np.concatenate([q_idx, tri_q])
            lm_ids = np.concatenate([lm_ids, np.full(len(tri_q), -1, np.int64)])
            xyz = np.concatenate([xyz, tri_xyz])
        w, _ = query.size
        min_inliers = (min(cfg.pnp_seed_min_inliers, cfg.pnp_weak_min_inliers)
                       if cfg.refine_local_map else cfg.pnp_weak_min_inliers)
        initial, fov_range = self._free_focal_range(w)
        args = (feats.keypoints[q_idx], xyz, query.size, initial, cfg.pnp_max_error_px,
                min_inliers, fov_range, cfg.ransac_seed, cfg.pnp_ransac_runs)
        known = None if self._known_focal is None else self._known_focal * w
        pnp = estimate_pose(*args, known_focal_px=known)
        weak = not (pnp.ok and pnp.num_inliers >= cfg.pnp_min_inliers)
        if known is not None and (check or weak):
            # a periodic check, or: would a free focal length find the pose this one cannot?
            free = estimate_pose(*args)
            self._focal_check = ((free.focal_px / query.scale
                                  if free.ok and free.focal_source == 'estimated' else None),
                                 free.num_inliers if free.ok else 0)
        return pnp, q_idx, lm_ids

    def _free_focal_range(self, width: int) -> Tuple[float, Tuple[float, float]]:
        """
        Return the free-focal PnP's fallback focal length (px) and plausible FOV range (deg).

        By default the initial guess (``initial_fov_deg``) and ``min_fov_deg`` -
        ``max_fov_deg``; while the focal length is being learned and the samples agree
        (:meth:`~unav_ros.localization.focal.FocalLearner.provisional`), their median
        and the fields of view within ``focal_max_disagreement`` of it.
        """
        cfg = self.config
        initial = focal_from_fov(width, cfg.initial_fov_deg)
        fov_range = (cfg.min_fov_deg, cfg.max_fov_deg)
        provisional = (self.focal_learner.provisional() if self.focal_learner is not None
                       and self._known_focal is None else None)
        if provisional is None:
            return initial, fov_range
        d = cfg.focal_max_disagreement
        return provisional * width, (max(fov_range[0], fov_deg_of(provisional * (1.0 + d))),
                                     min(fov_range[1], fov_deg_of(provisional * (1.0 - d))))

    def _refine(self, query: QueryImage, feats: Features, pnp: PnPResult, q_idx: np.ndarray,
                lm_ids: np.ndarray) -> Tuple[PnPResult, np.ndarray, np.ndarray]:
        """Refine the first pose against the local map; keep it if refinement fails."""
        cfg = self.config
        if self._landmarks is None:
            self._landmarks = LandmarkIndex.from_map(
                self.map.features, self.map.views.cam_to_world, self.map.landmarks_xyz)
        options = GuidedMatchOptions(
            (cfg.refine_radius_px, cfg.refine_final_radius_px), cfg.refine_max_distance_m,
            cfg.refine_max_view_angle_deg, cfg.refine_ratio, cfg.refine_max_error_px,
            cfg.pnp_seed_min_inliers, (cfg.min_fov_deg, cfg.max_fov_deg))
        refined, kp, lm = refine_pose(self._landmarks, pnp, feats.keypoints, feats.descriptors,
                                      query.size, options)
        if refined is not pnp:
            pnp, q_idx, lm_ids = refined, kp, lm
        if pnp.num_inliers < cfg.pnp_weak_min_inliers:  # a seed pose refinement did not confirm
            pnp = PnPResult(False, f'camera pose has too few inliers ({pnp.num_inliers} < '
                            f'{cfg.pnp_weak_min_inliers}) after local-map refinement',
                            num_inliers=pnp.num_inliers, focal_px=pnp.focal_px)
        return pnp, q_idx, lm_ids

    def _compose(self, query: QueryImage, feats: Features, selection: Selection,
                 rows: np.ndarray, matched: List[np.ndarray], candidates: List[Tuple[str, int]],
                 pnp: PnPResult, q_idx: np.ndarray) -> LocalizationResult:
        cfg, views, T = self.config, self.map.views, self.map.T
        accepted_rows = [int(rows[j]) for j in selection.accepted]
        centres = views.cam_to_world[accepted_rows, :, 3]
        weighted_c = weighted_position(centres, selection.weights)
        best = int(np.argmax(selection.weights))
        best_row, best_matches = accepted_rows[best], matched[selection.accepted[best]]
        result = LocalizationResult(
            True, candidates=candidates, accepted=[views.names[r] for r in accepted_rows],
            rule=selection.rule, k_used=selection.k, num_correspondences=len(q_idx),
            num_inliers=pnp.num_inliers, pnp_reason=pnp.reason)
        pnp_c = pnp.cam_to_world[:, 3] if pnp.ok else None
        disagreement = self._floor_distance_m(pnp_c, weighted_c) if pnp.ok else math.inf
        result.disagreement_m = disagreement if pnp.ok else None
        use_pnp = pnp.ok and (cfg.position_rule == 'pnp' or (
            cfg.position_rule == 'auto' and disagreement <= cfg.pnp_max_disagreement_m))
        if use_pnp and cfg.position_rule == 'auto' and pnp.num_inliers < cfg.pnp_min_inliers:
            use_pnp = self._weak_pose_agrees(pnp, pnp_c, weighted_c, selection, accepted_rows)
        result.position_source = 'pnp' if use_pnp else 'weighted'
        if pnp.ok:
            result.cam_to_world = pnp.cam_to_world
            result.focal_px = pnp.focal_px / query.scale
            result.focal_source = pnp.focal_source
        else:
            result.cam_to_world = np.concatenate(
                [views.cam_to_world[best_row, :, :3], weighted_c[:, None]], axis=1)
        centre = pnp_c if use_pnp else weighted_c
        if T is not None:
            weighted_px = weighted_position(views.positions_px[accepted_rows], selection.weights)
            result.weighted_px = (float(weighted_px[0]), float(weighted_px[1]))
            if pnp.ok:
                p = apply_floorplan_transform(T, pnp_c[None])[0]
                result.pnp_px = (float(p[0]), float(p[1]))
            x_px, y_px = result.pnp_px if use_pnp else result.weighted_px
            result.x_px, result.y_px = x_px, y_px
            result.heading_deg = (camera_heading_deg(T, pnp.cam_to_world[:, :3]) if pnp.ok
                                  else self._fallback_heading(query, feats, best_row,
                                                              best_matches))
            result.yaw = heading_to_yaw(result.heading_deg)
        if self.frame is not None:
            result.x_m, result.y_m = (float(v) for v in self.frame.px_to_m((x_px, y_px)))
            result.covariance_xy = self._covariance(use_pnp, pnp, selection, accepted_rows)
        result.confidence = _confidence(pnp, use_pnp, disagreement, cfg.pnp_max_disagreement_m,
                                        [m for _, m in candidates])
        LOG.debug('localized at %s (%s, %d inliers)', centre, result.position_source,
                  pnp.num_inliers)
        return result

    def _fallback_heading(self, query: QueryImage, feats: Features, row: int,
                          matches: np.ndarray) -> float:
        """Heading without a pose: the best view's, corrected by the matches' bearings."""
        w, _ = query.size
        _, _, fx, _, cx, _ = self.map.views.intrinsics[row]
        return heading_from_bearings(
            float(self.map.views.headings_deg[row]), feats.keypoints[matches[:, 0]],
            focal_from_fov(w, self.config.initial_fov_deg), (w - 1) / 2.0,
            self.map.features[row].keypoints[matches[:, 1]], fx, cx)

    def _floor_distance_m(self, a: np.ndarray, b: np.ndarray) -> float:
        """Distance on the floor between two 3D points (metres; map units without a plan)."""
        if self.map.T is not None and self.map.meters_per_pixel:
            pa, pb = apply_floorplan_transform(self.map.T, np.stack([a, b]))
            return float(np.linalg.norm(pa - pb) * self.map.meters_per_pixel)
        return float(np.linalg.norm((a - b)[[0, 2]]))

    def _weak_pose_agrees(self, pnp: PnPResult, pnp_c: np.ndarray, weighted_c: np.ndarray,
                          selection: Selection, accepted_rows: List[int]) -> bool:
        """
        Tell whether a weak pose (few inliers) lies inside the weighted average's 95 % region.

        The floor distance between the two estimates against the weighted average's floor
        covariance (chi-square, 2 degrees of freedom): a pose from few inliers is taken
        only where place recognition also puts the camera. The PnP covariance is left
        out on purpose: a poorly determined pose would otherwise agree with anything.
        Without a floor plan, the plain disagreement test has already decided.
        """
        if self.frame is None or self.map.T is None:
            return True
        d = self._floor_jacobian() @ (pnp_c - weighted_c)[[0, 2]]
        cov = self._covariance(False, pnp, selection, accepted_rows)
        return float(d @ np.linalg.solve(cov, d)) <= WEAK_POSE_CHI2

    def _floor_jacobian(self) -> np.ndarray:
        """Linear map from 3D (x, z) to map-frame metres (x right, y up)."""
        s = float(self.map.meters_per_pixel)
        return np.diag([s, -s]) @ np.asarray(self.map.T)[:, :2]

    def _covariance(self, use_pnp: bool, pnp: PnPResult, selection: Selection,
                    accepted_rows: List[int]) -> np.ndarray:
        if use_pnp and pnp.centre_covariance is not None:
            A = self._floor_jacobian()
            cov = A @ pnp.centre_covariance[np.ix_([0, 2], [0, 2])] @ A.T
            return cov + np.eye(2) * PNP_SIGMA_FLOOR_M ** 2
        if selection.rule == FALLBACK:
            return np.eye(2) * FALLBACK_SIGMA_M ** 2
        positions_m = self.frame.px_to_m(self.map.views.positions_px[accepted_rows])
        cov = weighted_covariance(positions_m, selection.weights)
        return cov + np.eye(2) * WEIGHTED_SIGMA_FLOOR_M ** 2

    def _evolve(self, result: LocalizationResult, pnp: PnPResult, feats: Features,
                gdesc: np.ndarray, q_idx: np.ndarray, lm_ids: np.ndarray,
                refs: List[Tuple[np.ndarray, int]]) -> Optional[str]:
        """Add the query to the map when it qualifies; return the new view's name."""
        cfg, views = self.config, self.map.views
        if self.map.map_dir is None or pnp.num_inliers < cfg.evolution_min_inliers:
            return None
        if result.position_source != 'pnp' or not (
                result.disagreement_m <= cfg.evolution_max_disagreement_m):
            return None
        if evolution.count_evolved(views) >= cfg.evolution_max_views:
            LOG.info('map evolution: limit of %d added views reached', cfg.evolution_max_views)
            return None
        if not evolution.is_novel(self.map, pnp.cam_to_world, cfg.evolution_min_spacing_m,
                                  cfg.evolution_min_heading_deg):
            return None
        w, h = feats.image_size
        K = pinhole_matrix(pnp.focal_px, w, h)
        linked = evolution.inlier_landmark_ids(len(feats), q_idx, lm_ids, pnp.inliers)
        ids, new_xyz = evolution.new_landmarks(
            feats.keypoints, pnp.cam_to_world, K, linked,
            [(m, self.map.features[row].keypoints, self.map.features[row].landmark_ids,
              views.cam_to_world[row], views.camera_matrix(row)) for m, row in refs],
            len(self.map.landmarks_xyz), cfg.verification_px)
        best_row = max(refs, key=lambda r: len(r[0]))[1]
        candidate = evolution.EvolutionCandidate(feats, ids, gdesc, pnp.cam_to_world,
                                                 pnp.focal_px, views.frames[best_row], new_xyz)
        try:
            name = evolution.add_view(self.map.map_dir, self.map, candidate)
            self.reload()
        except (MapError, OSError) as exc:
            LOG.warning('map evolution: could not add the view: %s', exc)
            return None
        return name

    def reload(self) -> None:
        """Re-read the map directory (after evolution) and extend the retrieval index."""
        old = len(self.map.views)
        data = load_map(Path(self.map.map_dir), with_features=True)
        self._check_map(data)
        if len(data.views) > old:
            self.index.add(data.global_descriptors[old:])
        elif len(data.views) < old:
            self.index = GlobalIndex(data.global_descriptors, self.config.retrieval,
                                     self.config.ivf_lists, self.config.ivf_probe)
        self.map = data
        self._landmarks = None
        self._view_pose_cache = None


def _confidence(pnp: PnPResult, use_pnp: bool, disagreement: float, max_disagreement: float,
                counts: List[int]) -> float:
    """Heuristic in [0, 1]: PnP inliers and agreement count most, raw matches least."""
    if pnp.ok:
        agree = 1.0 if disagreement <= max_disagreement else 0.5
        return float(pnp.num_inliers / (pnp.num_inliers + 50.0) * agree)
    total = float(sum(counts))
    return 0.25 * total / (total + 100.0)


class _timer:
    """Add the wall time of a block to ``timings[name]`` in milliseconds."""

    def __init__(self, timings: Dict[str, float], name: str) -> None:
        self.timings, self.name = timings, name

    def __enter__(self) -> None:
        self.start = time.perf_counter()

    def __exit__(self, *exc) -> None:
        elapsed = (time.perf_counter() - self.start) * 1000.0
        self.timings[self.name] = self.timings.get(self.name, 0.0) + elapsed
