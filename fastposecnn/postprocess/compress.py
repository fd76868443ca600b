"""Class compression: each pixel keeps the channels of its argmax class, normalised."""

import torch

EPS = 1e-8


def _sample_low(low, idx_b, idx_y, idx_x, channels, stride):
    """Bilinear samples of `low` (B, n, h, w) at full-resolution pixels (idx_y, idx_x), exactly as
    F.interpolate(scale=stride, mode="bilinear", align_corners=False) would give them.

    channels (N, c) int64 channel numbers per pixel -> (N, c) values.
    """
    B, n, h, w = low.shape
    sy = ((idx_y.to(low.dtype) + 0.5) / stride - 0.5).clamp(min=0)
    sx = ((idx_x.to(low.dtype) + 0.5) / stride - 0.5).clamp(min=0)
    y0 = sy.floor().long().clamp(max=h - 1)
    x0 = sx.floor().long().clamp(max=w - 1)
    y1 = (y0 + 1).clamp(max=h - 1)
    x1 = (x0 + 1).clamp(max=w - 1)
    fy = (sy - y0.to(low.dtype))[:, None]
    fx = (sx - x0.to(low.dtype))[:, None]
    flat = low.reshape(-1)
    base = (idx_b[:, None] * n + channels) * (h * w)

    def at(y, x):
        return flat[base + (y * w + x)[:, None]]

    return ((1 - fy) * ((1 - fx) * at(y0, x0) + fx * at(y0, x1))
            + fy * ((1 - fx) * at(y1, x0) + fx * at(y1, x1)))


def class_compression(outputs):
    """Raw outputs -> per-pixel maps of the argmax class.

    outputs: the model's dict ("mask" (B, C, H, W) logits; "quaternion" (B, 4K, .), "xy"
    (B, 2K, .), "z" (B, K, .), "scales" (B, 3K, .) either at H x W, or at stride s of the
    padded image when outputs["stride"] = s, see FastPoseCNN.decode).
    Returns a dict of tensors at H x W, zero on background:
      class_map (B, H, W) int64 0..K; prob (B, H, W) softmax probability of that class;
      quaternion (B, 4, H, W) unit (w, x, y, z); xy (B, 2, H, W) unit (du, dv);
      log_z (B, 1, H, W) log metres; scales (B, 3, H, W) metres.
    """
    logits = outputs["mask"]
    B, C, H, W = logits.shape
    K = C - 1
    top, class_map = logits.max(dim=1)
    k = (class_map - 1).clamp(min=0)
    fg = class_map > 0
    stride = outputs.get("stride")
    picked = {}
    groups = (("quaternion", "quaternion", 4), ("xy", "xy", 2), ("log_z", "z", 1),
              ("scales", "scales", 3))
    b, y, x = torch.nonzero(fg, as_tuple=True)
    kk = k[b, y, x]
    lg = logits[b, :, y, x]                                                  # (N, C)
    prob = torch.zeros(B, H, W, dtype=logits.dtype, device=logits.device)
    prob[b, y, x] = 1.0 / torch.exp(lg - top[b, y, x][:, None]).sum(dim=1)
    for key, src, n in groups:
        ch = kk[:, None] * n + torch.arange(n, device=kk.device)
        t = outputs[src]
        if stride is None:
            vals = t[b[:, None], ch, y[:, None], x[:, None]]
        else:
            vals = _sample_low(t, b, y, x, ch, stride)
        dense = torch.zeros(B, H, W, n, dtype=vals.dtype, device=vals.device)
        dense[b, y, x] = vals
        picked[key] = dense.permute(0, 3, 1, 2)
    q, xy = picked["quaternion"], picked["xy"]
    picked["quaternion"] = q / q.norm(dim=1, keepdim=True).clamp(min=EPS)
    picked["xy"] = xy / xy.norm(dim=1, keepdim=True).clamp(min=EPS)
    return {"class_map": class_map, "prob": prob, **picked}
