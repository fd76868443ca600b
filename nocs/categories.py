"""The category table: ids, names, synsets, symmetry, canonical heading, sizes, generators.

Object frame (NOCS): tight box centred at the origin, diagonal 1, +y up = symmetry axis.
The built-in table `NOCS` holds the six NOCS categories; its column `heading` is this project's
statement of the ShapeNet/NOCS convention (correct it here and nowhere else). A user's table is a
YAML file (`load_table`, `datagen render --categories FILE`); it travels as plain entries (dicts)
in a dataset's manifest, a checkpoint and result pickles (`table_entries` / `table_from_entries`),
where an absent table means the NOCS six.

Symmetry about +y: "none", "continuous", or an integer N >= 2 (N-fold: the object looks the same
after turns of 360/N degrees). `handle`: the mug's rule, the declared symmetry holds only while
the model's "handle" part is hidden in the view (otherwise none). As a label's symmetry order:
0 = continuous, 1 = none, N = N-fold.
"""

import re
from dataclasses import dataclass

import numpy as np

from nocs.errors import ConfigError

SYMMETRY_NONE = "none"
SYMMETRY_CONTINUOUS = "continuous"
SYMMETRY_HANDLE = "continuous_if_handle_hidden"  # the mug's rule as the manifests of NOCS renders spell it

BACKGROUND_ID = 0
DISTRACTOR_CLASS_ID = 0  # class 0 in _meta.txt marks a distractor that is ignored
DEFAULT_DIAGONAL_RANGE_M = (0.10, 0.30)  # a category's box diagonal when its entry gives none
MAX_CATEGORIES = 100
RESERVED_NAMES = ("BG", "mean")          # the background row and the mean row of the AP tables

# One RGB colour per class id (1, 2, ...; cycled past the end): the overlays of fpc-infer and the
# boxes of `datagen preview`.
CLASS_COLORS_RGB = ((255, 200, 0), (0, 200, 255), (255, 0, 255), (0, 255, 120), (255, 120, 0),
                    (160, 120, 255), (255, 80, 80), (120, 255, 255), (200, 255, 0), (255, 160, 200))


@dataclass(frozen=True)
class Category:
    """One category. symmetry: "none" | "continuous" | int N >= 2 (about +y); handle: the mug's
    visibility rule; diagonal_range_m: (lo, hi) box diagonal in metres a render samples;
    generator: name of a procedural generator of datagen (or None: meshes from --meshes only)."""
    id: int
    name: str
    synset: str
    symmetry: str | int
    heading: str = ""
    handle: bool = False
    diagonal_range_m: tuple = DEFAULT_DIAGONAL_RANGE_M
    generator: str | None = None

    def symmetry_order(self, handle_visible=True):
        """0 = continuous, 1 = none, N = N-fold about +y, for an instance whose handle is
        (not) visible."""
        if self.symmetry == SYMMETRY_NONE or (self.handle and handle_visible):
            return 1
        return 0 if self.symmetry == SYMMETRY_CONTINUOUS else int(self.symmetry)

    def entry(self):
        """The table-file form of this category (every field)."""
        return {"id": self.id, "name": self.name, "synset": self.synset, "symmetry": self.symmetry,
                "heading": self.heading, "handle": self.handle,
                "size_range_m": list(self.diagonal_range_m), "generator": self.generator}


class CategoryTable:
    """An ordered set of categories with ids 1..K (K = num_classes)."""

    def __init__(self, categories):
        self.categories = tuple(sorted(categories, key=lambda c: c.id))
        self._by_id = {c.id: c for c in self.categories}
        self._by_name = {c.name: c for c in self.categories} | {c.synset: c for c in self.categories}

    def __eq__(self, other):
        return isinstance(other, CategoryTable) and self.categories == other.categories

    def __hash__(self):
        return hash(self.categories)

    def __repr__(self):
        return f"CategoryTable({', '.join(self.names)})"

    @property
    def num_classes(self):
        """Object classes, background excluded."""
        return len(self.categories)

    @property
    def ids(self):
        return tuple(c.id for c in self.categories)

    @property
    def names(self):
        return tuple(c.name for c in self.categories)

    @property
    def class_names(self):
        """("BG", name of id 1, ...): names indexed by class id."""
        return ("BG",) + self.names

    def by_id(self, class_id):
        """Category of an id in 1..K; KeyError naming the id otherwise."""
        try:
            return self._by_id[int(class_id)]
        except KeyError:
            raise KeyError(f"unknown class id {class_id} (known: 1..{self.num_classes})") from None

    def by_name(self, name):
        """Category of a name ('bottle', ...) or a synset."""
        try:
            return self._by_name[name]
        except (KeyError, TypeError):
            raise KeyError(f"unknown category {name!r} (known: {', '.join(self.names)})") from None

    def symmetry_orders(self, class_ids, handle_visibility):
        """(N,) int64 symmetry orders (0 continuous, 1 none, N N-fold) of instances of the given
        class ids (N,) and handle visibility (N,)."""
        table = np.ones((2, self.num_classes + 1), np.int64)
        for c in self.categories:
            table[0, c.id], table[1, c.id] = c.symmetry_order(False), c.symmetry_order(True)
        hv = (np.asarray(handle_visibility).reshape(-1) != 0).astype(np.int64)
        return table[hv, np.asarray(class_ids, np.int64).reshape(-1)]

    def color_rgb(self, class_id):
        """(r, g, b) 0..255 of a class id (CLASS_COLORS_RGB, cycled)."""
        return CLASS_COLORS_RGB[(int(class_id) - 1) % len(CLASS_COLORS_RGB)]

    def manifest_entries(self):
        """The table as a dataset manifest records it: the NOCS six in the five-key form their
        manifests have always had (so default renders stay byte-identical), others in full."""
        if self == NOCS:
            return [{"id": c.id, "name": c.name, "synset": c.synset,
                     "symmetry": SYMMETRY_HANDLE if c.handle else c.symmetry, "heading": c.heading}
                    for c in self.categories]
        return [c.entry() for c in self.categories]


NOCS = CategoryTable([
    Category(1, "bottle", "02876657", SYMMETRY_CONTINUOUS, "upright, opening at +y",
             diagonal_range_m=(0.20, 0.35), generator="bottle"),
    Category(2, "bowl", "02880940", SYMMETRY_CONTINUOUS, "upright, opening at +y",
             diagonal_range_m=(0.15, 0.25), generator="bowl"),
    Category(3, "camera", "02942699", SYMMETRY_NONE, "lens looks along +z, top at +y",
             diagonal_range_m=(0.12, 0.20), generator="camera"),
    Category(4, "can", "02946921", SYMMETRY_CONTINUOUS, "upright, lid at +y",
             diagonal_range_m=(0.12, 0.20), generator="can"),
    Category(5, "laptop", "03642806", SYMMETRY_NONE,
             "hinge along x at -z, base in the x-z plane, keyboard toward +z, screen rises at -z",
             diagonal_range_m=(0.40, 0.55), generator="laptop"),
    Category(6, "mug", "03797390", SYMMETRY_CONTINUOUS, "upright, opening at +y, handle toward +x",
             handle=True, diagonal_range_m=(0.12, 0.18), generator="mug"),
])
"""The six NOCS categories, the default everywhere. Diagonal ranges chosen for tabletop objects as
in CAMERA: a 0.5 l bottle is about 0.23 m tall; cereal and soup bowls, compact to DSLR cameras,
0.33 l cans to tall 0.5 l cans, 13-15 inch laptops opened, coffee mugs."""

CATEGORIES = NOCS.categories
NUM_CLASSES = NOCS.num_classes          # object classes, background excluded
NUM_CLASSES_WITH_BG = NUM_CLASSES + 1
CLASS_NAMES = NOCS.class_names
SYMMETRY_AXIS = np.array([0.0, 1.0, 0.0])  # in the object frame, for every symmetric category
by_id = NOCS.by_id
by_name = NOCS.by_name


def is_symmetric(class_id, handle_visible=True, table=NOCS):
    """True where evaluation treats the instance as continuously symmetric about +y
    (NOCS: bottle, bowl, can always; mug only when its handle is not visible)."""
    return table.by_id(class_id).symmetry_order(handle_visible) == 0


def symmetry_order(class_id, handle_visible=True, table=NOCS):
    """Order of the instance's symmetry about +y: 0 = continuous, 1 = none (n = n-fold)."""
    return table.by_id(class_id).symmetry_order(handle_visible)


# -- the table file and the entries carried by manifests, checkpoints and results

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_KEYS = ("id", "name", "synset", "symmetry", "heading", "handle", "size_range_m", "generator")


def _check_entry(entry, where, position):
    """One entry (dict) -> Category; ConfigError naming `where` (e.g. 'cats.yaml: categories[2]')."""
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: expected a mapping such as {{name: box, symmetry: 2}}")
    unknown = [k for k in entry if k not in _KEYS]
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(_KEYS)})")
    for key in ("name", "symmetry"):
        if key not in entry:
            raise ConfigError(f"{where}: missing key {key!r}")

    def bad(key, expected):
        return ConfigError(f"{where}.{key} = {entry[key]!r}: expected {expected}")

    name = entry["name"]
    if not isinstance(name, str) or not _NAME.match(name) or name in RESERVED_NAMES:
        raise bad("name", "a name of letters, digits, '_', '-', '.' (no spaces; not BG or mean)")
    symmetry = entry["symmetry"]
    if symmetry == SYMMETRY_HANDLE:                       # the five-key form of NOCS manifests
        symmetry, handle_default = SYMMETRY_CONTINUOUS, True
    else:
        handle_default = False
    if isinstance(symmetry, bool) or not (symmetry in (SYMMETRY_NONE, SYMMETRY_CONTINUOUS) or (
            isinstance(symmetry, int) and 2 <= symmetry <= 360)):
        raise bad("symmetry", "none, continuous or an integer N in 2..360 (N-fold about +y)")
    cid = entry.get("id", position + 1)
    if isinstance(cid, bool) or not isinstance(cid, int) or not 1 <= cid <= MAX_CATEGORIES:
        raise bad("id", f"an integer 1..{MAX_CATEGORIES}")
    synset = entry.get("synset", name)
    if not isinstance(synset, str) or not _NAME.match(synset) or synset in RESERVED_NAMES:
        raise bad("synset", "a name of letters, digits, '_', '-', '.' (no spaces)")
    heading = entry.get("heading", "")
    if not isinstance(heading, str):
        raise bad("heading", "a string (how the category is turned in its frame)")
    handle = entry.get("handle", handle_default)
    if not isinstance(handle, bool):
        raise bad("handle", "true or false")
    if handle and symmetry == SYMMETRY_NONE:
        raise bad("handle", "false for a category without symmetry (the rule only removes one)")
    size = entry.get("size_range_m", list(DEFAULT_DIAGONAL_RANGE_M))
    if not (isinstance(size, (list, tuple)) and len(size) == 2 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in size)
            and 0.001 <= size[0] <= size[1] <= 100):
        raise ConfigError(f"{where}.size_range_m = {size!r}: expected [lo, hi], the box diagonal "
                          "in metres, 0.001 <= lo <= hi <= 100")
    generator = entry.get("generator")
    if generator is not None and (not isinstance(generator, str) or not generator):
        raise bad("generator", "the name of a procedural generator, or null")
    return Category(cid, name, synset, symmetry, heading, handle,
                    (float(size[0]), float(size[1])), generator)


def table_from_entries(entries, origin):
    """A list of entry dicts (the file's `categories`, or what a manifest, checkpoint or result
    carries) -> CategoryTable; ConfigError naming `origin` and the entry. Ids default to the
    position (1, 2, ...) and must be 1..K, each once; names and synsets are unique."""
    if isinstance(entries, (list, tuple)) and list(entries) == NOCS.manifest_entries():
        return NOCS
    if not isinstance(entries, (list, tuple)) or not 1 <= len(entries) <= MAX_CATEGORIES:
        raise ConfigError(f"{origin}: categories: expected a list of 1..{MAX_CATEGORIES} entries "
                          "such as {name: box, symmetry: 2}")
    cats = [_check_entry(e, f"{origin}: categories[{i}]", i) for i, e in enumerate(entries)]
    ids = sorted(c.id for c in cats)
    if ids != list(range(1, len(cats) + 1)):
        raise ConfigError(f"{origin}: categories: ids {ids}: expected 1..{len(cats)}, each once")
    seen: dict[str, str] = {}
    for c in cats:
        for key in dict.fromkeys((c.name, c.synset)):
            if key in seen:
                raise ConfigError(f"{origin}: categories: {key!r} names two categories "
                                  f"({seen[key]} and {c.name}): names and synsets must be unique")
            seen[key] = c.name
    table = CategoryTable(cats)
    return NOCS if table == NOCS else table


def load_table(path):
    """The category table of a YAML file `categories: [{name: ..., symmetry: ...}, ...]`;
    ConfigError naming the file, the entry and the key on anything wrong."""
    from nocs.config import load_yaml_file

    loaded = load_yaml_file(path)
    if not isinstance(loaded, dict) or "categories" not in loaded:
        raise ConfigError(f"{path}: expected a mapping with the key 'categories' (a list of "
                          "{name: ..., symmetry: none | continuous | N})")
    extra = [k for k in loaded if k != "categories"]
    if extra:
        raise ConfigError(f"{path}: unknown key {extra[0]!r} (known: categories)")
    return table_from_entries(loaded["categories"], path)


def table_entries(table):
    """What a checkpoint or result pickle carries: None for the NOCS six (absent = NOCS, so
    default files stay as they were), else the list of full entries."""
    return None if table == NOCS else [c.entry() for c in table.categories]


def carried_table(entries, origin):
    """The inverse of table_entries: None -> NOCS, entries -> their table (ConfigError if bad)."""
    return NOCS if entries is None else table_from_entries(list(entries), origin)
