"""unav eval on the synthetic walk: errors agree with a direct computation from ground truth."""

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from unav_ros.bag import images_to_bag
from unav_ros.bag.from_images import floorplan_frame_from_site
from unav_ros.cli import main
from unav_ros.evaluation import EvalError, evaluate_bag
from unav_ros.geometry import heading_difference_deg
from unav_ros.localization import Localizer, LocalizerConfig

# Cheap localizer options for the tests (fewer candidates than the paper's K = 10).
FAST = LocalizerConfig(top_k=5, k_step=5, k_max=10)
EVERY = 10  # every 10th frame of the 10 Hz walk: one frame per ~1.2 m


@pytest.fixture(scope='module')
def walk_bag(small_site, tmp_path_factory):
    """Make a bag of every 10th walk frame (original stamps); return it and those CSV rows."""
    rows = list(csv.DictReader((small_site / 'walk' / 'walk.csv').read_text().splitlines()))
    rows = rows[::EVERY]
    folder = tmp_path_factory.mktemp('walk')
    sub = folder / 'walk_sub.csv'
    with open(sub, 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    bag = folder / 'walk_bag'
    images_to_bag(small_site / 'walk', sub, bag, floorplan_frame_from_site(
        small_site / 'site.json'))
    return bag, rows


@pytest.fixture(scope='module')
def walk_report(small_map, walk_bag, tmp_path_factory):
    """Evaluate the walk bag in-process, writing the files to a folder."""
    out = tmp_path_factory.mktemp('walk_eval')
    return evaluate_bag(small_map, walk_bag[0], out, config=FAST), out


def test_errors_agree_with_the_ground_truth_csv(small_site, small_map, walk_bag, walk_report):
    _, rows = walk_bag
    report, _ = walk_report
    site = json.loads((small_site / 'site.json').read_text())
    mpp, height = site['meters_per_pixel'], site['floorplan_height_px']
    assert len(report.samples) == len(rows)
    localizer = Localizer.from_map_dir(small_map, FAST)
    direct_loc, direct_dir = [], []
    for k, (row, sample) in enumerate(zip(rows, report.samples)):
        assert sample.stamp_ns == round(float(row['stamp_s']) * 1e9)
        gt_x, gt_y = float(row['x_px']) * mpp, (height - float(row['y_px'])) * mpp
        if k < 3:  # the estimate is what the localizer says for that image
            res = localizer.localize(small_site / 'walk' / row['image'])
            assert (res.x_m, res.y_m, res.heading_deg) == pytest.approx(
                (sample.x_m, sample.y_m, sample.heading_deg), abs=1e-6)
        if sample.localized:
            direct_loc.append(np.hypot(sample.x_m - gt_x, sample.y_m - gt_y))
            direct_dir.append(heading_difference_deg(sample.heading_deg,
                                                     float(row['heading_deg'])))
            assert sample.location_error_m == pytest.approx(direct_loc[-1], abs=1e-6)
    s = report.summary()
    assert s['localized'] == len(direct_loc)
    assert s['location_error_m']['mean'] == pytest.approx(np.mean(direct_loc), abs=1e-6)
    assert s['location_error_m']['median'] == pytest.approx(np.median(direct_loc), abs=1e-6)
    assert s['location_error_m']['p90'] == pytest.approx(
        np.percentile(direct_loc, 90), abs=1e-6)
    assert s['location_error_ft']['mean'] == pytest.approx(
        np.mean(direct_loc) / 0.3048, abs=1e-5)
    assert s['direction_error_deg']['mean'] == pytest.approx(np.mean(direct_dir), abs=1e-6)
    within = sum(e <= 1.0 for e in direct_loc) / len(rows)
    assert s['within_m'] == pytest.approx(within)
    # and the map localizes the walk: most frames within a metre and a few degrees
    assert s['success_rate'] >= 0.8
    assert s['location_error_m']['median'] < 1.0 and s['direction_error_deg']['median'] < 10.0
    assert {'extract', 'match', 'total'} <= set(report.latency())


def test_files_and_heatmap(walk_report, walk_bag):
    report, out = walk_report
    rows = list(csv.DictReader(open(out / 'samples.csv')))
    assert len(rows) == len(walk_bag[1])
    errors = [float(r['location_error_m']) for r in rows if r['ok'] == 'true']
    assert np.mean(errors) == pytest.approx(report.summary()['location_error_m']['mean'])
    points = list(csv.DictReader(open(out / 'points.csv')))
    assert len(points) == len(rows)  # every walk frame is a place of its own
    png = cv2.imread(str(out / 'heatmap.png'))
    assert png is not None and png.shape[0] > 300 and png.shape[1] > 300
    b, g, r = (png[..., i].astype(int) for i in range(3))
    assert ((np.abs(r - g) > 60) | (np.abs(b - g) > 60)).sum() > 200  # coloured estimates
    assert json.loads((out / 'report.json').read_text())['summary'] == json.loads(
        json.dumps(report.summary()))


def test_cli_on_a_query_set(small_site, small_map, tmp_path, capsys):
    rows = (small_site / 'queries' / 'queries.csv').read_text().splitlines()
    # images are found beside the CSV: write a two-row CSV next to copies of two images
    folder = tmp_path / 'q'
    folder.mkdir()
    for line in rows[1:3]:
        name = line.split(',')[0]
        (folder / name).write_bytes((small_site / 'queries' / name).read_bytes())
    queries = folder / 'two.csv'
    queries.write_text('\n'.join(rows[:3]) + '\n')
    out = tmp_path / 'out'
    assert main(['eval', '--map', str(small_map), '--queries', str(queries), '--out', str(out),
                 '--top-k', '5', '--k-max', '10', '--set', 'k_step=5']) == 0
    text = capsys.readouterr().out
    assert 'frames' in text and 'location error' in text
    assert (out / 'heatmap.png').is_file()
    assert len(list(csv.DictReader(open(out / 'samples.csv')))) == 2


def test_bad_input_is_one_clear_line(small_map, tmp_path, capsys):
    assert main(['eval', '--map', str(small_map), '--bag', str(tmp_path / 'nope'),
                 '--out', str(tmp_path / 'o')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'nope' in err[0]
    assert main(['eval', '--map', str(small_map), '--out', str(tmp_path / 'o')]) == 2
    assert '--bag or --queries' in capsys.readouterr().err
    with pytest.raises(EvalError, match='no floor plan|map.json|not'):
        evaluate_bag(tmp_path, Path(tmp_path / 'nope'))


def test_tracked_poses_are_reported_beside_the_fixes(walk_bag, walk_report):
    """The runtime tracker's poses, per frame, with their own CSV, JSON and heat map."""
    _, rows = walk_bag
    report, out = walk_report
    tracked = report.tracked
    assert tracked is not None and len(tracked.samples) == len(rows)
    raw = {s.stamp_ns: s for s in report.samples}
    for s in tracked.samples:   # a believed pose needs a fix of that frame
        assert not s.localized or raw[s.stamp_ns].localized
    t, r = tracked.summary(), report.summary()
    assert 0 < t['localized'] <= r['localized']
    assert not tracked.samples[0].localized   # a track is believed after two agreeing fixes
    assert t['location_error_m']['median'] < 1.0
    assert t['location_error_m']['max'] <= r['location_error_m']['max'] + 0.5
    written = list(csv.DictReader((out / 'tracked' / 'samples.csv').read_text().splitlines()))
    assert len(written) == len(rows) and (out / 'tracked' / 'heatmap.png').is_file()
    assert json.loads((out / 'report.json').read_text())['tracked_summary']['localized'] == \
        t['localized']
    assert any(line.startswith('tracked poses') for line in report.summary_lines())
