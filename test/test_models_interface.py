"""The models interface: registry, data classes, default extractor, MNN matcher, VLAD."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from unav_ros.models import (Features, get_extractor, get_global_descriptor, get_matcher,
                             Matches, ModelError)
from unav_ros.models.mnn import mutual_nearest_neighbours

DATA = Path(__file__).resolve().parents[2] / 'shared' / 'data'
SCANNET = DATA / 'scannet_pairs'


def _scannet_image(name: str, width: int = 320) -> np.ndarray:
    path = SCANNET / name
    if not path.is_file():
        pytest.skip(f'test data missing: {path}')
    image = cv2.imread(str(path))
    return cv2.resize(image, (width, width * image.shape[0] // image.shape[1]),
                      interpolation=cv2.INTER_AREA)


@pytest.fixture(scope='module')
def room_images():
    """Two views of one room and one view of another room, 320 px wide."""
    return [_scannet_image('scene0711_00_frame-001680.jpg'),
            _scannet_image('scene0711_00_frame-001995.jpg'),
            _scannet_image('scene0806_00_frame-000225.jpg')]


@pytest.fixture(scope='module')
def xfeat():
    """Build the default extractor with 512 keypoints."""
    return get_extractor('xfeat', {'max_keypoints': 512})


def test_unknown_name_and_option_are_one_clear_error():
    """Unknown model names and options fail with the valid choices."""
    with pytest.raises(ModelError, match="unknown extractor 'nope'.*xfeat"):
        get_extractor('nope')
    with pytest.raises(ModelError, match='unknown option.*max_keypointz'):
        get_extractor('orb', {'max_keypointz': 10})
    with pytest.raises(ModelError, match='unknown matcher'):
        get_matcher('nope')


def test_missing_weight_file_names_the_file(tmp_path):
    """A missing weight file is one line naming it."""
    missing = tmp_path / 'no_such_xfeat.pt'
    with pytest.raises(ModelError) as err:
        get_extractor('xfeat', {'weights': str(missing)})
    message = str(err.value)
    assert str(missing) in message and 'not found' in message and '\n' not in message


def test_bad_image_is_one_clear_error(xfeat):
    """Images of the wrong dtype or channel count are refused."""
    with pytest.raises(ModelError, match='uint8'):
        xfeat.extract(np.zeros((100, 100), np.float32))
    with pytest.raises(ModelError, match='uint8'):
        xfeat.extract(np.zeros((100, 100, 4), np.uint8))


def test_data_classes_normalise_dtypes():
    """Features and Matches coerce to the documented dtypes."""
    f = Features(np.zeros((3, 2), np.float64), np.ones((3, 8)), [1, 2, 3], (640.0, 360.0))
    assert f.keypoints.dtype == np.float32 and f.descriptors.dtype == np.float32
    assert f.scores.dtype == np.float32 and f.image_size == (640, 360) and len(f) == 3
    m = Matches([[0, 1], [2, 2]], [0.5, 0.25])
    assert m.indices.dtype == np.int64 and m.indices.shape == (2, 2) and len(m) == 2


def test_xfeat_features_are_inside_image_and_unit_norm(xfeat, room_images):
    """Check that XFeat keypoints lie in the image and descriptors are unit vectors."""
    image = room_images[0]
    f = xfeat.extract(image)
    h, w = image.shape[:2]
    assert 100 < len(f) <= 512
    assert f.descriptors.shape == (len(f), 64)
    assert f.image_size == (w, h)
    assert np.all((f.keypoints >= -0.5) & (f.keypoints <= [w - 0.5, h - 0.5]))
    np.testing.assert_allclose(np.linalg.norm(f.descriptors, axis=1), 1.0, atol=1e-4)
    assert xfeat.weights_sha256 and len(xfeat.weights_sha256) == 64
    assert xfeat.name == 'xfeat' and xfeat.conf['max_keypoints'] == 512


def test_xfeat_batch_equals_single_and_gray_equals_bgr(xfeat, room_images):
    """Batched extraction equals one-by-one (in any order); gray input equals BGR."""
    singles = [xfeat.extract(im) for im in room_images[:2]]
    batch = xfeat.extract_batch(room_images[:2])
    for a, b in zip(singles, batch):
        # keypoints of equal score may come in either order: the batch's float sums
        # differ in the last bits (two of 512 swapped places on one CPU)
        ia = np.lexsort((a.keypoints[:, 1].round(2), a.keypoints[:, 0].round(2)))
        ib = np.lexsort((b.keypoints[:, 1].round(2), b.keypoints[:, 0].round(2)))
        np.testing.assert_allclose(a.keypoints[ia], b.keypoints[ib], atol=1e-3)
        np.testing.assert_allclose(a.descriptors[ia], b.descriptors[ib], atol=1e-4)
    gray = xfeat.extract(cv2.cvtColor(room_images[0], cv2.COLOR_BGR2GRAY))
    np.testing.assert_allclose(gray.keypoints, singles[0].keypoints, atol=1e-3)


def test_mnn_recovers_a_permutation_and_applies_thresholds():
    """MNN finds a known permutation; distance and ratio tests filter."""
    rng = np.random.default_rng(0)
    d1 = rng.normal(size=(200, 32)).astype(np.float32)
    perm = rng.permutation(200)
    d0 = d1[perm] + 0.01 * rng.normal(size=(200, 32)).astype(np.float32)
    idx, dist = mutual_nearest_neighbours(d0, d1)
    assert len(idx) == 200
    np.testing.assert_array_equal(idx[:, 1], perm[idx[:, 0]])
    assert np.all(dist < 0.01)
    idx, _ = mutual_nearest_neighbours(d0[:10] + 100.0, d1, max_distance=1.0)
    assert len(idx) == 0
    # a descriptor equidistant to two neighbours fails a 0.8 ratio test
    d1 = np.array([[1, 0], [-1, 0], [0, 5]], np.float32)
    d0 = np.array([[0, 0.01], [0, 5]], np.float32)
    idx, _ = mutual_nearest_neighbours(d0, d1, ratio=0.8)
    np.testing.assert_array_equal(idx, [[1, 2]])


@pytest.mark.parametrize('name', ['orb', 'sift', 'xfeat'])
def test_matches_follow_a_known_translation(name, room_images):
    """Matches between an image and its shifted copy follow the shift."""
    image = room_images[0]
    shifted = np.zeros_like(image)
    shifted[:, 12:] = image[:, :-12]
    extractor = get_extractor(name, {'max_keypoints': 512})
    f0, f1 = extractor.extract(image), extractor.extract(shifted)
    m = get_matcher('mnn').match(f0, f1)
    assert m.indices.dtype == np.int64 and m.scores.dtype == np.float32
    flow = f1.keypoints[m.indices[:, 1]] - f0.keypoints[m.indices[:, 0]]
    # XFeat keypoints sit on a pixel grid after a resize to multiples of 32 and move by a
    # few pixels between shifted images; 4 px separates that from wrong matches.
    good = np.linalg.norm(flow - [12, 0], axis=1) < 4.0
    assert len(m) >= 50 and good.mean() > 0.7, (len(m), good.mean())


def test_vlad_fit_describe_roundtrip_and_retrieval(xfeat, room_images):
    """VLAD is unit-norm, retrieves the same room, survives a state round trip."""
    feats = xfeat.extract_batch(room_images)
    vlad = get_global_descriptor('vlad', {'num_clusters': 16,
                                          'extractor_conf': {'max_keypoints': 512}})
    assert vlad.requires_fit
    with pytest.raises(ModelError, match='not fitted'):
        vlad.describe(room_images[0], feats[0])
    vlad.fit([f.descriptors for f in feats])
    vecs = vlad.describe_batch(room_images, feats)
    assert vecs.shape == (3, 16 * 64) and vecs.dtype == np.float32 == vlad.describe(
        room_images[0]).dtype
    np.testing.assert_allclose(np.linalg.norm(vecs, axis=1), 1.0, atol=1e-5)
    # the same room is nearer than another room
    assert vecs[0] @ vecs[1] > vecs[0] @ vecs[2]
    # without Features it extracts with its own default extractor: same vector
    np.testing.assert_allclose(vlad.describe(room_images[0]), vecs[0], atol=1e-5)
    restored = get_global_descriptor('vlad', {'num_clusters': 16})
    restored.load_state_dict(vlad.state_dict())
    np.testing.assert_allclose(restored.describe(room_images[1], feats[1]), vecs[1], atol=1e-6)
    with pytest.raises(ModelError, match='num_clusters'):
        get_global_descriptor('vlad', {'num_clusters': 8}).load_state_dict(vlad.state_dict())


def test_vlad_pca_whitening_is_unit_norm_and_clamped(xfeat, room_images):
    """VLAD PCA output is unit norm, its size limited by the fit images."""
    feats = xfeat.extract_batch(room_images)
    vlad = get_global_descriptor('vlad', {'num_clusters': 8, 'pca_dim': 64})
    vlad.fit([f.descriptors for f in feats])
    assert vlad.dim == 2  # three fit images allow two principal directions
    vec = vlad.describe(room_images[0], feats[0])
    assert vec.shape == (2,) and abs(np.linalg.norm(vec) - 1) < 1e-5


@pytest.mark.parametrize('name', ['orb', 'sift', 'xfeat'])
def test_an_image_without_corners_gives_empty_features(name):
    """A smooth gradient has no keypoint: (0, D) descriptors, and matching it gives nothing."""
    gradient = np.tile(np.linspace(0, 255, 320).astype(np.uint8)[None, :, None], (240, 1, 3))
    extractor = get_extractor(name)
    f = extractor.extract(gradient)
    assert len(f) == 0 and f.descriptors.shape[0] == 0 and f.scores.shape == (0,)
    assert len(get_matcher('mnn').match(f, f)) == 0
