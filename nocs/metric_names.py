"""The headline metric names of NOCS evaluation and what each thresholds (one table for
metrics.evaluate, which computes them, and fastposecnn's config, which names them).

name -> ("iou", 3D IoU threshold) or ("pose", degrees, cm). None stands for the appended 360
degrees / 100 cm: "10°" is rotation-only AP (any translation up to 100 cm) and "10cm"
translation-only AP (any rotation), as the RGB-only papers report them (pose_aps[-1, d, -1] and
pose_aps[-1, -1, s] in NOCS-derived evaluation code).
"""

HEADLINES = {
    "3D25": ("iou", 0.25), "3D50": ("iou", 0.5), "3D75": ("iou", 0.75),
    "5°2cm": ("pose", 5, 2), "5°5cm": ("pose", 5, 5), "5°10cm": ("pose", 5, 10),
    "10°2cm": ("pose", 10, 2), "10°5cm": ("pose", 10, 5), "10°10cm": ("pose", 10, 10),
    "5°": ("pose", 5, None), "10°": ("pose", 10, None), "2cm": ("pose", None, 2),
    "10cm": ("pose", None, 10),
}
