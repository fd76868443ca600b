"""The built-in photos' one split: held-out and training disjoint, stable, and training
backgrounds drawn only from the training half."""

import numpy as np

from datagen.scene.backgrounds import BackgroundSource
from datagen.scene.photo_sets import HELDOUT_PHOTOS, PHOTOS, TRAINING_PHOTOS, load_photo, photo_set


def test_the_split_is_disjoint_complete_and_fixed():
    assert set(HELDOUT_PHOTOS).isdisjoint(TRAINING_PHOTOS)
    assert set(HELDOUT_PHOTOS) | set(TRAINING_PHOTOS) == set(PHOTOS)
    # fixed: changing it would let a training pool see a photo the benchmark judged on
    assert HELDOUT_PHOTOS == ("astronaut", "coins", "gravel", "horse", "rocket", "stereo_motorcycle")
    assert TRAINING_PHOTOS == ("brick", "chelsea", "clock", "grass", "hubble_deep_field", "retina",
                               "text", "grace_hopper")
    assert "stereo_motorcycle" in photo_set("heldout")        # the real capture's own photo
    assert not {"camera", "coffee"} & set(PHOTOS)             # they show a camera and a mug


def test_every_photo_loads_from_its_package_as_rgb():
    for name in PHOTOS:
        image = load_photo(name)
        assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3
        assert min(image.shape[:2]) >= 150 and image.std() > 5


def test_training_backgrounds_are_crops_of_training_photos_only():
    import pytest
    source = BackgroundSource(64, 48, photos="training")
    assert source.photos == TRAINING_PHOTOS
    rng = np.random.default_rng(0)
    for _ in range(10):
        state = rng.bit_generator.state
        crop = source.sample(rng)
        rng_copy = np.random.default_rng(0)
        rng_copy.bit_generator.state = state
        name = TRAINING_PHOTOS[int(rng_copy.integers(len(TRAINING_PHOTOS)))]
        assert crop.shape == (48, 64, 3) and crop.dtype == np.uint8
        # the crop's colours are those of that training photo (area shrinking keeps the range)
        photo = load_photo(name).reshape(-1, 3)
        assert (crop.reshape(-1, 3).min(0) >= photo.min(0)).all() and (crop.reshape(-1, 3).max(0) <= photo.max(0)).all()
    with pytest.raises(KeyError, match="heldout"):
        BackgroundSource(64, 48, photos="nope")
