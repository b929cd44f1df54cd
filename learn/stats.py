"""Statistics of replicated experiments: hierarchical bootstrap intervals, paired comparisons
against baselines and control rows, and Holm's correction over one report's comparisons.

Data layout: a row's values are grouped by training run (one trained model: a seed triple and a
training seed); each group is a 1-D array over that run's test sequences. A comparison pairs a
row's value and a reference's on the same test sequence.

The interval method (stated in every report): two-stage percentile bootstrap. Each resample
draws the training runs with replacement, then, within each drawn run, its test sequences with
replacement, and takes the statistic (mean or median) of the pooled drawn values; the 2.5th and
97.5th percentiles of B resamples give the 95% interval.

Paired comparisons: the effect is the mean relative gain (each seed triple's mean over its trained
models and test sequences, the triples weighted equally) with a Student-t 95% interval, and the
test a t-test of it (nested_t_test): per triple a crossed models x sequences design, so that the
training seeds' noise (and the thread count's) and the test sequences' spread both enter, with
Satterthwaite's degrees of freedom; rows with one model per triple are tested over the triples'
means. Testing the sequences as independent units (the method before: Wilcoxon over sequences)
ignores that the sequences of one model share its training noise: simulated, it says "different"
in 10-34% of null experiments where the models differ (benchmarks/false_positive_rate.py), and a
retrain at another thread count moved one of its p-values from 1.6e-7 to 0.12. The per-sequence
median gain, its bootstrap interval over the sequences and the win count stay as descriptions.
Verdicts: Holm-adjusted p < alpha, and the sign of the mean gain; Holm p in [0.01, 0.2] is
flagged as near the threshold.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

ALPHA = 0.05
N_BOOT = 2000
CONFIDENCE = 0.95
BETTER, WORSE, NO_DIFFERENCE = "better", "worse", "no difference shown"
NEAR = (0.01, 0.2)  # Holm p in this band: near the threshold (a retrain can move the verdict)
METHOD = ("row metrics: two-stage percentile bootstrap (training runs drawn with replacement, then each drawn "
          f"run's test sequences with replacement; {N_BOOT} resamples, {CONFIDENCE:.0%} interval); comparisons: the "
          "mean relative gain (seed triples weighted equally) with a Student-t "
          f"{CONFIDENCE:.0%} interval and a two-sided nested t-test: per seed triple a crossed trained models x test "
          "sequences design (mean squares pooled over the triples, Satterthwaite's degrees of freedom; the triples' "
          "training data held fixed), or a t-test of the triples' means where a triple has one trained model; the "
          "per-sequence median gain with a bootstrap interval over the sequences and the win count describe; "
          f"verdicts at alpha = {ALPHA} after Holm's correction over every comparison of the report, Holm p in "
          f"[{NEAR[0]}, {NEAR[1]}] marked as near the threshold")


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


def _t_result(mean: float, variance: float, df: float, confidence: float) -> tuple[float, float, float, float, float]:
    from scipy import stats

    if not variance > 0:  # every unit agrees: p = 1 where they agree on zero, 0 on another value
        return mean, mean, mean, 1.0 if mean == 0 else 0.0, float("inf")
    se = float(np.sqrt(variance))
    half = float(stats.t.ppf(0.5 + confidence / 2, df)) * se
    return mean, mean - half, mean + half, float(2 * stats.t.sf(abs(mean) / se, df)), float(df)


def nested_t_test(tables: Sequence[np.ndarray], confidence: float = CONFIDENCE
                  ) -> tuple[float, float, float, float, float, str]:
    """(mean, low, high, p, df, unit) of the gains of nested tables: one (S, n) array per seed
    triple, its S trained models (training seeds) x its n test sequences, complete (no NaN).

    The estimate is the mean of the triples' means. Its variance, conditional on the triples'
    training data, is that of a crossed two-way random design per triple: the models' spread
    (the seed and thread-count noise) and the sequences' spread both enter, as
    sum_t (MS_models + MS_sequences - MS_residual) / (S_t n_t) / T^2 with mean squares pooled over
    the triples; the degrees of freedom are Satterthwaite's. Where a triple has one model or one
    sequence (the models' noise or the sequences' cannot be told apart), the test falls back on
    the triples as units: a t-test of the T triple means (df T - 1), valid whatever the variance
    components. One triple of one model: no test (p = 1, no interval). Returns the unit the
    test used: "models x sequences", "seed triples" or "none"."""
    tables = [np.asarray(t, dtype=float) for t in tables if np.asarray(t).size]
    if not tables:
        raise ValueError("no gains to test")
    means = np.array([t.mean() for t in tables])
    mean = float(means.mean())
    T = len(tables)
    df_m = sum(t.shape[0] - 1 for t in tables)
    df_q = sum(t.shape[1] - 1 for t in tables)
    df_e = sum((t.shape[0] - 1) * (t.shape[1] - 1) for t in tables)
    if all(t.shape[0] >= 2 and t.shape[1] >= 2 for t in tables):
        ss_m = sum(t.shape[1] * np.sum((t.mean(axis=1) - t.mean()) ** 2) for t in tables)
        ss_q = sum(t.shape[0] * np.sum((t.mean(axis=0) - t.mean()) ** 2) for t in tables)
        ss_e = sum(np.sum((t - t.mean(axis=1, keepdims=True) - t.mean(axis=0, keepdims=True) + t.mean()) ** 2)
                   for t in tables)
        ms = np.array([ss_m / df_m, ss_q / df_q, ss_e / df_e])
        k = sum(1.0 / t.size for t in tables) / T**2
        terms = np.array([k, k, -k]) * ms
        if terms.sum() > k * ms[2]:
            variance = float(terms.sum())
            df = float(terms.sum() ** 2 / np.sum(terms**2 / np.array([df_m, df_q, df_e])))
        else:  # the models' and sequences' shares estimated below zero: the residual share alone
            variance, df = float(k * ms[2]), float(df_e)
        return (*_t_result(mean, variance, df, confidence), "models x sequences")
    if T < 2:
        return mean, float("nan"), float("nan"), 1.0, float("nan"), "none"
    return (*_t_result(mean, float(means.var(ddof=1) / T), T - 1, confidence), "seed triples")


@dataclass(frozen=True)
class Comparison:
    """A row against a reference (a baseline or a control row) on one metric."""

    row: str
    reference: str
    metric: str
    n: int  # test sequences (described: median, interval, wins)
    wins: int  # sequences on which the row is better (gain averaged over the seeds sharing the sequence)
    median: float  # median per-sequence relative gain (positive = better)
    low: float  # bootstrap interval of `median` over the sequences
    high: float
    p: float  # nested t-test (nested_t_test), two-sided, unadjusted
    direction: int = 0  # sign of the mean gain: +1 the row tends better, -1 worse, 0 neither
    p_holm: float = float("nan")
    verdict: str = NO_DIFFERENCE
    n_models: int = 0  # trained models
    effect: float = float("nan")  # mean relative gain, the triples weighted equally (positive = better)
    effect_low: float = float("nan")  # its Student-t interval
    effect_high: float = float("nan")
    df: float = float("nan")  # the t-test's degrees of freedom
    unit: str = ""  # what the test's variance came from: "models x sequences", "seed triples" or "none"

    @property
    def near(self) -> bool:
        """The Holm p lies in the NEAR band: a retrain can move this verdict."""
        return bool(NEAR[0] <= self.p_holm <= NEAR[1])

    def to_dict(self) -> dict:
        return asdict(self)


def paired_comparison(row: str, reference: str, metric: str, gains: dict[str, dict[str, float]],
                      rng: np.random.Generator | None = None) -> Comparison:
    """Compare from per-sequence relative gains `gains` {training run: {sequence: gain}}. Runs that
    share their test sequences form a seed triple; each triple's runs x shared sequences table goes
    to nested_t_test (the effect, its interval and the p-value). Described beside it: each
    sequence's gain averaged over the runs (training seeds) that share it, their median with a
    bootstrap interval (sequences drawn with replacement) and the win count."""
    per_seq: dict[str, list[float]] = {}
    triples: dict[frozenset, list[dict[str, float]]] = {}
    for values in gains.values():
        finite = {k: g for k, g in values.items() if np.isfinite(g)}
        if finite:
            triples.setdefault(frozenset(finite), []).append(finite)
        for seq, g in finite.items():
            per_seq.setdefault(seq, []).append(g)
    units = np.array([np.mean(v) for v in per_seq.values()])
    if not units.size:
        raise ValueError(f"{row} vs {reference} ({metric}): no paired values")
    median, low, high = hierarchical_bootstrap([[u] for u in units], "median", rng=rng)
    tables = [np.array([[r[k] for k in sorted(keys)] for r in runs]) for keys, runs in triples.items()]
    effect, effect_low, effect_high, p, df, unit = nested_t_test(tables)
    return Comparison(row, reference, metric, int(units.size), int(np.sum(units > 0)), median, low, high, p,
                      int(np.sign(effect)), n_models=sum(len(r) for r in triples.values()), effect=effect,
                      effect_low=effect_low, effect_high=effect_high, df=df, unit=unit)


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
    `better` / `worse` where the adjusted p < alpha (by the sign of the mean gain), else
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
