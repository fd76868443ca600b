import cv2
import numpy as np
import pytest

from nocs.cameras import CAMERA, Intrinsics
from nocs.dataset_io import image_size
from nocs.errors import DataError
from nocs.resize import resize_image, resize_nearest


def test_the_resize_rule_area_when_shrinking_linear_when_enlarging_nearest_for_ids():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
    assert resize_image(rgb, (64, 48)) is rgb and resize_image(rgb, None) is rgb
    np.testing.assert_array_equal(resize_image(rgb, (32, 24)),
                                  cv2.resize(rgb, (32, 24), interpolation=cv2.INTER_AREA))
    np.testing.assert_array_equal(resize_image(rgb, (96, 72)),
                                  cv2.resize(rgb, (96, 72), interpolation=cv2.INTER_LINEAR))
    # the width decides, at factors where AREA and LINEAR differ (not 2x, where they agree): a
    # narrower image (even if taller), and an image as wide or wider (even if less tall than W)
    for size, interp in (((40, 30), cv2.INTER_AREA), ((40, 60), cv2.INTER_AREA),
                         ((80, 60), cv2.INTER_LINEAR), ((64, 30), cv2.INTER_LINEAR)):
        want = cv2.resize(rgb, size, interpolation=interp)
        other = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA + cv2.INTER_LINEAR - interp)
        assert not np.array_equal(want, other)
        np.testing.assert_array_equal(resize_image(rgb, size), want)
    ids = rng.choice(np.array([1, 7, 255], np.uint8), (48, 64))
    assert set(np.unique(resize_nearest(ids, (20, 15)))) <= {1, 7, 255}
    depth = rng.random((48, 64)).astype(np.float32)
    enlarged = resize_nearest(depth, (96, 72))
    assert enlarged.shape == (72, 96) and set(enlarged.ravel()) <= set(depth.ravel())


def test_nearest_centred_samples_pixel_centres_and_the_default_stays_inter_nearest():
    """Training masks keep INTER_NEAREST (floor(u / s)); RGB-D depth frames (centred=True) take
    the source pixel whose centre is nearest the output pixel's (INTER_NEAREST_EXACT)."""
    values = np.arange(6 * 9, dtype=np.float32).reshape(6, 9)
    np.testing.assert_array_equal(resize_nearest(values, (3, 2)),
                                  cv2.resize(values, (3, 2), interpolation=cv2.INTER_NEAREST))
    centred = resize_nearest(values, (3, 2), centred=True)
    # output pixel (x, y) has its centre at source ((x + 0.5) * 3 - 0.5, (y + 0.5) * 3 - 0.5)
    np.testing.assert_array_equal(centred, values[[1, 4]][:, [1, 4, 7]])
    assert not np.array_equal(centred, resize_nearest(values, (3, 2)))
    assert resize_nearest(values, (9, 6), centred=True) is values


def test_intrinsics_at_a_size_are_the_same_object_there_and_rescaled_elsewhere():
    odd = Intrinsics(500.1, 500.3, 0.1 + 0.2, 239.7, 640, 480)     # cx not exact after +0.5 -0.5
    assert odd.at_size(640, 480) is odd
    assert CAMERA.at_size(320, 240) == CAMERA.resized(320, 240)


def test_image_size_none_or_strict(tmp_path):
    path = tmp_path / "a.png"
    cv2.imwrite(str(path), np.zeros((5, 7, 3), np.uint8))
    assert image_size(str(path)) == (7, 5)
    (tmp_path / "bad.png").write_bytes(b"not a png")
    assert image_size(str(tmp_path / "bad.png")) is None
    with pytest.raises(DataError, match="bad.png: unreadable image"):
        image_size(str(tmp_path / "bad.png"), strict=True)
