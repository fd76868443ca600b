"""nocs.cameras: intrinsics texts that state their size, presets at another aspect ratio (square
pixels), and the principal-point check that datagen, fpc-train and fpc-infer share."""

import pytest

from nocs.cameras import (CAMERA, REAL, INTRINSICS_RULE, Intrinsics, check_principal_point,
                          intrinsics_size, parse_intrinsics, preset_at_size, principal_point_inside)


def test_numbers_at_a_stated_size_are_rescaled_exactly_to_that_aspect_ratio():
    assert intrinsics_size("615,615,319.5,239.5@640x480") == (640, 480)
    assert intrinsics_size("615,615,319.5,239.5") is None and intrinsics_size("camera") is None
    assert parse_intrinsics("615,615,319.5,239.5@640x480", 640, 480) == Intrinsics(615, 615, 319.5, 239.5)
    assert parse_intrinsics("615,615,319.5,239.5@640x480", 1280, 960) == Intrinsics(1230, 1230, 639.5, 479.5, 1280, 960)
    assert parse_intrinsics("615,615,319.5,239.5", 1280, 960) == Intrinsics(615, 615, 319.5, 239.5, 1280, 960)
    with pytest.raises(ValueError, match="are for 640x480 images, not 512x512"):
        parse_intrinsics("615,615,319.5,239.5@640x480", 512, 512)
    for bad in ("615,615,319.5,239.5@640", "615,615,319.5@640x480", "615,615,319.5,239.5@0x480"):
        with pytest.raises(ValueError, match="intrinsics"):
            parse_intrinsics(bad, 640, 480)
    INTRINSICS_RULE("100,100,49.5,49.5@100x100")                     # a config value may state a size


def test_a_preset_at_another_aspect_ratio_keeps_its_pixels_and_crops_its_frame():
    assert preset_at_size(CAMERA, 320, 240) == CAMERA.resized(320, 240)   # same aspect: resized
    square = preset_at_size(CAMERA, 512, 512)                            # was fx 462.0, fy 616.0
    assert (square.fx, square.fy, square.cx, square.cy) == (616.0, 616.0, 255.5, 255.5)
    wide = parse_intrinsics("camera", 1280, 720)
    assert (wide.fx, wide.fy, wide.cx, wide.cy) == (1155.0, 1155.0, 639.5, 359.5)
    real = preset_at_size(REAL, 480, 480)                                # REAL's off-centre point moves with the crop
    assert real.fx / real.fy == pytest.approx(REAL.fx / REAL.fy)
    assert real.cx == pytest.approx(REAL.cx - 80) and real.cy == pytest.approx(REAL.cy)


def test_the_principal_point_must_lie_inside_the_image():
    assert principal_point_inside(Intrinsics(100, 100, -0.5, 119.5, 160, 120))
    for cx, cy in ((-0.6, 60), (160, 60), (80, -1), (80, 119.6)):
        k = Intrinsics(100, 100, cx, cy, 160, 120)
        assert not principal_point_inside(k)
        with pytest.raises(ValueError, match=r"--intrinsics .* at 160x120: the principal point lies outside"):
            check_principal_point(k, "--intrinsics")
