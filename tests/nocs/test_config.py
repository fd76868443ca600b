import pytest

from nocs.config import (NULLABLE_SECTION, list_of, number, one_of, optional, positive,
                         resolve_config)
from nocs.errors import ConfigError, DataError


def test_file_then_overrides(tmp_path):
    defaults = {"a": 1, "b": {"c": 2, "d": [1, 2]}}
    f = tmp_path / "x.yaml"; f.write_text("b:\n  c: 5\n")
    cfg = resolve_config(defaults, str(f), ["a=3", "b.d=[4, 5]"])
    assert cfg == {"a": 3, "b": {"c": 5, "d": [4, 5]}}
    assert defaults["b"]["c"] == 2


def test_unknown_keys_rejected(tmp_path):
    with pytest.raises(ConfigError, match="zz"):
        resolve_config({"a": 1}, None, ["zz=1"])
    f = tmp_path / "x.yaml"; f.write_text("q: 1\n")
    with pytest.raises(ConfigError, match="x.yaml"):
        resolve_config({"a": 1}, str(f))


def test_numbers_are_read_as_numbers_and_checked_against_the_default():
    defaults = {"lr": 1.0e-4, "batch": 2, "on": True, "name": "x", "size": [320, 240]}
    cfg = resolve_config(defaults, None, ["lr=1e-3", "batch=4"])
    assert cfg["lr"] == 0.001 and isinstance(cfg["lr"], float)     # YAML 1.1 reads '1e-3' as text
    assert resolve_config(defaults, None, ["lr=1"])["lr"] == 1.0     # ints accepted for floats
    for bad, expected in (("batch=two", "an integer"), ("batch=2.5", "an integer"),
                          ("lr=abc", "a number"), ("lr=.nan", "a number"), ("on=3", "true or false"),
                          ("size=[1,2.5]", "an integer"), ("name=[1]", "a string")):
        with pytest.raises(ConfigError) as err:
            resolve_config(defaults, None, [bad])
        msg = str(err.value)
        assert bad.split("=")[0] in msg and expected in msg and "command line" in msg and "\n" not in msg


def test_rules_ranges_choices_optional_and_sections(tmp_path):
    defaults = {"optim": {"lr": 1e-4, "batch_size": 2}, "device": "auto", "size": None,
                "augment": {"p": 0.5}}
    rules = {"optim.lr": positive(), "optim.batch_size": positive(integer=True),
             "device": one_of("auto", "cpu"), "size": optional(list_of(number(16, integer=True), length=2)),
             "augment": NULLABLE_SECTION}
    assert resolve_config(defaults, None, ["size=[64,48]", "augment=null"], rules)["augment"] is None
    for bad in ("optim.batch_size=0", "optim.lr=-1", "device=gpu", "size=[8,8]", "augment=3"):
        with pytest.raises(ConfigError, match=bad.split("=")[0]):
            resolve_config(defaults, None, [bad], rules)
    f = tmp_path / "c.yaml"
    f.write_text("optim:\n  lr: 1e6\n  batch_size: 0\n")
    with pytest.raises(ConfigError) as err:   # file values are checked too, and named by file
        resolve_config(defaults, str(f), [], rules)
    assert "c.yaml" in str(err.value) and "optim.batch_size" in str(err.value)


def test_unreadable_files_are_named(tmp_path):
    with pytest.raises(ConfigError, match="missing.yaml"):
        resolve_config({"a": 1}, str(tmp_path / "missing.yaml"))
    f = tmp_path / "broken.yaml"; f.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match="broken.yaml: not valid YAML"):
        resolve_config({"a": 1}, str(f))


def test_the_rerun_check_names_each_differing_key_with_both_values():
    from nocs.config import check_same_settings
    recorded = {"seed": 7, "scenes": 3, "config": {"size": [640, 480], "seed": 7}, "old": None}
    same = {"seed": 7, "scenes": 9, "config": {"size": [640, 480], "seed": 7}}
    check_same_settings("m.json", recorded, same, "made elsewhere", "rerun", ignore=("scenes",))
    other = {"seed": 8, "scenes": 3, "config": {"size": [320, 240], "seed": 8}}
    with pytest.raises(DataError) as err:
        check_same_settings("m.json", recorded, other, "made elsewhere", "rerun", ignore=("scenes",))
    assert str(err.value) == ("m.json: made elsewhere (config.seed 7 there, 8 here, config.size "
                              "[640, 480] there, [320, 240] here, seed 7 there, 8 here): rerun")
    many = {f"k{i}": i for i in range(6)}
    with pytest.raises(DataError, match=r"k3 3 there, None here, and 2 more\): rerun$"):
        check_same_settings("m.json", many, {}, "made elsewhere", "rerun")
