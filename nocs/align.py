"""Pose of an instance from its NOCS-map pixels: pure functions (arrays in, a Fit out). Used by
`datagen labels` (the release's NOCS maps) and by fpc-infer's geometric decoding (a NOCS head's
predicted map: fastposecnn.postprocess.nocs_pose).

- `similarity_ransac` (CAMERA): NOCS points -> back-projected depth points, Umeyama's similarity
  (nocs.pose.umeyama_similarity) inside RANSAC, as NOCS's `estimateSimilarityTransform` and SPD's
  `align_nocs_to_depth`: 5-point hypotheses (at most 128, stopping at 99 % confidence), inlier when the residual is below a tenth of the
  NOCS points' diameter times the scale, the best hypothesis refitted on its inliers (here twice:
  the refit's own inliers are refitted once more).
- `pnp_known_scale` (REAL): the NOCS points scaled to the scanned model's metric size against
  their pixels, cv2.solvePnPRansac (EPnP) then Levenberg-Marquardt on the inliers, as SPD's
  `annotate_real_train` (which runs plain cv2.solvePnP). It does not read depth.
The Fit says how well the pose explains the points (inlier fraction, RMS residual) so that the
caller can leave a bad fit out (`fit_problem`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from nocs.pose import umeyama_similarity
from nocs.type_aliases import Array

RANSAC_ITERATIONS = 128          # NOCS's and SPD's maxIter
RANSAC_SAMPLE = 5                # points per hypothesis (theirs)
RANSAC_CONFIDENCE = 0.99         # theirs
SCORED_POINTS = 2000             # hypotheses are scored on at most this many of the points
INLIER_DIAMETER_FRACTION = 0.1   # inlier: residual < s * diameter / 10 (theirs)
PNP_INLIER_PX = 2.0              # reprojection error of a PnP inlier
MIN_INLIER_FRACTION = 0.5        # a fit explaining fewer of the pixels is left out
MAX_RMS_FRACTION = 0.05          # similarity: RMS 3D residual of the inliers, of the diagonal s
MAX_RMS_PX = 1.5                 # PnP: RMS reprojection error of the inliers


@dataclass(frozen=True)
class Fit:
    """scale_m: s (metres per NOCS unit, the box diagonal), R (3, 3) object -> camera,
    t_m (3,) metres; inlier_fraction in [0, 1]; rms: the inliers' RMS residual (metres for a
    similarity, pixels for PnP); unit: 'm' or 'px'; inliers (N,) bool: which points the final
    pose explains (None where no pose was found)."""

    scale_m: float
    R: np.ndarray
    t_m: np.ndarray
    inlier_fraction: float
    rms: float
    unit: str
    inliers: np.ndarray | None = None


def _residuals(nocs_c: Array, points_m: Array, s: float, R: Array, t: Array) -> Array:
    return np.linalg.norm(points_m - (s * nocs_c @ R.T + t), axis=1)


def similarity_ransac(nocs: np.ndarray, points_m: np.ndarray, rng: np.random.Generator,
                      iterations: int = RANSAC_ITERATIONS) -> Fit:
    """Similarity from NOCS coordinates (N, 3) in [0, 1] to camera points (N, 3) metres, N >= 5."""
    nocs_c = np.asarray(nocs, dtype=np.float64) - 0.5
    points_m = np.asarray(points_m, dtype=np.float64)
    n = len(nocs_c)
    diameter = 2 * np.linalg.norm(nocs_c - nocs_c.mean(axis=0), axis=1).max()
    threshold = INLIER_DIAMETER_FRACTION * diameter
    scored = rng.choice(n, SCORED_POINTS, replace=False) if n > SCORED_POINTS else np.arange(n)
    best_fit, best_count = None, 0
    for i in range(1, iterations + 1):
        pick = rng.choice(n, RANSAC_SAMPLE, replace=False)
        s, R, t = umeyama_similarity(nocs_c[pick], points_m[pick])
        if not s > 0:
            continue
        count = int(np.count_nonzero(_residuals(nocs_c[scored], points_m[scored], s, R, t) < s * threshold))
        if count > best_count:
            best_fit, best_count = (s, R, t), count
        if 1 - (1 - (best_count / len(scored)) ** RANSAC_SAMPLE) ** i > RANSAC_CONFIDENCE:
            break                 # NOCS's early stop: an all-inlier sample drawn with 99 % odds
    best = np.arange(n) if best_fit is None else \
        np.flatnonzero(_residuals(nocs_c, points_m, *best_fit) < best_fit[0] * threshold)
    for _ in range(2):            # refit on the inliers, then on the refit's inliers
        if len(best) < 3:
            break
        s, R, t = umeyama_similarity(nocs_c[best], points_m[best])
        residuals = _residuals(nocs_c, points_m, s, R, t)
        refit = np.flatnonzero(residuals < s * threshold)
        if len(refit) < 3:
            break
        best = refit
    s, R, t = umeyama_similarity(nocs_c[best], points_m[best])
    residuals = _residuals(nocs_c, points_m, s, R, t)
    inliers = residuals < s * threshold
    rms = float(np.sqrt(np.mean(residuals[inliers] ** 2))) if inliers.any() else float("inf")
    return Fit(s, R, t, float(inliers.mean()), rms, "m", inliers)


def pnp_known_scale(nocs: np.ndarray, pixels_uv: np.ndarray, K: np.ndarray, scale_m: float,
                    inlier_px: float = PNP_INLIER_PX) -> Fit:
    """Rotation and translation from NOCS coordinates (N, 3) seen at pixels (N, 2) (u, v) with
    camera matrix K (3, 3), for a model whose box diagonal is `scale_m` metres; N >= 6;
    inlier_px: the reprojection error (pixels) of a RANSAC inlier."""
    obj = (np.asarray(nocs, dtype=np.float64) - 0.5) * scale_m
    img = np.asarray(pixels_uv, dtype=np.float64)
    K = np.asarray(K, dtype=np.float64)
    ok, rvec, tvec, inl = cv2.solvePnPRansac(obj, img, K, None, iterationsCount=100,
                                            reprojectionError=float(inlier_px), confidence=0.999,
                                            flags=cv2.SOLVEPNP_EPNP)
    nan = Fit(scale_m, np.eye(3), np.zeros(3), 0.0, float("inf"), "px")
    if not ok or inl is None or len(inl) < 6:
        return nan
    idx = inl.ravel()
    rvec, tvec = cv2.solvePnPRefineLM(obj[idx], img[idx], K, None, rvec, tvec)
    projected, _ = cv2.projectPoints(obj, rvec, tvec, K, None)
    errors = np.linalg.norm(projected.reshape(-1, 2) - img, axis=1)
    inliers = errors < inlier_px
    rms = float(np.sqrt(np.mean(errors[inliers] ** 2))) if inliers.any() else float("inf")
    return Fit(scale_m, cv2.Rodrigues(rvec)[0], tvec.ravel(), float(inliers.mean()), rms, "px", inliers)


def fit_problem(fit: Fit) -> str | None:
    """Why `fit` is not a label (a phrase), or None when it is one: too few inliers, too large a
    residual, a scale or translation that no object has (s <= 0, behind the camera)."""
    if not (np.isfinite(fit.scale_m) and fit.scale_m > 0 and np.all(np.isfinite(fit.t_m))):
        return "no finite fit"
    if fit.t_m[2] <= 0:
        return "the fit lies behind the camera"
    if fit.inlier_fraction < MIN_INLIER_FRACTION:
        return f"bad fit: {100 * fit.inlier_fraction:.0f} % inliers (< {100 * MIN_INLIER_FRACTION:.0f} %)"
    if fit.unit == "m" and fit.rms > MAX_RMS_FRACTION * fit.scale_m:
        return (f"bad fit: RMS residual {1000 * fit.rms:.1f} mm "
                f"(> {100 * MAX_RMS_FRACTION:.0f} % of the {1000 * fit.scale_m:.0f} mm diagonal)")
    if fit.unit == "px" and fit.rms > MAX_RMS_PX:
        return f"bad fit: RMS reprojection error {fit.rms:.2f} px (> {MAX_RMS_PX:g} px)"
    return None
