"""The raw-output contract of FastPoseCNN: field names, decoders, channel layout, pixel sampling.

The network returns a dict of dense maps, one per field. "mask" holds C class logits
(C = num_classes, background first); every other field holds one block of `width` channels per
object class k = 1..K (K = C - 1): class k uses channels [width (k - 1), width k).

  field        decoder       width   meaning (per object class)
  mask         mask          C       class logits (all classes at once)
  quaternion   rotation      4       (w, x, y, z) of R_obj2cam, any norm
  xy           translation   2       direction (du, dv) to the projected centroid, any norm
  log_z        translation   1       log t_z, log metres
  sizes_m      size          3       metric box size, metres
  nocs         nocs          3       NOCS coordinates (x, y, z) in [0, 1] (sigmoid), optional:
                                     only a model built with nocs_head=True makes it

`NAMES` are the four heads every model has (FastPoseCNN's); `OPTIONAL_NAMES` the extra ones.

Maps come at the input's H x W, or in "stride form": the pose fields at stride s of the padded
input and outputs["stride"] = s (only "mask" at H x W). `sample_pixels` reads either form at
full-resolution pixels with the same numbers as bilinear upsampling would give.
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Iterable, Mapping, Sequence

import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class Field:
    """One output field: its name, the decoder that makes it, channels per object class
    (None: one channel per class, background included)."""

    name: str
    decoder: str
    width: int | None = None


FIELDS = (Field("mask", "mask"), Field("quaternion", "rotation", 4), Field("xy", "translation", 2),
          Field("log_z", "translation", 1), Field("sizes_m", "size", 3))
OPTIONAL_FIELDS = (Field("nocs", "nocs", 3),)
BY_NAME = {f.name: f for f in FIELDS + OPTIONAL_FIELDS}
NAMES = tuple(f.name for f in FIELDS)
OPTIONAL_NAMES = tuple(f.name for f in OPTIONAL_FIELDS)
POSE_FIELDS = tuple(f.name for f in FIELDS if f.width is not None)
DECODERS = tuple(dict.fromkeys(f.decoder for f in FIELDS + OPTIONAL_FIELDS))
SIGMOID_FIELDS = ("nocs",)      # squashed to [0, 1] by the network (at the heads' stride)


def model_fields(nocs_head: bool = False) -> tuple[str, ...]:
    """The fields a model makes: NAMES, plus "nocs" with a NOCS head."""
    return NAMES + (("nocs",) if nocs_head else ())


def decoder_fields(decoder: str) -> tuple[str, ...]:
    """Field names made by `decoder`, in channel order of its head."""
    return tuple(f.name for f in FIELDS + OPTIONAL_FIELDS if f.decoder == decoder)


def channels(name: str, num_classes: int) -> int:
    """Channels of field `name` for C = num_classes (background included)."""
    width = BY_NAME[name].width
    return num_classes if width is None else width * (num_classes - 1)


def class_block(name: str, k: int) -> slice:
    """slice of the channels of object class k (1..K) in field `name`."""
    width = BY_NAME[name].width
    if width is None:
        raise ValueError(f"field {name!r} is not per class")
    return slice(width * (k - 1), width * k)


def decoders_for(names: Sequence[str]) -> tuple[str, ...]:
    """The decoders needed to make the fields `names`, in the model's order."""
    unknown = [n for n in names if n not in BY_NAME]
    if unknown:
        raise KeyError(f"unknown output field(s) {', '.join(map(repr, unknown))} (known: {', '.join(BY_NAME)})")
    return tuple(d for d in DECODERS if any(BY_NAME[n].decoder == d for n in names))


def sample_pixels(outputs: Mapping[str, torch.Tensor], b: torch.Tensor, y: torch.Tensor, x: torch.Tensor,
                  k: torch.Tensor, names: Sequence[str] = POSE_FIELDS) -> dict[str, torch.Tensor]:
    """Values of class block k at full-resolution pixels, for each field in `names`.

    outputs: raw outputs (full resolution or stride form); b, y, x (P,) int64 image, row and
    column; k (P,) int64 object class 1..C-1 -> {name: (P, width)} (differentiable; bilinear
    interpolation of the stride form, exactly as F.interpolate(..., "bilinear",
    align_corners=False) followed by a pixel read).
    """
    stride = outputs.get("stride")
    out = {}
    if stride is None or stride == 1:
        for name in names:
            width = BY_NAME[name].width
            ch = (k[:, None] - 1) * width + torch.arange(width, device=k.device)
            out[name] = outputs[name][b[:, None], ch, y[:, None], x[:, None]]
        return out
    # one grid_sample per (image, class) present, over that class's channels of every field:
    # grid_sample (align_corners=False, border) at source pixel (x + 0.5) / s - 0.5, clamped at 0
    first = outputs[names[0]]
    h, w = first.shape[-2:]
    dtype = torch.float64 if first.dtype == torch.float64 else torch.float32
    gx = ((x.to(dtype) + 0.5) / stride).clamp(min=0.5) * (2.0 / w) - 1
    gy = ((y.to(dtype) + 0.5) / stride).clamp(min=0.5) * (2.0 / h) - 1
    widths = [BY_NAME[name].width for name in names]
    num_classes = first.shape[1] // widths[0] + 1               # background included
    group = b * num_classes + k                                 # one key per (image, class)
    order, values = [], []
    for key in torch.unique(group).tolist():
        bi, ki = divmod(key, num_classes)
        sel = torch.nonzero(group == key).squeeze(1)
        maps = torch.cat([outputs[name][bi:bi + 1, width * (ki - 1):width * ki]
                          for name, width in zip(names, widths)], 1).to(dtype)
        grid = torch.stack([gx[sel], gy[sel]], 1).view(1, 1, -1, 2)
        values.append(F.grid_sample(maps, grid, mode="bilinear", padding_mode="border",
                                    align_corners=False)[0, :, 0].t())
        order.append(sel)
    if not order:
        return {name: first.new_zeros((0, width), dtype=dtype) for name, width in zip(names, widths)}
    table = torch.cat(values)[torch.argsort(torch.cat(order))]                 # (P, sum widths)
    for name, part in zip(names, table.split(widths, dim=1)):
        out[name] = part
    return out
