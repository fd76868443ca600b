"""Defaults of fastposecnn (one commented tree), the rules their values must meet, and the one
translation of a resolved config into keyword arguments (model, decoding, loss, validation).

    fpc-train --config configs/train/<recipe>.yaml key=value ...   -> TRAIN, checked by TRAIN_RULES
    fpc-infer --decode-config FILE --set key=value ...              -> DECODE, checked by DECODE_RULES

Imports nothing heavy (no torch): the network, the post-processing and the losses take their
keyword defaults from here.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from nocs import categories
from nocs.cameras import INTRINSICS_RULE
from nocs.limits import check_image_size, check_memory_estimate
from nocs.errors import DataError
from nocs.metric_names import HEADLINES
from nocs.config import (NULLABLE_SECTION, Rule, boolean, list_of, number, one_of, optional, positive,
                         resolve_config, text)
from nocs.type_aliases import StrPath

MODEL = {
    "backbone": "resnet18",            # resnet18 | resnet34 | mobilenet_v2 (torchvision names)
    "num_classes": categories.NUM_CLASSES_WITH_BG,  # C, background included (fpc-train: from the
                                       # training set's category table, its K classes + 1)
    "pyramid_channels": 64,            # FPN lateral width (the paper: 256)
    "segmentation_channels": 32,       # decoder output width (the paper: 128)
    "separable": True,                 # depthwise-separable 3x3 convs in the decoders
    "dropout": 0.2,                    # Dropout2d before the heads
    "pad_multiple": 32,                # inputs are padded to a multiple of this
    "depth": "metric",                 # metric: log t_z; canonical: log t_z f_c / f (any camera)
    "canonical_focal_px": 150.0,       # f_c, the canonical camera's focal length at the input
    "nocs_head": False,                # a fifth decoder: the NOCS map (poses from geometry,
                                       # decode.pose_from: nocs); training needs each view's _coord.png
}
# what a checkpoint made before a model key existed was built with
MODEL_BEFORE = {"depth": "metric", "canonical_focal_px": MODEL["canonical_focal_px"], "nocs_head": False}

DECODE: dict[str, Any] = {
    "min_area": None,                  # pixels at the processed size; smaller components are
                                       # dropped; null = the checkpoint's val.min_instance_area
                                       # (what it was validated with), else 64
    "num_hypotheses": 128,             # voting hypotheses (pixel pairs) per instance
    "num_voters": 256,                 # pixels per instance that score the hypotheses
    "cos_threshold": 0.99,             # inlier: cos(angle(d_p, h - p)) >= this
    "min_score": None,                 # detections below this mean class probability are dropped;
                                       # null = the checkpoint's extra.min_score for --images,
                                       # 0 for --dataset (scored) runs
    "seed": 0,                         # voting's random generator (per decode call)
    "masks": True,                     # return (M, H, W) instance masks
    "pose_from": None,                 # heads: rotation, translation and size from the heads
                                       # (--depth: translation from the depth); nocs (a checkpoint
                                       # with a NOCS head): from the NOCS map by geometry, Umeyama +
                                       # RANSAC against the depth points with --depth, else PnP +
                                       # RANSAC with the size head's size; null = the checkpoint's
                                       # extra.pose_from for the mode (rgb / rgbd), else heads
    "support_plane": None,             # the upright-on-a-table prior (postprocess/support_plane.py):
                                       # none; snap: an up axis within max_snap_deg of the support
                                       # plane's normal (--depth: the plane fitted to the depth, else
                                       # the detections' consensus up) snapped onto it, yaw kept;
                                       # null = SUPPORT_PLANE_DEFAULT for the mode
    "max_snap_deg": 30.0,              # degrees: the largest up-axis tilt snapped
    "laptop_yaw": None,                # a snapped laptop's yaw with --depth (postprocess/screen_yaw.py):
                                       # none: the network's; screen: from the plane of its screen's
                                       # depth points; null = LAPTOP_YAW_DEFAULT for the mode
}
POSE_FROM = ("heads", "nocs")
SUPPORT_PLANE = ("none", "snap")
SUPPORT_PLANE_DEFAULT = {"rgb": "none", "rgbd": "snap"}   # per modality (bench_rgbd.py chose)
LAPTOP_YAW = ("none", "screen")
LAPTOP_YAW_DEFAULT = {"rgb": "none", "rgbd": "screen"}    # per modality (bench_rgbd.py chose)

DECODE_FALLBACK: dict[str, Any] = {"min_area": 64, "min_score": 0.0, "pose_from": "heads"}   # where neither the user nor the checkpoint says

LOSS_WEIGHTS = {"mask_ce": 1.0, "mask_focal": 1.0, "quaternion": 0.1, "xy_voted": 0.01,
                "xy_dense": 0.1, "log_z": 0.1, "sizes_m": 0.1,
                "nocs": 1.0}                   # the NOCS map's (model.nocs_head only)

AUGMENT = {
    "brightness": 0.25, "contrast": 0.25, "saturation": 0.25,  # factors in [1 - a, 1 + a]
    "hue_deg": 8.0,                    # hue shift in [-hue_deg, hue_deg]
    "blur_prob": 0.3, "blur_sigma_px": [0.3, 1.2],
    "noise_prob": 0.5, "noise_std": [2.0, 8.0],                # Gaussian noise, grey levels
}

TRAIN: dict[str, Any] = {
    "seed": 0,
    "output_dir": "out/train",
    "device": "auto",                  # auto | cpu | cuda | cuda:N (fastposecnn.device; auto: cuda
                                       # where torch sees one, else cpu, said in one line)
    "amp": "bf16",                     # autocast dtype on CUDA: bf16 | fp16 | none (CPU: fp32)
    "deterministic": True,             # deterministic algorithms on CPU
    "threads": None,                   # torch CPU threads (None: torch's default, one per core)
    "data": {
        "train": None,                 # NOCS-layout folder (required)
        "val": None,                   # held-out folder validated in-process (optional)
        "size": [320, 240],            # [W, H] the views are resized to; null = as stored
        "crop": None,                  # [W, H] random crop of the resized view (null = whole view)
        "zoom": None,                  # [lo, hi] >= 1: random enlargement then a window of the
                                       # training size (other focal lengths); null = none
        "intrinsics": None,            # of the stored images: camera | real | fx,fy,cx,cy;
                                       # null = the folder's manifest, else camera
        "augment": dict(AUGMENT),      # photometric parameters; null = no augmentation
        "workers": 2,                  # loader processes
        "skip_bad": False,             # leave out unreadable views (counted) instead of stopping
        "max_train_views": None,       # use the first n views only (quick runs)
        "max_val_views": None,
    },
    "model": dict(MODEL),
    "backbone_weights": None,          # encoder start: null (random), imagenet (the packaged
                                       # file, mobilenet_v2) or a torchvision state dict (.pth)
    "init_weights": None,              # a FastPoseCNN checkpoint (.pt) of the same model config
                                       # whose weights start the run (fine-tuning); null = none
    "optim": {
        "batch_size": 2,
        "lr": 1.0e-4,                  # RAdam
        "weight_decay": 3.0e-4,
        "grad_clip_norm": 10.0,
        "lr_schedule": "plateau",      # plateau: ReduceLROnPlateau on the validation loss;
                                       # cosine: warm-up then cosine decay over each stage
        "warmup_steps": 0,             # cosine only
        "plateau_factor": 0.25,
        "plateau_patience": 3,         # validations without improvement
        "min_lr": 1.0e-7,
    },
    "divergence": {                    # the run stops (exit 3; the last good checkpoint kept) at a
                                       # step with a non-finite loss or gradient, or where
        "loss_factor": 100.0,          # the loss is over this x the stage's first loss or x the
        "window_steps": 50,            # median loss of the stage's previous window_steps steps,
        "max_grad_norm": 1.0e6,        # or the gradient norm (before clipping) is over this;
    },                                 # null: no such bound (fastposecnn.training.divergence)
    "schedule": {
        "stage1_epochs": 50.0,         # mask branch only (pose heads frozen, no voting)
        "stage2_epochs": 50.0,         # the whole model
        "stage1_steps": None,          # explicit step counts override the epochs
        "stage2_steps": None,
        "log_every_steps": 20,
        "val_every_steps": 1000,       # also at each stage's end
        "ckpt_every_steps": 500,
        "stop_at_step": None,          # stop (checkpointed, resumable with --resume) after this
    },
    "loss": {
        "weights": dict(LOSS_WEIGHTS),
        "focal_alpha": 0.5, "focal_gamma": 2.0,
        "quaternion_eps": 0.1,         # SymQuaternion's eps
        "nocs_symmetry_steps": 12,     # NOCS map loss: rotations about y a continuous symmetry
                                       # is minimised over (n-fold: its n)
        "match_min_iou": 0.0,          # GT-prediction pairs at or below this 2-D IoU ...
        "unmatched_use_gt": True,      # ... use the GT mask instead (else are left out)
        "min_instance_area": 10,       # predicted components smaller than this are ignored
    },
    "val": {
        "min_instance_area": 20,       # decoding during validation
        "num_hypotheses": 256,
        "metrics": ["3D25", "3D50", "5°5cm", "10°5cm", "10°10cm"],  # logged (metrics.evaluate names)
        "best_metric": "mean",         # one of `metrics`, or the mean of them, picks best.pt
    },
}

DEVICE_CHOICES = "auto, cpu, cuda or cuda:N"


def device_name(value: Any) -> str:
    """'auto' | 'cpu' | 'cuda' | 'cuda:N' (N >= 0) as given, else ValueError: the grammar of
    --device and the `device` key (whether it is served here: fastposecnn.device)."""
    if value in ("auto", "cpu", "cuda"):
        return value
    kind, _, index = value.partition(":") if isinstance(value, str) else ("", "", "")
    if kind != "cuda" or not index.isdigit() or index != str(int(index)):
        raise ValueError(f"{value!r}: expected {DEVICE_CHOICES}")
    return value


DEVICE_RULE = Rule(device_name, DEVICE_CHOICES)

_SIZE = optional(list_of(number(16, integer=True), length=2))
_FRACTION = number(0, 1)
_PAIR = list_of(number(0), length=2, ordered=True)

MODEL_RULES = {
    "backbone": one_of("resnet18", "resnet34", "mobilenet_v2"),
    "num_classes": number(2, categories.MAX_CATEGORIES + 1, integer=True),
    "pyramid_channels": positive(integer=True), "segmentation_channels": positive(integer=True),
    "dropout": number(0, 1, lo_open=False), "pad_multiple": positive(integer=True),
    "depth": one_of("metric", "canonical"), "canonical_focal_px": positive(), "nocs_head": boolean(),
}
DECODE_RULES = {
    "min_area": optional(number(1, integer=True)), "num_hypotheses": positive(integer=True),
    "num_voters": positive(integer=True), "cos_threshold": number(0, 1), "min_score": optional(_FRACTION),
    "seed": number(0, integer=True), "pose_from": optional(one_of(*POSE_FROM)),
    "support_plane": optional(one_of(*SUPPORT_PLANE)), "max_snap_deg": number(0, 90),
    "laptop_yaw": optional(one_of(*LAPTOP_YAW)),
}
# decode settings that act after decode() (on its detections), not passed to it
AFTER_DECODE = ("pose_from", "support_plane", "max_snap_deg", "laptop_yaw")
TRAIN_RULES = {
    "seed": number(0, integer=True), "output_dir": text(),
    "device": DEVICE_RULE, "amp": one_of("bf16", "fp16", "none"),
    "threads": optional(positive(integer=True)),
    "data.train": optional(text()), "data.val": optional(text()),
    "data.size": _SIZE, "data.crop": _SIZE,
    "data.zoom": optional(list_of(number(1), length=2, ordered=True)), "data.intrinsics": optional(INTRINSICS_RULE),
    "data.augment": NULLABLE_SECTION, "data.augment.blur_sigma_px": _PAIR,
    "data.augment.noise_std": _PAIR, "data.augment.blur_prob": _FRACTION,
    "data.augment.noise_prob": _FRACTION, "data.workers": number(0, integer=True),
    "data.max_train_views": optional(positive(integer=True)),
    "data.max_val_views": optional(positive(integer=True)),
    **{f"model.{k}": v for k, v in MODEL_RULES.items()},
    "backbone_weights": optional(text()), "init_weights": optional(text()),
    "optim.batch_size": positive(integer=True), "optim.lr": positive(),
    "optim.weight_decay": number(0), "optim.grad_clip_norm": positive(),
    "optim.lr_schedule": one_of("plateau", "cosine"), "optim.warmup_steps": number(0, integer=True),
    "optim.plateau_factor": number(0, 1, lo_open=True), "optim.plateau_patience": number(0, integer=True),
    "optim.min_lr": number(0),
    "divergence.loss_factor": optional(number(1, lo_open=True)),
    "divergence.window_steps": positive(integer=True),
    "divergence.max_grad_norm": optional(positive()),
    "schedule.stage1_epochs": number(0), "schedule.stage2_epochs": number(0),
    "schedule.stage1_steps": optional(number(0, integer=True)),
    "schedule.stage2_steps": optional(number(0, integer=True)),
    "schedule.log_every_steps": positive(integer=True), "schedule.val_every_steps": positive(integer=True),
    "schedule.ckpt_every_steps": positive(integer=True),
    "schedule.stop_at_step": optional(positive(integer=True)),
    **{f"loss.weights.{k}": number(0) for k in LOSS_WEIGHTS},
    "loss.focal_alpha": _FRACTION, "loss.focal_gamma": number(0), "loss.quaternion_eps": positive(),
    "loss.nocs_symmetry_steps": positive(integer=True),
    "loss.match_min_iou": _FRACTION, "loss.min_instance_area": number(1, integer=True),
    "val.min_instance_area": number(1, integer=True), "val.num_hypotheses": positive(integer=True),
    "val.metrics": list_of(one_of(*HEADLINES), min_length=1),
    "val.best_metric": one_of("mean", *HEADLINES),
}


# Memory per pixel of one image (ResNet18 at the default widths, float32 on a CPU; measured
# 2026-12-17 at 320x240 and 640x480 with getrusage: 410-650 B/px inference, 1350-1900 B/px a
# training step's forward + backward). The lower ends make the estimates lower bounds.
INFER_BYTES_PER_PX = 400
TRAIN_BYTES_PER_PX = 1300
VOTING_BYTES_PER_PAIR = 20   # (hypothesis, voter) cell of voting: five float32 temporaries


def check_voting_memory(num_hypotheses: int, num_voters: int, what: str = "num_hypotheses x num_voters") -> None:
    """DataError before any work when voting one instance would exhaust memory."""
    check_memory_estimate(f"{what} = {num_hypotheses} x {num_voters}",
                          VOTING_BYTES_PER_PAIR * num_hypotheses * num_voters)


def check_network_memory(what: str, width: int, height: int, images: int, bytes_per_px: int) -> None:
    """DataError before any work when `images` images of width x height would not fit: the size
    bound of nocs.limits, then the memory estimate; `what` names the values in the message."""
    check_image_size(what, width, height)
    check_memory_estimate(what, bytes_per_px * width * height * images)


def check_train_memory(cfg: Mapping[str, Any], stored_wh: Sequence[int]) -> None:
    """The training step's bound: optim.batch_size views at data.crop, data.size or (null) the
    stored size `stored_wh`; and voting during validation."""
    w, h = cfg["data"]["crop"] or cfg["data"]["size"] or stored_wh
    batch = cfg["optim"]["batch_size"]
    check_image_size("data.size", *stored_wh)
    check_network_memory(f"optim.batch_size = {batch} views of {w}x{h}", w, h, batch, TRAIN_BYTES_PER_PX)
    check_voting_memory(cfg["val"]["num_hypotheses"], DECODE["num_voters"], "val.num_hypotheses x num_voters")


def train_config(path: StrPath | None = None, overrides: Iterable[str] = ()) -> dict[str, Any]:
    """The resolved, checked training config: TRAIN <- YAML file <- key=value overrides."""
    cfg = resolve_config(TRAIN, path, overrides, TRAIN_RULES)
    for key in ("size", "crop"):
        if cfg["data"][key]:
            check_image_size(f"data.{key}", *cfg["data"][key])
    if cfg["init_weights"] and cfg["backbone_weights"]:
        raise DataError("init_weights", "set with backbone_weights: the checkpoint's weights would "
                                        "replace the encoder's start (give one of the two)")
    return cfg


# The settings a checkpoint stores that fpc-infer uses, under the rules their keys are set with
# (one rule each: a value fpc-infer --set or fpc-train refuses is refused from a checkpoint too).
CHECKPOINT_RULES = {
    "extra.min_score": DECODE_RULES["min_score"],
    "extra.train_config.data.size": TRAIN_RULES["data.size"],
    "extra.train_config.val.min_instance_area": TRAIN_RULES["val.min_instance_area"],
    "extra.pose_from.rgb": DECODE_RULES["pose_from"], "extra.pose_from.rgbd": DECODE_RULES["pose_from"],
    **{f"model_config.{k}": rule for k, rule in MODEL_RULES.items()},
}


def check_checkpoint_settings(ckpt: Mapping[str, Any], path: StrPath) -> None:
    """DataError(path, '<key> = <value>: expected ...') naming the first stored setting of the
    checkpoint dict `ckpt` that its rule (CHECKPOINT_RULES) refuses; an absent (null) one is
    left to its fallback."""
    for dotted, rule in CHECKPOINT_RULES.items():
        node = ckpt
        for part in dotted.split("."):
            if node is None:
                break
            if not isinstance(node, dict):
                raise DataError(path, f"checkpoint setting {dotted}: {part!r} lies under a "
                                      f"{type(node).__name__}, not a mapping")
            node = node.get(part)
        if node is None:
            continue
        try:
            rule(node)
        except (ValueError, TypeError, OverflowError):
            raise DataError(path, f"checkpoint setting {dotted} = {node!r}: expected "
                                  f"{rule.expected}") from None


def checkpoint_decode(decode_kwargs: Mapping[str, Any], checkpoint: Mapping[str, Any] | None, scoring: bool = False,
                      modality: str = "rgb") -> dict[str, Any]:
    """decode_kwargs with its null settings resolved for a checkpoint dict (None: the oracle):
    min_area from its training config's val.min_instance_area (what it was validated and
    selected with); min_score from extra.min_score (the threshold it carries: fpc-train's choice
    or the shipped one's, fastposecnn.score_threshold), except
    for a run that is scored (`scoring`: fpc-infer --dataset; mAP ranks every detection by its
    score, as the NOCS evaluation does); pose_from from extra.pose_from[modality] ("rgb" |
    "rgbd": what decoding won for that mode); else DECODE_FALLBACK; support_plane and laptop_yaw
    from SUPPORT_PLANE_DEFAULT and LAPTOP_YAW_DEFAULT [modality]."""
    extra = (checkpoint or {}).get("extra") or {}
    chosen = {"min_score": None if scoring else extra.get("min_score"),
              "min_area": ((extra.get("train_config") or {}).get("val") or {}).get("min_instance_area"),
              "pose_from": (extra.get("pose_from") or {}).get(modality)}
    out = dict(decode_kwargs)
    for key, fallback in DECODE_FALLBACK.items():
        if out.get(key) is None:
            out[key] = type(fallback)(chosen[key]) if chosen[key] is not None else fallback
    if out.get("support_plane") is None:
        out["support_plane"] = SUPPORT_PLANE_DEFAULT[modality]
    if out.get("laptop_yaw") is None:
        out["laptop_yaw"] = LAPTOP_YAW_DEFAULT[modality]
    return out


def decode_config(path: StrPath | None = None, overrides: Iterable[str] = ()) -> dict[str, Any]:
    """The resolved, checked decoding settings: DECODE <- YAML file <- key=value overrides."""
    cfg = resolve_config(DECODE, path, overrides, DECODE_RULES)
    check_voting_memory(cfg["num_hypotheses"], cfg["num_voters"])
    return cfg


def model_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """FastPoseCNN keyword arguments of a training config (or of a checkpoint's model dict)."""
    model = cfg.get("model", cfg)
    return {k: model[k] if k in model else MODEL_BEFORE[k] for k in MODEL}


def validation_decode_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """decode() keyword arguments used by in-process validation of a training config."""
    return {"min_area": cfg["val"]["min_instance_area"], "num_hypotheses": cfg["val"]["num_hypotheses"],
            "seed": cfg["seed"], "masks": False}


def loss_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """training.losses.FastPoseLoss keyword arguments of a training config."""
    lc = cfg["loss"]
    return {"weights": dict(lc["weights"]), "focal_alpha": lc["focal_alpha"],
            "focal_gamma": lc["focal_gamma"], "quaternion_eps": lc["quaternion_eps"],
            "match_min_iou": lc["match_min_iou"], "unmatched_use_gt": lc["unmatched_use_gt"],
            "min_instance_area": lc["min_instance_area"], "nocs_symmetry_steps": lc["nocs_symmetry_steps"]}
