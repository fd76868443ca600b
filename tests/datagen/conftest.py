import copy
import os

import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from datagen.config import DEFAULTS  # noqa: E402


@pytest.fixture
def small_cfg():
    """A datagen config for fast tests: 160x120 images, 3 views per scene."""
    cfg = copy.deepcopy(DEFAULTS)
    cfg["image"]["width"], cfg["image"]["height"] = 160, 120
    cfg["scene"]["views"] = 3
    cfg["seed"] = 7
    return cfg
