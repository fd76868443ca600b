import pytest

from nocs.config import resolve_config


def test_file_then_overrides(tmp_path):
    defaults = {"a": 1, "b": {"c": 2, "d": [1, 2]}}
    f = tmp_path / "x.yaml"; f.write_text("b:\n  c: 5\n")
    cfg = resolve_config(defaults, str(f), ["a=3", "b.d=[4, 5]"])
    assert cfg == {"a": 3, "b": {"c": 5, "d": [4, 5]}}
    assert defaults["b"]["c"] == 2


def test_unknown_keys_rejected(tmp_path):
    with pytest.raises(KeyError, match="zz"):
        resolve_config({"a": 1}, None, ["zz=1"])
    f = tmp_path / "x.yaml"; f.write_text("q: 1\n")
    with pytest.raises(KeyError, match="x.yaml"):
        resolve_config({"a": 1}, str(f))
