"""A thin pose (few PnP inliers) makes the search look at the next candidates too."""

import pytest

from unav_ros.bench.synthetic import read_queries


@pytest.fixture(scope='module')
def results(small_map, small_site):
    """Each query of the ORB map, localized with the thin-pose rule off and always on."""
    from unav_ros.localization import Localizer, LocalizerConfig
    rows = read_queries(small_site)[::2]
    out = {}
    for sure in (0, 10 ** 6):
        # the support check may swap poses after the search: off, to see the search alone
        localizer = Localizer.from_map_dir(small_map, LocalizerConfig(
            pnp_sure_inliers=sure, pose_support_share=0.0))
        out[sure] = [localizer.localize(small_site / 'queries' / r['image']) for r in rows]
    return out


def test_a_thin_pose_grows_k_and_is_replaced_only_by_more_inliers(results):
    """
    With every pose thin, each photo with a pose is matched against k_max candidates.

    Its pose is the first K's unless a larger K found more inliers; off, a photo
    whose first K gave a pose stops there.
    """
    off, always = results[0], results[10 ** 6]
    k_max = 30
    stopped_early = replaced = 0
    for a, b in zip(off, always):
        if not a.ok or a.position_source != 'pnp':
            continue
        assert len(b.candidates) == k_max
        assert b.num_inliers >= a.num_inliers
        if b.num_inliers > a.num_inliers:
            replaced += 1
        else:
            assert (b.x_m, b.y_m) == pytest.approx((a.x_m, a.y_m))
        stopped_early += len(a.candidates) < k_max
    assert stopped_early > 0, 'no photo stopped at the first K: the test says nothing'
    assert replaced > 0, 'no larger K found more inliers: the replacement is untested'
