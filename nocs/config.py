"""One config system: defaults (dict) <- YAML file <- `key=value` overrides (dotted keys)."""

import copy

import yaml


def _set_dotted(cfg, dotted, value, origin):
    keys = dotted.split(".")
    node = cfg
    for k in keys[:-1]:
        if not isinstance(node.get(k), dict):
            raise KeyError(f"{origin}: unknown config key {dotted!r}")
        node = node[k]
    if keys[-1] not in node:
        raise KeyError(f"{origin}: unknown config key {dotted!r}")
    node[keys[-1]] = value


def _merge(cfg, update, origin, prefix=""):
    for k, v in update.items():
        key = f"{prefix}{k}"
        if k not in cfg:
            raise KeyError(f"{origin}: unknown config key {key!r}")
        if isinstance(v, dict) and isinstance(cfg[k], dict):
            _merge(cfg[k], v, origin, key + ".")
        else:
            cfg[k] = v


def resolve_config(defaults, path=None, overrides=()):
    """Return a new dict: defaults, updated by the YAML file at `path`, then by 'a.b=value' strings.

    Values of overrides are parsed as YAML scalars/lists ('3' -> 3, '[1,2]' -> [1, 2]).
    Unknown keys raise KeyError naming the source.
    """
    cfg = copy.deepcopy(defaults)
    if path:
        with open(path) as f:
            loaded = yaml.safe_load(f) or {}
        if not isinstance(loaded, dict):
            raise ValueError(f"{path}: a config file must hold a mapping")
        _merge(cfg, loaded, path)
    for item in overrides:
        if "=" not in item:
            raise ValueError(f"override {item!r}: expected key=value")
        key, text = item.split("=", 1)
        _set_dotted(cfg, key.strip(), yaml.safe_load(text), "command line")
    return cfg
