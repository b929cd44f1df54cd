"""Report writers: trajectory plots, depth/error panels, Markdown tables (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_trajectory(gt_poses: np.ndarray, est_poses: np.ndarray, path: str | Path, title: str = "") -> None:
    """Top (x-y) and side (x-z) views of ground truth and the aligned estimate, metres."""
    plt = _pyplot()
    gt, est = gt_poses[:, :3, 3], est_poses[:, :3, 3]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    for ax, (a, b), name in zip(axes, ((0, 1), (0, 2)), ("top (x-y)", "side (x-z)"), strict=True):
        ax.plot(gt[:, a], gt[:, b], "-", color="black", label="ground truth")
        ax.plot(est[:, a], est[:, b], "-", color="tab:red", label="estimate (aligned)")
        ax.plot(gt[0, a], gt[0, b], "o", color="black")
        ax.set_xlabel("xyz"[a] + " [m]")
        ax.set_ylabel("xyz"[b] + " [m]")
        ax.set_title(name)
        ax.axis("equal")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def depth_panels(images: list[np.ndarray], gts: list[np.ndarray], preds: list[np.ndarray], path: str | Path,
                 max_depth: float | None = None) -> None:
    """Rows of (input, ground-truth depth, median-scaled prediction, |error| heat map), as
    in the paper's depth figure. Depths in metres (0 = no ground truth)."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(images), 4, figsize=(12, 3 * len(images)), squeeze=False)
    for row, (img, gt, pred) in enumerate(zip(images, gts, preds, strict=True)):
        valid = gt > 0
        scaled = pred * (np.median(gt[valid]) / np.median(pred[valid])) if valid.any() else pred
        vmax = max_depth or float(np.percentile(gt[valid], 98)) if valid.any() else float(scaled.max())
        err = np.where(valid, np.abs(scaled - gt), np.nan)
        panels = [(img, None, "input"), (np.where(valid, gt, np.nan), "viridis", "ground truth [m]"),
                  (scaled, "viridis", "prediction (median-scaled) [m]"), (err, "magma", "|error| [m]")]
        for col, (data, cmap, name) in enumerate(panels):
            ax = axes[row, col]
            im = ax.imshow(data, cmap=cmap, vmin=0 if cmap else None, vmax=(vmax if cmap == "viridis" else None))
            if cmap:
                fig.colorbar(im, ax=ax, fraction=0.046)
            ax.set_title(name, fontsize=9)
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def markdown_table(rows: dict[str, dict[str, float]], columns: list[str]) -> str:
    """A Markdown table: one row per key of `rows`, the given metric columns (4 significant digits)."""
    head = "| sequence | " + " | ".join(columns) + " |"
    sep = "|---|" + "---|" * len(columns)
    body = [f"| {name} | " + " | ".join(f"{m[c]:.4g}" if c in m else "-" for c in columns) + " |"
            for name, m in rows.items()]
    return "\n".join([head, sep, *body]) + "\n"
