"""One config system: defaults (dict) <- YAML file <- `key=value` overrides (dotted keys).

Every value of the resolved config is checked before anything runs: against the type of its
default (bool, int, float — ints accepted, '1e-3' read as a number —, str, lists of numbers,
nested dicts) and against the package's rules (`Rule` objects keyed by dotted names:
ranges, choices, optional values, lists). A bad value raises ConfigError with one line naming
the key, the value and what is expected.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any, NoReturn

import yaml

from nocs.errors import ConfigError, DataError
from nocs.input_files import read_text
from nocs.type_aliases import StrPath


class DuplicateKeyError(yaml.YAMLError):
    """A mapping of a YAML document names a key twice (PyYAML would keep the last silently)."""


class _UniqueKeyLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses a key given twice in one mapping, naming both lines."""

    def construct_mapping(self, node: Any, deep: bool = False) -> dict[Any, Any]:
        lines: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                first = lines.setdefault(key, key_node.start_mark.line + 1)
            except TypeError:          # an unhashable key: SafeLoader's own error follows
                continue
            if first != key_node.start_mark.line + 1:
                raise DuplicateKeyError(f"duplicate key {key!r} (lines {first} and "
                                        f"{key_node.start_mark.line + 1}): give each key once")
        return super().construct_mapping(node, deep)


def parse_yaml(text: str, origin: StrPath) -> Any:
    """YAML text -> object (safe types only); ConfigError naming `origin` when it is not valid
    YAML or a mapping gives a key twice (with both line numbers)."""
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except DuplicateKeyError as err:
        raise ConfigError(f"{origin}: {err}") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"{origin}: not valid YAML ({' '.join(str(err).split())})") from None


def load_yaml_file(path: StrPath) -> Any:
    """The one reader of YAML files (configs, published numbers): a regular file only (a FIFO is
    refused, not waited on), parsed by parse_yaml. ConfigError naming the file."""
    try:
        text = read_text(path)
    except DataError as err:
        raise ConfigError(f"{err.path}: cannot read ({err.problem})") from None
    return parse_yaml(text, path)


class Rule:
    """A check of one config value: `check(value) -> normalised value`, or ValueError(expected)."""

    def __init__(self, check: Callable[[Any], Any], expected: str) -> None:
        self._check, self.expected = check, expected

    def __call__(self, value: Any) -> Any:
        return self._check(value)


def _number(value: Any, integer: bool = False) -> float | int:
    if isinstance(value, bool):
        raise ValueError
    if isinstance(value, str):
        value = float(value.strip())          # '1e-3', '5' (YAML 1.1 reads '1e-3' as text)
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError
    if integer:
        if float(value) != int(value):
            raise ValueError
        return int(value)
    return float(value)


def number(lo: Any | None = None, hi: Any | None = None, integer: bool = False,
           lo_open: bool = False) -> Rule:
    """A finite number (an integer if `integer`) in [lo, hi] ((lo, hi] if lo_open)."""
    kind = "an integer" if integer else "a number"
    bounds = []
    if lo is not None:
        bounds.append(f"{'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        bounds.append(f"<= {hi:g}")

    def check(value: Any) -> Any:
        v = _number(value, integer)
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise ValueError
        if hi is not None and v > hi:
            raise ValueError
        return v

    return Rule(check, kind + (" " + " and ".join(bounds) if bounds else ""))


def positive(integer: bool = False) -> Rule:
    return number(0, integer=integer, lo_open=True)


def one_of(*options: Any) -> Rule:
    """One of the given values (strings compared as given)."""
    def check(value: Any) -> Any:
        if value not in options:
            raise ValueError
        return value

    return Rule(check, "one of " + ", ".join(map(str, options)))


def text() -> Rule:
    def check(value: Any) -> Any:
        if not isinstance(value, str) or not value.strip():
            raise ValueError
        return value

    return Rule(check, "a non-empty string")


def optional(rule: Rule) -> Rule:
    """None (YAML null) or what `rule` accepts."""
    return Rule(lambda v: None if v is None else rule(v), f"null or {rule.expected}")


def list_of(rule: Rule, length: int | None = None, min_length: int = 0, ordered: bool = False) -> Rule:
    """A list of values each accepted by `rule`; a fixed `length`, or at least `min_length`;
    `ordered`: non-decreasing (a [lo, hi] range)."""
    size = f"{length} " if length else ""
    expected = f"a list of {size}values, each {rule.expected}" + (", lo <= hi" if ordered else "")

    def check(value: Any) -> Any:
        if not isinstance(value, (list, tuple)) or (length and len(value) != length) \
                or len(value) < min_length:
            raise ValueError
        out = [rule(v) for v in value]
        if ordered and any(a > b for a, b in zip(out, out[1:])):
            raise ValueError
        return out

    return Rule(check, expected)


def boolean() -> Rule:
    def check(value: Any) -> Any:
        if not isinstance(value, bool):
            raise ValueError
        return value

    return Rule(check, "true or false")


def rule_from_default(default: Any) -> Rule | None:
    """The check implied by a default value's type (None: anything)."""
    if isinstance(default, bool):
        return boolean()
    if isinstance(default, int):
        return number(integer=True)
    if isinstance(default, float):
        return number()
    if isinstance(default, str):
        return Rule(lambda v: v if isinstance(v, str) else _raise(), "a string")
    if isinstance(default, (list, tuple)) and default and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in default):
        integer = all(isinstance(v, int) for v in default)
        return list_of(number(integer=integer), min_length=1)
    return None


def _raise() -> NoReturn:
    raise ValueError


NULLABLE_SECTION = Rule(lambda v: v, "null or a mapping")
"""Rule for a section (a dict default) that may be switched off with null (e.g. augmentation)."""


def _set_dotted(cfg: dict[str, Any], dotted: str, value: Any, origin: StrPath) -> None:
    keys = dotted.split(".")
    node = cfg
    for k in keys[:-1]:
        if not isinstance(node.get(k), dict):
            raise ConfigError(f"{origin}: unknown config key {dotted!r}")
        node = node[k]
    if keys[-1] not in node:
        raise ConfigError(f"{origin}: unknown config key {dotted!r}")
    node[keys[-1]] = value


def _merge(cfg: dict[str, Any], update: dict[str, Any], origin: StrPath, prefix: str = "") -> None:
    for k, v in update.items():
        key = f"{prefix}{k}"
        if k not in cfg:
            raise ConfigError(f"{origin}: unknown config key {key!r}")
        if isinstance(v, dict) and isinstance(cfg[k], dict):
            _merge(cfg[k], v, origin, key + ".")
        else:
            cfg[k] = v


def check_config(cfg: dict[str, Any], defaults: dict[str, Any], rules: dict[str, Rule] | None = None,
                 origins: dict[str, StrPath] | None = None, prefix: str = "") -> None:
    """Check (and normalise in place) every value of `cfg` against `defaults` and `rules`.

    rules: {dotted key: Rule}; origins: {dotted key: where the value came from} for messages.
    Raises ConfigError on the first bad value.
    """
    rules, origins = rules or {}, origins or {}
    for key, default in defaults.items():
        dotted = prefix + key
        value = cfg[key]
        if isinstance(default, dict) and rules.get(dotted) in (None, NULLABLE_SECTION):
            if value is None and rules.get(dotted) is NULLABLE_SECTION:
                continue
            if not isinstance(value, dict):
                raise ConfigError(f"{origins.get(dotted, 'config')}: {dotted} = {value!r}: expected a mapping")
            check_config(value, default, rules, origins, dotted + ".")
            continue
        rule = rules.get(dotted) or rule_from_default(default)
        if rule is None:
            continue
        try:
            cfg[key] = rule(value)
        except (ValueError, TypeError, OverflowError):
            where = origins.get(dotted, "config")
            raise ConfigError(f"{where}: {dotted} = {value!r}: expected {rule.expected}") from None


def _origins_of(update: dict[str, Any], origin: StrPath, prefix: str, out: dict[str, StrPath]) -> None:
    for k, v in update.items():
        out[prefix + k] = origin
        if isinstance(v, dict):
            _origins_of(v, origin, prefix + k + ".", out)


def resolve_config(defaults: dict[str, Any], path: StrPath | None = None, overrides: Iterable[str] = (),
                   rules: dict[str, Rule] | None = None) -> dict[str, Any]:
    """Return a new, checked dict: defaults, updated by the YAML file at `path`, then by
    'a.b=value' strings (values parsed as YAML: '3' -> 3, '[1,2]' -> [1, 2], '1e-3' -> 0.001).

    Unknown keys and bad values raise ConfigError naming the key and the source; an unreadable
    file raises ConfigError naming the file.
    """
    cfg = copy.deepcopy(defaults)
    origins: dict[str, StrPath] = {}
    if path:
        loaded = load_yaml_file(path) or {}
        if not isinstance(loaded, dict):
            raise ConfigError(f"{path}: a config file must hold a mapping")
        _merge(cfg, loaded, path)
        _origins_of(loaded, path, "", origins)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r}: expected key=value")
        key, text = item.split("=", 1)
        try:
            value = yaml.load(text, Loader=_UniqueKeyLoader)
        except DuplicateKeyError as err:
            raise ConfigError(f"override {item!r}: {err}") from None
        except yaml.YAMLError:
            value = text
        _set_dotted(cfg, key.strip(), value, "command line")
        origins[key.strip()] = "command line"
    check_config(cfg, defaults, rules, origins)
    return cfg


# ----------------------------------------------------------------------------- reruns

def differing_keys(recorded: dict[str, Any], current: dict[str, Any], prefix: str = "") -> list[str]:
    """Sorted dotted keys whose values differ between two nested dicts (a key missing on one
    side counts as None)."""
    out = []
    for k in sorted(set(recorded) | set(current), key=str):
        a, b = recorded.get(k), current.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += differing_keys(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}")
    return out


def _value_at(cfg: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        cfg = cfg.get(part) if isinstance(cfg, dict) else None
    return cfg


def _short(value: Any, limit: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def with_added_defaults(recorded: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """`recorded` (nested dict) with each key it lacks taken from `defaults`: a setting added after
    an output was made holds its default there, where defaults reproduce earlier outputs."""
    out = dict(recorded)
    for k, d in defaults.items():
        if k not in out:
            out[k] = d
        elif isinstance(out[k], dict) and isinstance(d, dict):
            out[k] = with_added_defaults(out[k], d)
    return out


def check_same_settings(path: StrPath, recorded: dict[str, Any], current: dict[str, Any], made: str,
                        advice: str, ignore: Sequence[str] = (),
                        added_defaults: dict[str, Any] | None = None) -> None:
    """The rerun-compatibility check of every resumable command (datagen render's manifest,
    fpc-train's model config): DataError(path, '<made> (<key> <old> there, <new> here, ...):
    <advice>') when the settings an output was made with (`recorded`) differ from this run's
    (`current`), both nested dicts; keys in `ignore` (and below them) are left out. Keys that
    `recorded` lacks take their value from `added_defaults` (settings added since; see
    with_added_defaults)."""
    if added_defaults is not None:
        recorded = with_added_defaults(recorded, added_defaults)
    keys = [k for k in differing_keys(recorded, current)
            if not any(k == i or k.startswith(i + ".") for i in ignore)]
    if not keys:
        return
    detail = ", ".join(f"{k} {_short(_value_at(recorded, k))} there, {_short(_value_at(current, k))} here"
                       for k in keys[:4])
    more = f", and {len(keys) - 4} more" if len(keys) > 4 else ""
    raise DataError(path, f"{made} ({detail}{more}): {advice}")
