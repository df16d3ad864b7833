"""unav eval --through-nodes: the bag played into a localizer_node process (runtime path)."""

import csv

import pytest
from unav_ros.bag import images_to_bag
from unav_ros.bag.from_images import floorplan_frame_from_site
from unav_ros.evaluation import evaluate_bag
from unav_ros.localization import LocalizerConfig

FAST = LocalizerConfig(top_k=5, k_step=5, k_max=10)


@pytest.fixture
def short_bag(small_site, tmp_path):
    """Make a bag of 4 walk frames, restamped at 1 Hz (time for each localization)."""
    rows = list(csv.DictReader((small_site / 'walk' / 'walk.csv').read_text().splitlines()))
    sub = tmp_path / 'four.csv'
    with open(sub, 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows[5::30][:4])
    bag = tmp_path / 'bag'
    images_to_bag(small_site / 'walk', sub, bag,
                  floorplan_frame_from_site(small_site / 'site.json'), rate_hz=1.0)
    return bag


def test_through_nodes_agrees_with_in_process(small_map, short_bag, ros_domain, tmp_path):
    # the node's prior (the track's prediction) would change its fixes: compare without it
    direct = evaluate_bag(small_map, short_bag, config=FAST)
    report = evaluate_bag(small_map, short_bag, tmp_path / 'out', through_nodes=True,
                          config=FAST, domain_id=ros_domain,
                          node_params={'prior_guided': False})
    assert report.mode == 'through-nodes' and report.counts['frames'] == 4
    assert report.counts['unmatched_results'] == 0
    assert len(report.samples) + report.counts['not_processed'] == 4
    assert len(report.samples) >= 2  # the node keeps only the latest frame when busy
    by_stamp = {s.stamp_ns: s for s in direct.samples}
    for s in report.samples:  # same map, same options: the node answers as in-process
        d = by_stamp[s.stamp_ns]
        assert (s.gt_x_m, s.gt_y_m) == (d.gt_x_m, d.gt_y_m)
        assert s.localized == d.localized
        if s.localized:
            assert s.location_error_m == pytest.approx(d.location_error_m, abs=1e-6)
            assert s.direction_error_deg == pytest.approx(d.direction_error_deg, abs=1e-4)
            assert {'match', 'total', 'node_latency'} <= set(s.timings_ms)
    assert (tmp_path / 'out' / 'heatmap.png').is_file()
    # the node's tracked poses (unav/pose) beside its fixes (unav/fix)
    tracked = {s.stamp_ns: s for s in report.tracked.samples}
    assert set(tracked) == {s.stamp_ns for s in report.samples}
    assert all(s.localized for s in report.samples if tracked[s.stamp_ns].localized)
    assert (tmp_path / 'out' / 'tracked' / 'samples.csv').is_file()
    assert 'map' in (tmp_path / 'out' / 'localizer_node.log').read_text()
