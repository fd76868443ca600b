"""The category table: the built-in NOCS six, table files and the entries that travel with data."""

import json

import numpy as np
import pytest

from nocs import categories
from nocs.categories import NOCS, carried_table, load_table, table_entries, table_from_entries
from nocs.errors import ConfigError

MINIMAL = """categories:
  - {name: box, symmetry: 2}
  - {name: cup, symmetry: continuous}
  - {name: drill, symmetry: none}
"""


def _file(tmp_path, text):
    path = tmp_path / "cats.yaml"
    path.write_text(text)
    return str(path)


def test_the_minimal_form_works_as_written(tmp_path):
    table = load_table(_file(tmp_path, MINIMAL))
    assert table.names == ("box", "cup", "drill") and table.ids == (1, 2, 3)
    assert table.class_names == ("BG", "box", "cup", "drill")
    box, cup, drill = table.categories
    assert (box.symmetry, cup.symmetry, drill.symmetry) == (2, "continuous", "none")
    assert box.synset == "box" and box.generator is None and not cup.handle
    assert box.diagonal_range_m == categories.DEFAULT_DIAGONAL_RANGE_M
    np.testing.assert_array_equal(table.symmetry_orders([1, 2, 3], [1, 1, 1]), [2, 0, 1])


def test_optional_fields_and_the_handle_rule(tmp_path):
    table = load_table(_file(tmp_path, """categories:
  - {name: nut, symmetry: 6, id: 2, synset: n0001, heading: "flat, axis +y", size_range_m: [0.01, 0.03]}
  - {name: cup, symmetry: continuous, handle: true, id: 1, generator: mug}
"""))
    assert table.names == ("cup", "nut")                    # ordered by id
    cup, nut = table.categories
    assert (nut.synset, nut.heading, nut.diagonal_range_m) == ("n0001", "flat, axis +y", (0.01, 0.03))
    assert table.by_name("n0001") is nut and table.by_id(1) is cup and cup.generator == "mug"
    np.testing.assert_array_equal(table.symmetry_orders([1, 1, 2], [1, 0, 1]), [1, 0, 6])


def test_the_nocs_six_keep_their_semantics_and_manifest_form():
    assert NOCS.names == ("bottle", "bowl", "camera", "can", "laptop", "mug")
    assert categories.CLASS_NAMES == ("BG",) + NOCS.names and categories.NUM_CLASSES == 6
    np.testing.assert_array_equal(NOCS.symmetry_orders([1, 2, 3, 4, 5, 6, 6], [1, 1, 1, 1, 1, 1, 0]),
                                  [0, 0, 1, 0, 1, 1, 0])
    entries = NOCS.manifest_entries()                       # as every NOCS render has recorded it
    assert entries[5] == {"id": 6, "name": "mug", "synset": "03797390",
                          "symmetry": "continuous_if_handle_hidden",
                          "heading": "upright, opening at +y, handle toward +x"}
    assert table_from_entries(json.loads(json.dumps(entries)), "manifest") is NOCS
    assert table_entries(NOCS) is None and carried_table(None, "x") is NOCS


def test_entries_travel_through_json_and_back(tmp_path):
    table = load_table(_file(tmp_path, MINIMAL))
    back = carried_table(json.loads(json.dumps(table_entries(table))), "checkpoint")
    assert back == table and back != NOCS
    assert table_from_entries(json.loads(json.dumps(table.manifest_entries())), "m") == table


@pytest.mark.parametrize("text, words", [
    ("categories:\n  - {name: box}\n", ("categories[0]", "missing key 'symmetry'")),
    ("categories:\n  - {name: box, symmetry: 1}\n", ("categories[0].symmetry = 1", "integer N in 2..360")),
    ("categories:\n  - {name: box, symmetry: twofold}\n", ("categories[0].symmetry", "none, continuous")),
    ("categories:\n  - {name: box, symmetry: true}\n", ("categories[0].symmetry",)),
    ("categories:\n  - {name: 'my box', symmetry: 2}\n", ("categories[0].name", "no spaces")),
    ("categories:\n  - {name: BG, symmetry: 2}\n", ("categories[0].name", "not BG")),
    ("categories:\n  - {name: box, symmetry: 2, colour: red}\n", ("unknown key 'colour'", "known: id")),
    ("categories:\n  - {name: box, symmetry: 2}\n  - {name: box, symmetry: none}\n", ("'box' names two",)),
    ("categories:\n  - {name: a, symmetry: 2, id: 1}\n  - {name: b, symmetry: 2, id: 3}\n", ("ids [1, 3]", "1..2")),
    ("categories:\n  - {name: a, symmetry: 2, size_range_m: [0.3, 0.1]}\n", ("size_range_m", "lo <= hi")),
    ("categories:\n  - {name: a, symmetry: none, handle: true}\n", ("categories[0].handle", "without symmetry")),
    ("categories:\n  - {name: a, symmetry: 2, handle: 1}\n", ("categories[0].handle", "true or false")),
    ("categories:\n  - {name: a, symmetry: 2, id: 0}\n", ("categories[0].id = 0", "1..100")),
    ("categories: []\n", ("categories: expected a list of 1..100",)),
    ("classes:\n  - {name: a, symmetry: 2}\n", ("the key 'categories'",)),
    ("categories:\n  - {name: a, symmetry: 2}\nname: x\n", ("unknown key 'name'",)),
    ("categories:\n  - {name: a, symmetry: 2}\n  - {name: a, symmetry: 2}\n", ("names two",)),
])
def test_bad_tables_name_the_file_the_entry_and_the_key(tmp_path, text, words):
    path = _file(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_table(path)
    message = str(err.value)
    assert path in message and "\n" not in message
    for word in words:
        assert word in message, message
