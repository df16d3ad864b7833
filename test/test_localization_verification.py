"""Geometric verification survives degenerate matches (OpenCV USAC asserts on them)."""

import numpy as np

from unav_ros.localization.verification import verify_matches


def degenerate_pairs():
    """Return 40 pairs on a 3 x 3 pixel grid: repeated points, as on a blank wall."""
    rng = np.random.default_rng(26)
    return (rng.integers(0, 3, (40, 2)).astype(float),
            rng.integers(0, 3, (40, 2)).astype(float))


def test_usac_assertion_falls_back_instead_of_failing_the_frame():
    """Degenerate pairs make OpenCV 5.1 USAC raise (as in a closed-loop trial): not here."""
    p0, p1 = degenerate_pairs()
    for method in ('fundamental', 'homography'):
        keep = verify_matches(p0, p1, method)
        assert keep.dtype == bool and keep.shape == (40,)


def test_good_matches_still_verify():
    rng = np.random.default_rng(1)
    p0 = rng.uniform(0, 600, (100, 2))
    p1 = p0 + np.array([8.0, 3.0])
    bad = rng.choice(100, 20, replace=False)
    p1[bad] = rng.uniform(0, 600, (20, 2))
    keep = verify_matches(p0, p1, 'homography')
    assert keep.sum() >= 75 and not keep[bad].any()
