import warnings

import pytest

from nocs.errors import SkippedInput, exit_on_data_error
from nocs.load_cache import LoadCache


def test_least_recently_used_values_are_dropped_first():
    cache = LoadCache(2)
    cache.put("a", 1)
    cache.put("b", 2)
    assert cache.get("a") == 1          # a is now the most recent
    cache.put("c", 3)
    assert "b" not in cache and cache.get("a") == 1 and cache.get("c") == 3
    assert cache.get("b") is None


def test_a_skipped_key_is_remembered_and_warned_once():
    cache = LoadCache(1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cache.skip("x.obj", "no triangles", "skipping mesh x.obj: no triangles")
    assert cache.skipped == {"x.obj": "no triangles"} and "x.obj" not in cache
    assert [(w.category, str(w.message)) for w in caught] == [(SkippedInput, "skipping mesh x.obj: no triangles")]


def test_inside_a_command_a_skipped_input_is_one_line_and_other_warnings_unchanged(capsys):
    @exit_on_data_error
    def main():
        LoadCache(1).skip(3, "no plane", "skipping RGB-D frame f.png: no plane")
        warnings.warn("other", DeprecationWarning)
        return 0

    with pytest.warns(DeprecationWarning, match="other") as caught:   # the usual handling
        assert main() == 0
    assert [w.category for w in caught] == [DeprecationWarning]
    assert capsys.readouterr().err == "warning: skipping RGB-D frame f.png: no plane\n"
    with pytest.warns(SkippedInput):                 # outside a command: a plain warning again
        LoadCache(1).skip(1, "p", "m")
