"""The published numbers (metrics/data/published.yaml): loading and validation."""

import os
from dataclasses import dataclass, field

import yaml

from nocs import categories
from nocs.errors import DataError

PUBLISHED_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "published.yaml")
DATASETS = ("CAMERA25", "REAL275")


@dataclass(frozen=True)
class Published:
    """One method on one dataset: AP in percent, mean and class-wise ({class: {metric: value}})."""
    method: str
    dataset: str
    source: str
    own_evaluation_caveat: bool
    mean: dict
    classes: dict = field(default_factory=dict)

    @property
    def label(self):
        return f"{self.method} ({self.dataset})"

    def value(self, metric, class_name="mean"):
        """AP in percent, or None where the source gives none."""
        table = self.mean if class_name == "mean" else self.classes.get(class_name, {})
        return table.get(metric)


def load_published(path=PUBLISHED_PATH):
    """-> (entries: list of Published, caveat: str). DataError on a malformed file."""
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as err:
        raise DataError(path, f"cannot read published numbers ({err})") from None
    if not isinstance(data, dict) or not isinstance(data.get("entries"), list):
        raise DataError(path, "expected a mapping with a list 'entries'")
    out = []
    for i, e in enumerate(data["entries"]):
        try:
            entry = Published(str(e["method"]), str(e["dataset"]), " ".join(str(e["source"]).split()),
                              bool(e.get("own_evaluation_caveat", False)),
                              {str(k): float(v) for k, v in e["mean"].items()},
                              {str(c): {str(k): float(v) for k, v in m.items()}
                               for c, m in (e.get("classes") or {}).items()})
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            raise DataError(path, f"entry {i}: malformed ({type(err).__name__}: {err})") from None
        unknown = [c for c in entry.classes if c not in categories.CLASS_NAMES[1:]]
        if unknown:
            raise DataError(path, f"entry {i}: unknown class {unknown[0]!r}")
        out.append(entry)
    return out, " ".join(str(data.get("caveat", "")).split())


def published_for(dataset, path=PUBLISHED_PATH):
    """Entries of one dataset ('all' for every one) and the caveat text."""
    entries, caveat = load_published(path)
    if dataset != "all":
        entries = [e for e in entries if e.dataset == dataset]
    return entries, caveat
