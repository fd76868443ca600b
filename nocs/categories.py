"""The one category table: ids, names, ShapeNet synsets, symmetry and canonical heading.

Object frame (NOCS): tight box centred at the origin, diagonal 1, +y up = symmetry axis.
The canonical heading of each category (column `heading`) is this project's statement of the
ShapeNet/NOCS convention; correct it here and nowhere else.
"""

from dataclasses import dataclass

import numpy as np

SYMMETRY_NONE = "none"
SYMMETRY_CONTINUOUS = "continuous"
SYMMETRY_HANDLE = "continuous_if_handle_hidden"  # mug: symmetric only when the handle is hidden

BACKGROUND_ID = 0
DISTRACTOR_CLASS_ID = 0  # class 0 in _meta.txt marks a distractor that is ignored


@dataclass(frozen=True)
class Category:
    id: int
    name: str
    synset: str
    symmetry: str
    heading: str


CATEGORIES = (
    Category(1, "bottle", "02876657", SYMMETRY_CONTINUOUS, "upright, opening at +y"),
    Category(2, "bowl", "02880940", SYMMETRY_CONTINUOUS, "upright, opening at +y"),
    Category(3, "camera", "02942699", SYMMETRY_NONE, "lens looks along +z, top at +y"),
    Category(4, "can", "02946921", SYMMETRY_CONTINUOUS, "upright, lid at +y"),
    Category(5, "laptop", "03642806", SYMMETRY_NONE,
             "hinge along x at -z, base in the x-z plane, keyboard toward +z, screen rises at -z"),
    Category(6, "mug", "03797390", SYMMETRY_HANDLE, "upright, opening at +y, handle toward +x"),
)

NUM_CLASSES = len(CATEGORIES)          # object classes, background excluded
NUM_CLASSES_WITH_BG = NUM_CLASSES + 1
CLASS_NAMES = ("BG",) + tuple(c.name for c in CATEGORIES)
SYMMETRY_AXIS = np.array([0.0, 1.0, 0.0])  # in the object frame, for every symmetric category

_BY_ID = {c.id: c for c in CATEGORIES}
_BY_NAME = {c.name: c for c in CATEGORIES}
_BY_SYNSET = {c.synset: c for c in CATEGORIES}


def by_id(class_id):
    """Category of an id in 1..6; KeyError naming the id otherwise."""
    try:
        return _BY_ID[int(class_id)]
    except KeyError:
        raise KeyError(f"unknown class id {class_id} (known: 1..{NUM_CLASSES})") from None


def by_name(name):
    """Category of a name ('bottle', ...) or a ShapeNet synset id."""
    if name in _BY_NAME:
        return _BY_NAME[name]
    if name in _BY_SYNSET:
        return _BY_SYNSET[name]
    raise KeyError(f"unknown category {name!r} (known: {', '.join(_BY_NAME)})")


def is_symmetric(class_id, handle_visible=True):
    """True where evaluation treats the instance as continuously symmetric about +y.

    bottle, bowl, can always; mug only when its handle is not visible.
    """
    sym = by_id(class_id).symmetry
    return sym == SYMMETRY_CONTINUOUS or (sym == SYMMETRY_HANDLE and not handle_visible)


def symmetry_order(class_id, handle_visible=True):
    """Order of the instance's symmetry about +y: 0 = continuous, 1 = none (n = n-fold)."""
    return 0 if is_symmetric(class_id, handle_visible) else 1
