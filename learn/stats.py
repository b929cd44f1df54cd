"""Statistics of replicated experiments: hierarchical bootstrap intervals, paired comparisons
against baselines and control rows, and Holm's correction over one report's comparisons.

Data layout: a row's values are grouped by training run (one trained model: a seed triple and a
training seed); each group is a 1-D array over that run's test sequences. A comparison pairs a
row's value and a reference's on the same test sequence.

The interval method (stated in every report): two-stage percentile bootstrap. Each resample
draws the training runs with replacement, then, within each drawn run, its test sequences with
replacement, and takes the statistic (mean or median) of the pooled drawn values; the 2.5th and
97.5th percentiles of B resamples give the 95% interval.

Paired comparisons: the test sequences are the units. Each sequence's relative difference is
averaged over the training seeds that share it; the effect is the median of those per-sequence
differences with a percentile bootstrap interval over the sequences, and the test is Wilcoxon
signed-rank (scipy.stats.wilcoxon, two-sided) on the same values. Verdicts: Holm-adjusted
p < alpha, and the direction of the signed ranks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

ALPHA = 0.05
N_BOOT = 2000
CONFIDENCE = 0.95
BETTER, WORSE, NO_DIFFERENCE = "better", "worse", "no difference shown"
METHOD = ("row metrics: two-stage percentile bootstrap (training runs drawn with replacement, then each drawn "
          f"run's test sequences with replacement; {N_BOOT} resamples, {CONFIDENCE:.0%} interval); comparisons: the "
          "per-sequence relative gains averaged over the training seeds that share a sequence, their median "
          "with a percentile bootstrap interval over the sequences, and a Wilcoxon signed-rank test, two-sided, "
          f"on the same gains; verdicts at alpha = {ALPHA} after Holm's correction over every comparison of the "
          "report")


def _groups(groups: Sequence[Sequence[float]]) -> list[np.ndarray]:
    """The non-empty groups as float arrays (NaN values dropped); a ValueError if none is left."""
    out = [a[np.isfinite(a)] for a in (np.asarray(g, dtype=float).ravel() for g in groups)]
    out = [a for a in out if a.size]
    if not out:
        raise ValueError("no finite values to summarise")
    return out


def hierarchical_bootstrap(groups: Sequence[Sequence[float]], statistic: str = "mean", n_boot: int = N_BOOT,
                           confidence: float = CONFIDENCE, rng: np.random.Generator | None = None
                           ) -> tuple[float, float, float]:
    """(estimate, low, high): `statistic` ("mean" or "median") of the pooled values of `groups`
    (one array of per-sequence values per training run) and its two-stage percentile bootstrap
    interval (runs drawn with replacement, then sequences within each drawn run)."""
    if statistic not in ("mean", "median"):
        raise ValueError(f"statistic must be 'mean' or 'median', got {statistic!r}")
    if not 0 < confidence < 1 or n_boot < 1:
        raise ValueError("confidence must lie in (0, 1) and n_boot be >= 1")
    rng = np.random.default_rng(0) if rng is None else rng
    arrays = _groups(groups)
    fn = np.mean if statistic == "mean" else np.median
    estimate = float(fn(np.concatenate(arrays)))
    sizes = np.array([a.size for a in arrays])
    if len(arrays) == 1 and sizes[0] == 1:
        return estimate, float("nan"), float("nan")
    # Pad the groups into one (G, n_max) matrix so that each resample is a few vector operations.
    n_max = int(sizes.max())
    table = np.full((len(arrays), n_max), np.nan)
    for i, a in enumerate(arrays):
        table[i, :a.size] = a
    runs = rng.integers(0, len(arrays), size=(n_boot, len(arrays)))  # (B, G) drawn runs
    within = (rng.random((n_boot, len(arrays), n_max)) * sizes[runs][..., None]).astype(int)  # (B, G, n_max)
    drawn = table[runs[..., None], within]  # (B, G, n_max); slots past a run's size are masked below
    mask = np.arange(n_max)[None, None, :] < sizes[runs][..., None]
    if statistic == "mean":
        stats = np.where(mask, drawn, 0.0).sum(axis=(1, 2)) / mask.sum(axis=(1, 2))
    else:
        stats = np.nanmedian(np.where(mask, drawn, np.nan).reshape(n_boot, -1), axis=1)
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(stats, [tail, 100 - tail])
    return estimate, float(low), float(high)


@dataclass(frozen=True)
class Summary:
    """A row's metric over its test sequences and training runs."""

    n_runs: int
    n_values: int
    mean: float
    mean_low: float
    mean_high: float
    median: float
    median_low: float
    median_high: float

    def to_dict(self) -> dict:
        return asdict(self)


def summarize(groups: Sequence[Sequence[float]], rng: np.random.Generator | None = None) -> Summary:
    """Mean and median of a row's metric with their hierarchical bootstrap intervals."""
    arrays = _groups(groups)
    rng = np.random.default_rng(0) if rng is None else rng
    mean = hierarchical_bootstrap(arrays, "mean", rng=rng)
    median = hierarchical_bootstrap(arrays, "median", rng=rng)
    return Summary(len(arrays), int(sum(a.size for a in arrays)), *mean, *median)


def relative_difference(value: np.ndarray, reference: np.ndarray, higher_is_better: bool = False) -> np.ndarray:
    """Per-sequence gain over the reference as a fraction of it: (reference - value) / reference
    for errors (lower is better), (value - reference) / reference for scores; positive = better."""
    value, reference = np.asarray(value, dtype=float), np.asarray(reference, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = (value - reference) / reference if higher_is_better else (reference - value) / reference
    return np.where(reference == 0, np.where(value == reference, 0.0, np.nan), gain)


def wilcoxon_p(differences: Sequence[float]) -> float:
    """Two-sided Wilcoxon signed-rank p-value of `differences` against zero (scipy's default
    method; zero differences dropped, as scipy's 'wilcox' zero method). 1.0 when every
    difference is zero (nothing to rank)."""
    from scipy.stats import wilcoxon

    d = np.asarray(differences, dtype=float)
    d = d[np.isfinite(d)]
    if not np.any(d != 0):
        return 1.0
    return float(wilcoxon(d).pvalue)


@dataclass(frozen=True)
class Comparison:
    """A row against a reference (a baseline or a control row) on one metric."""

    row: str
    reference: str
    metric: str
    n: int  # test sequences (the paired units)
    wins: int  # sequences on which the row is better
    median: float  # median per-sequence relative gain (positive = better)
    low: float
    high: float
    p: float  # Wilcoxon signed-rank, two-sided, unadjusted
    direction: int = 0  # sign of the signed-rank sum: +1 the row tends better, -1 worse, 0 neither
    p_holm: float = float("nan")
    verdict: str = NO_DIFFERENCE

    def to_dict(self) -> dict:
        return asdict(self)


def paired_comparison(row: str, reference: str, metric: str, gains: dict[str, dict[str, float]],
                      rng: np.random.Generator | None = None) -> Comparison:
    """Compare from per-sequence relative gains `gains` {training run: {sequence: gain}}. The test
    sequences are the paired units: each sequence's gain is averaged over the runs (training
    seeds) that share it; the comparison gives the median of those per-sequence gains with its
    bootstrap interval (sequences drawn with replacement), the win count and the Wilcoxon
    signed-rank p-value of the same per-sequence gains."""
    per_seq: dict[str, list[float]] = {}
    for values in gains.values():
        for seq, g in values.items():
            if np.isfinite(g):
                per_seq.setdefault(seq, []).append(g)
    units = np.array([np.mean(v) for v in per_seq.values()])
    if not units.size:
        raise ValueError(f"{row} vs {reference} ({metric}): no paired values")
    median, low, high = hierarchical_bootstrap([[u] for u in units], "median", rng=rng)
    return Comparison(row, reference, metric, int(units.size), int(np.sum(units > 0)), median, low, high,
                      wilcoxon_p(units), signed_rank_direction(units))


def signed_rank_direction(differences: Sequence[float]) -> int:
    """+1 / -1 / 0: the sign of the Wilcoxon signed-rank sum (ranks of |d| over the non-zero d,
    ties averaged), the direction the test's statistic points."""
    from scipy.stats import rankdata

    d = np.asarray(differences, dtype=float)
    d = d[np.isfinite(d) & (d != 0)]
    if not d.size:
        return 0
    return int(np.sign(np.sum(np.sign(d) * rankdata(np.abs(d)))))


def holm(p_values: Sequence[float]) -> np.ndarray:
    """Holm-Bonferroni adjusted p-values (step-down, monotone, capped at 1), in the input order."""
    p = np.asarray(p_values, dtype=float)
    order = np.argsort(p)
    m = p.size
    adjusted = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * p[order]))
    out = np.empty(m)
    out[order] = adjusted
    return out


def with_verdicts(comparisons: Sequence[Comparison], alpha: float = ALPHA) -> list[Comparison]:
    """The comparisons with Holm-adjusted p-values over all of them and a verdict each:
    `better` / `worse` where the adjusted p < alpha (by the direction of the signed ranks), else
    `no difference shown`."""
    from dataclasses import replace

    if not comparisons:
        return []
    adjusted = holm([c.p for c in comparisons])
    out = []
    for c, p in zip(comparisons, adjusted, strict=True):
        verdict = NO_DIFFERENCE if not p < alpha or c.direction == 0 else (BETTER if c.direction > 0 else WORSE)
        out.append(replace(c, p_holm=float(p), verdict=verdict))
    return out
