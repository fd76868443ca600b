"""Class compression: each foreground pixel keeps the channels of its argmax class, normalised.

The result is sparse: the dense class map plus, for the N foreground pixels in raster order,
their values as (N, n) tables; `dense_map` turns a table back into a (B, n, H, W) map.
"""

import torch
import torch.nn.functional as F

EPS = 1e-8
FIELDS = (("quaternion", "quaternion", 4), ("xy", "xy", 2), ("log_z", "z", 1), ("scales", "scales", 3))


def _sample_low(outputs, b, y, x, k, stride):
    """Bilinear samples of the stride-form fields at full-resolution pixels, exactly as
    F.interpolate(scale=stride, mode="bilinear", align_corners=False) would give them: one
    grid_sample per (image, class) present, over that class's 10 channels only.

    b, y, x (N,) pixel coordinates; k (N,) class index 0..K-1 -> {field key: (N, n)}.
    """
    low = outputs["quaternion"]
    h, w = low.shape[-2:]
    dtype = torch.float64 if low.dtype == torch.float64 else torch.float32   # never bf16 here
    res = torch.empty(b.numel(), 10, dtype=dtype, device=low.device)
    # grid_sample (align_corners=False, border) at source pixel (x + 0.5) / s - 0.5, clamped at 0
    gx = ((x.to(dtype) + 0.5) / stride).clamp(min=0.5) * (2.0 / w) - 1
    gy = ((y.to(dtype) + 0.5) / stride).clamp(min=0.5) * (2.0 / h) - 1
    n_k = outputs["z"].shape[1]
    group = b * n_k + k
    present = torch.nonzero(torch.bincount(group, minlength=1)).squeeze(1).tolist()
    for key in present:
        bi, ki = divmod(key, n_k)
        sel = torch.nonzero(group == key).squeeze(1)
        fields = torch.cat([outputs[src][bi:bi + 1, n * ki:n * (ki + 1)] for _, src, n in FIELDS], 1)
        grid = torch.stack([gx[sel], gy[sel]], 1).view(1, 1, -1, 2)
        vals = F.grid_sample(fields.to(dtype), grid, mode="bilinear", padding_mode="border",
                             align_corners=False)
        res[sel] = vals[0, :, 0].t()
    out, c = {}, 0
    for key, _, n in FIELDS:
        out[key] = res[:, c:c + n]
        c += n
    return out


def class_compression(outputs):
    """Raw outputs -> the argmax class of every pixel and, at the foreground pixels, its values.

    outputs: the model's dict ("mask" (B, C, H, W) logits; "quaternion" (B, 4K, .), "xy"
    (B, 2K, .), "z" (B, K, .), "scales" (B, 3K, .) either at H x W, or at stride s of the
    padded image when outputs["stride"] = s, see FastPoseCNN.decode; both give the same numbers).
    Returns dict: class_map (B, H, W) int64 0..K (0 = background); pixels (N,) int64 flat indices
    into B*H*W of the foreground pixels in raster order; and per foreground pixel:
    prob (N,) softmax probability of its class; quaternion (N, 4) unit (w, x, y, z);
    xy (N, 2) unit (du, dv); log_z (N, 1) log metres; scales (N, 3) metres.
    """
    logits = outputs["mask"]
    if logits.dtype in (torch.float16, torch.bfloat16):
        logits = logits.float()
    B, C, H, W = logits.shape
    top, class_map = logits.max(dim=1)
    pixels = torch.nonzero(class_map.reshape(-1) > 0).squeeze(1)
    b = pixels // (H * W)
    rem = pixels - b * (H * W)
    y = rem // W
    x = rem - y * W
    k = class_map.reshape(-1)[pixels] - 1
    lg = logits.permute(0, 2, 3, 1).reshape(B * H * W, C).index_select(0, pixels)   # (N, C)
    out = {"class_map": class_map, "pixels": pixels,
           "prob": 1.0 / torch.exp(lg - top.reshape(-1)[pixels][:, None]).sum(dim=1)}
    stride = outputs.get("stride")
    if stride is None:
        for key, src, n in FIELDS:
            ch = k[:, None] * n + torch.arange(n, device=k.device)
            out[key] = outputs[src][b[:, None], ch, y[:, None], x[:, None]].to(logits.dtype)
    else:
        out.update(_sample_low(outputs, b, y, x, k, stride))
    out["quaternion"] = out["quaternion"] / out["quaternion"].norm(dim=1, keepdim=True).clamp(min=EPS)
    out["xy"] = out["xy"] / out["xy"].norm(dim=1, keepdim=True).clamp(min=EPS)
    return out


def dense_map(compressed, key):
    """A per-pixel table of class_compression's result -> (B, n, H, W) map, zero on background."""
    B, H, W = compressed["class_map"].shape
    vals = compressed[key]
    vals = vals[:, None] if vals.ndim == 1 else vals
    dense = torch.zeros(B * H * W, vals.shape[1], dtype=vals.dtype, device=vals.device)
    dense[compressed["pixels"]] = vals
    return dense.view(B, H, W, -1).permute(0, 3, 1, 2)
