"""Depth error metrics: the standard monocular-depth set (Eigen et al. 2014) and the SimCol3D protocol.

Depths are z-depths in metres; a ground-truth value <= min_depth (0 in synth output) marks a
pixel without a surface.
"""

from __future__ import annotations

import numpy as np

SCALINGS = ("median", "none", "sequence")
_METRICS = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")


def _as_stack(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pred = np.asarray(pred, dtype=float)
    gt = np.asarray(gt, dtype=float)
    if pred.shape != gt.shape:
        raise ValueError(f"pred and gt shapes differ: {pred.shape} vs {gt.shape}")
    if pred.ndim == 2:
        return pred[None], gt[None]
    if pred.ndim != 3:
        raise ValueError(f"need (H, W) or (N, H, W) depth maps, got shape {pred.shape}")
    return pred, gt


def _errors(pred: np.ndarray, gt: np.ndarray) -> dict[str, float]:
    """Metrics over 1-D arrays of valid, positive depths."""
    ratio = np.maximum(pred / gt, gt / pred)
    diff = gt - pred
    return {
        "abs_rel": float(np.mean(np.abs(diff) / gt)),
        "sq_rel": float(np.mean(diff**2 / gt)),
        "rmse": float(np.sqrt(np.mean(diff**2))),
        "rmse_log": float(np.sqrt(np.mean((np.log(gt) - np.log(pred)) ** 2))),
        "a1": float(np.mean(ratio < 1.25)),
        "a2": float(np.mean(ratio < 1.25**2)),
        "a3": float(np.mean(ratio < 1.25**3)),
    }


def depth_metrics(
    pred: np.ndarray,
    gt: np.ndarray,
    max_depth: float | None = None,
    min_depth: float = 1e-6,
    scaling: str = "median",
) -> dict[str, float]:
    """abs_rel, sq_rel, rmse (m), rmse_log, a1, a2, a3 of predicted against ground-truth depth.

    Valid pixels: gt > min_depth and, when given, gt < max_depth. Scaling of the prediction:
    "median" multiplies each image by median(gt) / median(pred) over its valid pixels; "none"
    leaves it; "sequence" uses one least-squares scale s = sum(gt pred) / sum(pred^2) over the
    valid pixels of all images (SimCol3D). After scaling, predictions are clipped to
    [min_depth, max_depth] (only below at min_depth when max_depth is None, which keeps the
    ratios and logarithms finite). a_k is the fraction of pixels with max(pred/gt, gt/pred) < 1.25^k.

    Args:
        pred: (N, H, W) or (H, W) predicted depth, metres (or any units for "median"/"sequence").
        gt: same shape, metres.
        max_depth: upper bound on valid ground truth and on scaled predictions, metres.
        min_depth: lower bound on valid ground truth (exclusive) and on predictions, metres.
        scaling: "median", "none" or "sequence".

    Returns:
        The seven metrics, means over images of per-image values ("median", "none"; images
        without valid pixels are skipped) or over all valid pixels ("sequence"), and `scale`:
        the mean of the per-image scales ("median"), 1 ("none") or s ("sequence").
    """
    if scaling not in SCALINGS:
        raise ValueError(f"scaling must be one of {', '.join(SCALINGS)}, got {scaling!r}")
    if not min_depth >= 0.0:
        raise ValueError(f"min_depth must be >= 0, got {min_depth}")
    if max_depth is not None and not max_depth > min_depth:
        raise ValueError(f"max_depth must exceed min_depth ({min_depth}), got {max_depth}")
    pred, gt = _as_stack(pred, gt)
    valid = gt > min_depth
    if max_depth is not None:
        valid &= gt < max_depth
    if not valid.any():
        raise ValueError("no valid ground-truth pixels")
    if not np.all(np.isfinite(pred[valid])):
        raise ValueError("pred is not finite at valid pixels")
    lower = max(min_depth, np.finfo(float).tiny)
    upper = np.inf if max_depth is None else max_depth

    if scaling == "sequence":
        p, g = pred[valid], gt[valid]
        denom = float(np.sum(p * p))
        if denom <= 0.0:
            raise ValueError("pred is zero at all valid pixels; no least-squares scale")
        scale = float(np.sum(g * p)) / denom
        return {**_errors(np.clip(p * scale, lower, upper), g), "scale": scale}

    per_image: list[dict[str, float]] = []
    scales: list[float] = []
    for i in range(len(pred)):
        m = valid[i]
        if not m.any():
            continue
        p, g = pred[i][m], gt[i][m]
        scale = 1.0
        if scaling == "median":
            med = float(np.median(p))
            if med <= 0.0:
                raise ValueError(f"image {i}: median prediction {med} is not positive; cannot median-scale")
            scale = float(np.median(g)) / med
        per_image.append(_errors(np.clip(p * scale, lower, upper), g))
        scales.append(scale)
    out = {k: float(np.mean([e[k] for e in per_image])) for k in _METRICS}
    return {**out, "scale": float(np.mean(scales))}


def simcol_metrics(pred: np.ndarray, gt: np.ndarray, clip: float = 0.2) -> dict[str, float]:
    """SimCol3D depth protocol for one sequence (the challenge's evaluation/eval_synthetic_depth.py).

    Predictions are clipped to [0, clip] (20 cm), then multiplied by one least-squares scale per
    sequence, s = sum(mp_i mg_i) / sum(mp_i^2) over the per-image mean depths mp_i, mg_i (as the
    official script does); per image, L1 = mean |s p - g|, median relative error =
    median(|s p - g| / (g + 1e-4 cm)) in percent, RMSE = sqrt(mean (s p - g)^2); each is averaged
    over the images. Pixels with gt <= 0 (no surface) are left out (SimCol3D ground truth is dense).

    Args:
        pred: (N, H, W) or (H, W) predicted depth, metres.
        gt: same shape, metres.
        clip: clipping depth for predictions, metres.

    Returns:
        l1_cm, median_rel_pct, rmse_cm (means over images) and the sequence `scale`.
    """
    if not clip > 0.0:
        raise ValueError(f"clip must be positive, got {clip}")
    pred, gt = _as_stack(pred, gt)
    valid = gt > 0.0
    if not valid.any():
        raise ValueError("no valid ground-truth pixels")
    if not np.all(np.isfinite(pred[valid])):
        raise ValueError("pred is not finite at valid pixels")
    pred = np.clip(pred, 0.0, clip)
    images = [i for i in range(len(pred)) if valid[i].any()]
    mean_pred = np.array([pred[i][valid[i]].mean() for i in images])
    mean_gt = np.array([gt[i][valid[i]].mean() for i in images])
    denom = float(np.sum(mean_pred**2))
    if denom <= 0.0:
        raise ValueError("pred is zero at all valid pixels; no least-squares scale")
    scale = float(np.sum(mean_pred * mean_gt)) / denom
    l1, rel, rmse = [], [], []
    for i in images:
        p_cm = 100.0 * scale * pred[i][valid[i]]
        g_cm = 100.0 * gt[i][valid[i]]
        err = np.abs(p_cm - g_cm)
        l1.append(np.mean(err))
        rel.append(100.0 * np.median(err / (g_cm + 1e-4)))
        rmse.append(np.sqrt(np.mean(err**2)))
    return {
        "l1_cm": float(np.mean(l1)),
        "median_rel_pct": float(np.mean(rel)),
        "rmse_cm": float(np.mean(rmse)),
        "scale": scale,
    }


MEDIAN_SCALED_KEYS = ("abs_rel", "rmse")


def median_scaled_errors(pred, gt, min_pixels: int = 10) -> dict[str, float]:
    """abs_rel and rmse (m) of per-image median-scaled predictions, as `depth_metrics(...,
    scaling="median")` but on torch tensors in their own precision (float32 during
    validation), without clipping, skipping images with fewer than `min_pixels` pixels of
    ground truth (gt > 0); means over the remaining images (keys absent when none remain).

    Args:
        pred: (B, 1, H, W) or (B, H, W) torch tensor of predicted depth (any scale).
        gt: same shape, metres (0 = no surface).
    """
    out: dict[str, list[float]] = {k: [] for k in MEDIAN_SCALED_KEYS}
    for p, g in zip(pred, gt, strict=True):
        valid = g > 0
        if valid.sum() < min_pixels:
            continue
        p, g = p[valid], g[valid]
        p = p * g.median() / p.median()
        out["abs_rel"].append(((p - g).abs() / g).mean().item())
        out["rmse"].append(((p - g) ** 2).mean().sqrt().item())
    return {k: float(np.mean(v)) for k, v in out.items() if v}
