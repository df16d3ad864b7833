"""unav bag from-images: image folder + ground-truth CSV -> a bag with frames and poses."""

import csv
import json

import cv2
import numpy as np
import pytest
from unav_ros.bag import bag_info, iter_frames, read_bag, read_ground_truth
from unav_ros.cli import main
from unav_ros.geometry import heading_difference_deg

CSV = """image,stamp_s,x_px,y_px,heading_deg,fov_deg
f0.png,1734220800.0,100,50,0,60
f1.png,1734220800.100000001,110.5,52,90,70
f2.png,1734220800.2,120,60,225,80
"""
STAMPS_NS = [1734220800_000000000, 1734220800_100000001, 1734220800_200000000]


@pytest.fixture
def walk(tmp_path):
    """Three small random frames, their CSV and a site.json (0.025 m/px, 800x400 plan)."""
    images = tmp_path / 'walk'
    images.mkdir()
    rng = np.random.default_rng(3)
    frames = []
    for k in range(3):
        frame = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
        cv2.imwrite(str(images / f'f{k}.png'), frame)
        frames.append(frame)
    (images / 'walk.csv').write_text(CSV)
    site = tmp_path / 'site.json'
    site.write_text(json.dumps({'meters_per_pixel': 0.025, 'floorplan_size': [800, 400]}))
    return images, site, frames


def _make(images, out, *extra):
    return main(['bag', 'from-images', '--images', str(images), '--ground-truth',
                 str(images / 'walk.csv'), '--out', str(out), *extra])


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_frames_and_poses_match_the_csv(walk, tmp_path, storage):
    images, site, frames = walk
    bag = tmp_path / 'walk_bag'
    assert _make(images, bag, '--site', str(site), '--storage', storage) == 0
    messages = list(read_bag(bag))
    assert [m.topic for m in messages] == ['image_raw', 'unav/ground_truth'] * 3
    assert [m.stamp_ns for m in messages] == [s for s in STAMPS_NS for _ in range(2)]
    for k, (image_msg, pose_msg) in enumerate(zip(messages[::2], messages[1::2])):
        img, pose = image_msg.msg, pose_msg.msg
        assert (img.encoding, img.width, img.height, img.step) == ('bgr8', 32, 24, 96)
        assert img.header.frame_id == 'camera'
        stamp = (img.header.stamp.sec, img.header.stamp.nanosec)
        assert stamp == divmod(STAMPS_NS[k], 10**9)
        assert (pose.header.stamp.sec, pose.header.stamp.nanosec) == stamp
        assert pose.header.frame_id == 'map'
        np.testing.assert_array_equal(
            np.frombuffer(bytes(img.data), np.uint8).reshape(24, 32, 3), frames[k])
    # row f1 by hand: x = 110.5 px * 0.025 = 2.7625 m, y = (400 - 52) px * 0.025 = 8.7 m;
    # heading 90 deg (clockwise, towards +y_px = down the plan) is yaw -90 deg (REP-103),
    # quaternion (0, 0, -sin 45deg, cos 45deg)
    p = messages[3].msg.pose
    assert (p.position.x, p.position.y, p.position.z) == pytest.approx((2.7625, 8.7, 0.0))
    q = p.orientation
    assert (q.x, q.y, q.z, q.w) == pytest.approx((0, 0, -0.70710678, 0.70710678))
    # row f2: heading 225 deg is yaw +135 deg: quaternion z = sin 67.5deg, w = cos 67.5deg
    q = messages[5].msg.pose.orientation
    assert (q.z, q.w) == pytest.approx((0.92387953, 0.38268343))
    # the in-process evaluation API gives the same, in metres and headings
    truth = read_ground_truth(bag)
    assert [t.stamp_ns for t in truth] == STAMPS_NS
    assert truth[2].heading_deg == pytest.approx(225.0)
    assert (truth[0].x_m, truth[0].y_m, truth[0].yaw) == pytest.approx((2.5, 8.75, 0.0))
    decoded = list(iter_frames(bag))
    assert [f.stamp_ns for f in decoded] == STAMPS_NS
    np.testing.assert_array_equal(decoded[2].image, frames[2])


def test_rate_restamps_and_scale_arguments(walk, tmp_path):
    images, _, _ = walk
    bag = tmp_path / 'at_4hz'
    assert _make(images, bag, '--rate', '4', '--meters-per-pixel', '0.05',
                 '--floorplan-height', '100') == 0
    truth = read_ground_truth(bag)
    assert [t.stamp_ns for t in truth] == [0, 250_000_000, 500_000_000]
    # row f0: (100 px * 0.05, (100 - 50) px * 0.05) = (5.0, 2.5) m
    assert (truth[0].x_m, truth[0].y_m) == pytest.approx((5.0, 2.5))
    image_stamps = [m.stamp_ns for m in read_bag(bag, ['image_raw'])]
    assert image_stamps == [0, 250_000_000, 500_000_000]


def test_site_height_from_the_floorplan_image(walk, tmp_path):
    images, site, _ = walk
    site.write_text(json.dumps({'meters_per_pixel': 0.1}))
    cv2.imwrite(str(tmp_path / 'floorplan.png'), np.full((300, 500), 255, np.uint8))
    assert _make(images, tmp_path / 'b', '--site', str(site)) == 0
    assert bag_info(tmp_path / 'b').storage == 'mcap'  # the default storage, as Jazzy's
    # row f0: y = (300 - 50) px * 0.1 m/px
    assert read_ground_truth(tmp_path / 'b')[0].y_m == pytest.approx(25.0)


@pytest.mark.parametrize('csv_text, expected', [
    ('image,stamp_s,x_px,heading_deg\nf0.png,0,1,0\n', 'missing column(s) y_px'),
    ('image,stamp_s,x_px,y_px,heading_deg\nf0.png,0,1,nan,0\n', ':2: bad y_px'),
    ('image,stamp_s,x_px,y_px,heading_deg\nf0.png,1,1,1,0\nf1.png,0.5,1,1,0\n',
     ':3: stamp_s goes backwards'),
    ('image,stamp_s,x_px,y_px,heading_deg\nnope.png,0,1,1,0\n', "image 'nope.png' is not in"),
])
def test_bad_input_is_one_clear_error(walk, tmp_path, caplog, csv_text, expected):
    images, site, _ = walk
    (images / 'walk.csv').write_text(csv_text)
    out = tmp_path / 'bad'
    assert _make(images, out, '--site', str(site)) == 2
    errors = [r.getMessage() for r in caplog.records if r.levelname == 'ERROR']
    assert len(errors) == 1 and expected in errors[0] and 'walk.csv' in errors[0], errors
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith('.')] == []


def test_an_existing_bag_is_never_overwritten(walk, tmp_path, caplog):
    images, site, _ = walk
    out = tmp_path / 'b'
    assert _make(images, out, '--site', str(site)) == 0
    before = sorted(p.name for p in out.iterdir())
    assert _make(images, out, '--site', str(site)) == 2
    assert 'exists already' in caplog.text
    assert sorted(p.name for p in out.iterdir()) == before
    assert len(list(read_bag(out))) == 6


def test_the_synthetic_walk_becomes_a_bag(small_site, tmp_path):
    # the first 20 frames of the synthetic building's walk (issue 3's walk.csv and site.json)
    lines = (small_site / 'walk' / 'walk.csv').read_text().splitlines()
    walk_csv = tmp_path / 'walk20.csv'
    walk_csv.write_text('\n'.join(lines[:21]) + '\n')
    out = tmp_path / 'sim_walk'
    assert main(['bag', 'from-images', '--images', str(small_site / 'walk'), '--ground-truth',
                 str(walk_csv), '--site', str(small_site / 'site.json'), '--out', str(out)]) == 0
    with open(walk_csv, newline='') as f:
        rows = list(csv.DictReader(f))
    truth = read_ground_truth(out)
    assert len(truth) == 20
    for pose, row in zip(truth, rows):
        assert pose.stamp_ns == round(float(row['stamp_s']) * 1e9)
        # the generator's own metres (x_m, y_m columns; both CSV columns are rounded)
        assert (pose.x_m, pose.y_m) == pytest.approx((float(row['x_m']), float(row['y_m'])),
                                                     abs=2e-3)
        assert heading_difference_deg(pose.heading_deg, float(row['heading_deg'])) < 1e-6
    frames = list(iter_frames(out))
    assert [f.stamp_ns for f in frames] == [p.stamp_ns for p in truth]
    first = cv2.imread(str(small_site / 'walk' / rows[0]['image']))
    assert frames[0].image.shape == (int(rows[0]['height']), int(rows[0]['width']), 3)
    np.testing.assert_array_equal(frames[0].image, first)
