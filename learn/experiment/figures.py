"""The experiment report's pictures: a paired plot per row (one panel per comparison: per-sequence
gains, the mean gain's interval, the zero line) and the median sequence's depth and trajectory
panels, copied from the row's evaluation figures."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from learn.experiment.analysis import METRICS
from learn.report import _pyplot


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text)


def paired_plot(comparisons: list[dict], path: Path, title: str) -> None:
    """One panel per comparison: each run's per-sequence relative gain (%; small dots), the
    seed-averaged gain per sequence (large dots, sequences sorted by it), the mean gain
    and its t interval (line and band; the test's numbers) and zero (no difference)."""
    plt = _pyplot()
    cols = min(4, len(comparisons))
    rows = -(-len(comparisons) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 2.9 * rows), squeeze=False)
    for ax, item in zip(axes.flat, comparisons, strict=False):
        c, gains = item["comparison"], item["gains"]
        seqs = sorted({k for g in gains.values() for k in g})
        mean = {k: np.nanmean([g[k] for g in gains.values() if k in g]) for k in seqs}
        order = sorted(seqs, key=lambda k: mean[k])
        x = {k: i for i, k in enumerate(order)}
        for g in gains.values():
            ax.plot([x[k] for k in g], [100 * v for v in g.values()], ".", color="0.6", ms=3)
        ax.plot(range(len(order)), [100 * mean[k] for k in order], "o", color="tab:blue", ms=4)
        ax.axhline(0, color="black", lw=0.8)
        if np.isfinite(c.effect_low) and np.isfinite(c.effect_high):
            ax.axhspan(100 * c.effect_low, 100 * c.effect_high, color="tab:orange", alpha=0.25)
        ax.axhline(100 * c.effect, color="tab:orange", lw=1.2)
        where = "real boards, " if item["test_set"] == "real checkerboards" else ""
        near = " (near)" if c.near else ""
        ax.set_title(f"{where}vs {c.reference}: {METRICS[c.metric][0]}\n{c.verdict}{near} ({c.wins}/{c.n}, "
                     f"{c.n_models} models)", fontsize=8)
        ax.set_xlabel("test sequence (sorted)", fontsize=7)
        ax.set_ylabel("gain [%] (+ = better)", fontsize=7)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(comparisons):]:
        ax.axis("off")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _figure_names(analysis: dict) -> dict[str, dict[str, str]]:
    """{row: {kind: path relative to the report folder}} of every figure a report can have."""
    names: dict[str, dict[str, str]] = {}
    rows = [(i["comparison"].row, i["test_set"]) for i in analysis["comparisons"]]
    for row, test in dict.fromkeys(rows):
        names.setdefault(row, {})["paired"] = f"figures/{_slug(row)}_{_slug(test)}_paired.png"
        for kind in ("depth", "trajectory"):
            names[row][kind] = f"figures/{_slug(row)}_{_slug(test)}_median_{kind}.png"
    return names


def expected_figures(analysis: dict, out: Path) -> dict[str, dict[str, str]]:
    """The report's figures that are there in the report folder `out` ({row: {kind: path}})."""
    return {row: {k: v for k, v in kinds.items() if (out / v).is_file()}
            for row, kinds in _figure_names(analysis).items()}


def comparison_figures(analysis: dict, results: dict, out: Path) -> dict[str, dict[str, str]]:
    """Write figures/<row>_<test>_paired.png per row and test set, and copy the median
    sequence's depth and trajectory panels from eval/ (where there); returns {row: {kind: path
    relative to out}}."""
    written: dict[str, dict[str, str]] = {}
    groups: dict[tuple[str, str], list[dict]] = {}
    for item in analysis["comparisons"]:
        groups.setdefault((item["comparison"].row, item["test_set"]), []).append(item)
    if analysis.get("real"):
        for item in analysis["real"]["comparisons"]:
            groups.setdefault((item["comparison"].row, analysis["tests"][0] if analysis["tests"] else ""),
                              []).append(item)
    for (row, test), items in groups.items():
        rel = f"figures/{_slug(row)}_{_slug(test)}_paired.png"
        paired_plot(items, out / rel, f"{row} on {test}: per-sequence gain over each reference")
        written.setdefault(row, {})["paired"] = rel
    for row, per_test in analysis["medians"].items():
        for test, median in per_test.items():
            if not median:
                continue
            flat, seq = median["sequence"].split("/", 1)
            src = out / "eval" / median["run"] / flat / "figures"
            for kind in ("depth", "trajectory"):
                if (src / f"{seq}_{kind}.png").is_file():
                    rel = f"figures/{_slug(row)}_{_slug(test)}_median_{kind}.png"
                    (out / rel).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(src / f"{seq}_{kind}.png", out / rel)
                    written.setdefault(row, {})[kind] = rel
    return written
