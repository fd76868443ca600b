"""Dataset reading, dense targets, augmentation and batching for FastPoseCNN training."""

from nocs.label_io import load_view_label
from fastposecnn.data.collate import batch_to, collate
from fastposecnn.data.dataset import NocsViews
from fastposecnn.data.targets import build_targets, instance_list

__all__ = ["NocsViews", "build_targets", "instance_list", "collate", "batch_to", "load_view_label"]
