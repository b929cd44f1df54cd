"""Relative-pose errors of snippets (numpy, as the rest of learn.metrics): what a pose network
gets right between the frames of one snippet, measured during validation where the sequences
have ground-truth poses.

Scale-free for self-supervised networks: the rotation error is the angle of R_pred^T R_gt, and
the translation error is taken after the one least-squares scale per snippet that best maps
the predicted translations onto the true ones (the snippet alignment of SfMLearner's 5-frame
ATE, here over the snippet's relative poses). Zero motion (identity for every pose) is scored
the same way as the reference a pose network has to beat: its rotation error is the true
rotation angle, its translation error the true translation's length.

A scale per snippet forgives a network whose translation lengths are inconsistent from one
snippet to the next, which a trajectory does not: `translation_sums` (summable over batches
and processes) and `one_scale_translation_rmse` give the error after one scale for all of them.
"""

from __future__ import annotations

import math

import numpy as np

from learn.metrics.trajectory import rotation_angle

SNIPPET_POSE_KEYS = ("pose_rot_deg", "pose_trans_m", "zero_motion_rot_deg", "zero_motion_trans_m")
TRANSLATION_SUM_KEYS = ("trans_pp", "trans_pg", "trans_gg", "trans_n")


def _pose_arrays(pred, gt) -> tuple[np.ndarray, np.ndarray]:
    """pred and gt as float arrays, checked to be (B, n, 4, 4) of one shape."""
    pred, gt = np.asarray(pred, dtype=float), np.asarray(gt, dtype=float)
    if pred.ndim != 4 or pred.shape[-2:] != (4, 4) or gt.shape != pred.shape:
        raise ValueError(f"expected two (B, n, 4, 4) arrays of one shape, got {pred.shape} and {gt.shape}")
    return pred, gt


def snippet_pose_errors(pred, gt) -> dict[str, float]:
    """Mean rotation error (degrees) and scale-aligned translation error of predicted relative
    poses, and the same errors of zero motion.

    Args:
        pred: (B, n, 4, 4) array (or CPU tensor) of predicted transforms, target camera -> each
            of the snippet's n reference cameras, translations in any unit (one unknown scale
            per snippet).
        gt: (B, n, 4, 4) the true transforms, translations in metres.

    Returns:
        pose_rot_deg: mean over the B x n poses of the angle of R_pred^T R_gt;
        pose_trans_m: mean over them of |s_b t_pred - t_gt| (metres), s_b >= 0 the least-squares
            scale of snippet b (0 where every predicted translation of the snippet is 0);
        zero_motion_rot_deg, zero_motion_trans_m: the same for identity predictions.
    """
    pred, gt = _pose_arrays(pred, gt)
    rot = np.degrees(rotation_angle(np.swapaxes(pred[..., :3, :3], -1, -2) @ gt[..., :3, :3]))
    t_pred, t_gt = pred[..., :3, 3], gt[..., :3, 3]
    num = (t_pred * t_gt).sum(axis=(-1, -2))
    den = (t_pred * t_pred).sum(axis=(-1, -2))
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(den > 0, num / den, 0.0).clip(min=0.0)
    trans = np.linalg.norm(scale[:, None, None] * t_pred - t_gt, axis=-1)
    out = {
        "pose_rot_deg": float(rot.mean()),
        "pose_trans_m": float(trans.mean()),
        "zero_motion_rot_deg": float(np.degrees(rotation_angle(gt[..., :3, :3])).mean()),
        "zero_motion_trans_m": float(np.linalg.norm(t_gt, axis=-1).mean()),
    }
    if not all(math.isfinite(v) for v in out.values()):
        raise ValueError("relative poses must be finite")
    return out


def translation_sums(pred, gt) -> dict[str, float]:
    """Sums over the B x n poses of (B, n, 4, 4) `pred` and `gt` (as `snippet_pose_errors`):
    trans_pp = sum |t_pred|^2, trans_pg = sum t_pred . t_gt, trans_gg = sum |t_gt|^2 (metres^2
    for gt) and trans_n, the number of poses; add them over batches for
    `one_scale_translation_rmse`."""
    pred, gt = _pose_arrays(pred, gt)
    t_pred, t_gt = pred[..., :3, 3], gt[..., :3, 3]
    return {"trans_pp": float((t_pred * t_pred).sum()), "trans_pg": float((t_pred * t_gt).sum()),
            "trans_gg": float((t_gt * t_gt).sum()), "trans_n": float(t_gt[..., 0].size)}


def one_scale_translation_rmse(sums: dict[str, float]) -> tuple[float, float]:
    """(RMSE over all poses of |s t_pred - t_gt| with one least-squares scale s >= 0 for all
    of them, s = max(0, trans_pg / trans_pp) (0 if every predicted translation is 0); the same
    of zero motion, sqrt(trans_gg / trans_n)), metres, from the `translation_sums` of every batch."""
    pp, pg, gg, n = (sums[k] for k in TRANSLATION_SUM_KEYS)
    if n <= 0:
        raise ValueError("no poses to score")
    scale = max(pg / pp, 0.0) if pp > 0 else 0.0
    return math.sqrt(max(gg - 2 * scale * pg + scale * scale * pp, 0.0) / n), math.sqrt(gg / n)
