"""learn.stats: bootstrap intervals, paired comparisons, Holm, verdicts, against hand-computed cases."""

import numpy as np
import pytest
from scipy import stats

from learn.stats import (
    BETTER,
    NO_DIFFERENCE,
    WORSE,
    hierarchical_bootstrap,
    holm,
    nested_t_test,
    paired_comparison,
    relative_difference,
    summarize,
    with_verdicts,
)


def _gains(values: np.ndarray, reference: np.ndarray) -> dict[str, dict[str, float]]:
    """{run: {sequence: gain}} for a (runs, sequences) table against per-sequence references."""
    return {f"s{r}": {f"q{j}": float(g) for j, g in enumerate(relative_difference(row, reference))}
            for r, row in enumerate(values)}


def test_a_known_shift_is_found_better_and_its_mirror_worse():
    rng = np.random.default_rng(3)
    reference = rng.uniform(0.01, 0.05, 30)  # e.g. constant velocity's ATE on 30 sequences
    better = reference * (1 - 0.2 + rng.normal(0, 0.05, (2, 30)))  # 20% lower error, two seeds
    worse = reference * (1 + 0.2 + rng.normal(0, 0.05, (2, 30)))
    comps = with_verdicts([paired_comparison("a", "cv", "ate", _gains(better, reference)),
                           paired_comparison("b", "cv", "ate", _gains(worse, reference))])
    assert [c.verdict for c in comps] == [BETTER, WORSE]
    assert comps[0].low < 0.2 < comps[0].high and comps[0].wins == 30 and comps[0].n == 30
    assert comps[1].high < 0 and comps[1].wins == 0


def test_identical_samples_give_no_difference_shown():
    reference = np.linspace(0.01, 0.05, 12)
    comp = with_verdicts([paired_comparison("a", "b", "rmse", _gains(np.stack([reference, reference]), reference))])[0]
    assert comp.verdict == NO_DIFFERENCE and comp.p == 1.0 and comp.median == 0 and comp.wins == 0


def test_noise_alone_gives_no_difference_shown():
    rng = np.random.default_rng(4)
    reference = rng.uniform(0.01, 0.05, 10)
    noisy = reference * (1 + rng.normal(0, 0.3, (3, 10)))
    comp = with_verdicts([paired_comparison("a", "b", "rmse", _gains(noisy, reference))])[0]
    assert comp.verdict == NO_DIFFERENCE and comp.unit == "models x sequences" and comp.n_models == 3


def test_the_nested_test_matches_a_hand_computed_two_by_two_case():
    # models x sequences [[1, 2], [3, 6]]: mean 3; MS models 9, MS sequences 4, MS residual 1 (1 df each);
    # variance (9 + 4 - 1) / 4 = 3; Satterthwaite df = 3^2 / (2.25^2 + 1^2 + 0.25^2) = 9 / 6.125
    mean, low, high, p, df, unit = nested_t_test([np.array([[1.0, 2.0], [3.0, 6.0]])])
    assert unit == "models x sequences" and mean == 3.0 and df == pytest.approx(9 / 6.125)
    assert p == pytest.approx(2 * stats.t.sf(3 / np.sqrt(3), 9 / 6.125), rel=1e-12)
    half = stats.t.ppf(0.975, 9 / 6.125) * np.sqrt(3)
    assert (low, high) == pytest.approx((3 - half, 3 + half))


def test_one_model_per_triple_falls_back_on_scipys_t_test_of_the_triple_means():
    rng = np.random.default_rng(5)
    tables = [rng.normal(0.05, 0.2, (1, 10)) for _ in range(4)]  # four triples, one model each
    mean, _, _, p, df, unit = nested_t_test(tables)
    triple_means = [t.mean() for t in tables]
    assert unit == "seed triples" and df == 3 and mean == pytest.approx(np.mean(triple_means))
    assert p == pytest.approx(stats.ttest_1samp(triple_means, 0).pvalue, rel=1e-12)
    assert nested_t_test([np.ones((1, 5))])[3:] == (1.0, pytest.approx(np.nan, nan_ok=True), "none")


def test_paired_comparison_groups_runs_by_their_test_sequences():
    rng = np.random.default_rng(8)
    gains = {f"{t}.s{s}": {f"{t}/q{j}": float(g) for j, g in enumerate(rng.normal(0.1, 0.1, 10))}
             for t in "abc" for s in (0, 1)}
    comp = paired_comparison("a", "b", "ate", gains)
    tables = [np.array([[gains[f"{t}.s{s}"][f"{t}/q{j}"] for j in sorted(range(10), key=str)] for s in (0, 1)])
              for t in "abc"]
    assert comp.n_models == 6 and comp.n == 30 and comp.unit == "models x sequences"
    assert comp.p == pytest.approx(nested_t_test(tables)[3], rel=1e-12)


def test_the_nested_test_keeps_its_false_positive_rate_where_models_differ():
    # The transfer design under the null: 3 triples x 2 seeds x 10 sequences, a model (seed) effect as
    # large as the sequences' spread. Testing the sequences as units rejects about a third of these
    # (benchmarks/false_positive_rate.py); the nested test about 5%.
    rng = np.random.default_rng(2027)
    hits = 0
    for _ in range(1000):
        gains = rng.normal(0, 1, (3, 2, 1)) + rng.normal(0, 1, (3, 1, 10)) + rng.normal(0, 0.3, (3, 2, 10))
        hits += nested_t_test(list(gains))[3] < 0.05
    assert 0.03 <= hits / 1000 <= 0.07


def test_relative_difference_signs_and_zero_references():
    np.testing.assert_allclose(relative_difference([0.8, 1.2], [1.0, 1.0]), [0.2, -0.2])
    np.testing.assert_allclose(relative_difference([0.9], [0.8], higher_is_better=True), [0.125])
    out = relative_difference([0.0, 1.0], [0.0, 0.0])
    assert out[0] == 0 and np.isnan(out[1])


def test_holm_matches_a_hand_computed_case():
    # p sorted: 0.01 (x4 = 0.04), 0.02 (x3 = 0.06), 0.03 (x2 = 0.06), 0.5 (x1 = 0.5)
    np.testing.assert_allclose(holm([0.03, 0.5, 0.01, 0.02]), [0.06, 0.5, 0.04, 0.06])
    np.testing.assert_allclose(holm([0.9, 0.9]), [1.0, 1.0])  # 2 x 0.9, capped


def test_holm_turns_a_lone_significant_p_into_no_difference_among_many():
    rng = np.random.default_rng(6)
    reference = rng.uniform(0.01, 0.05, 8)
    values = reference * (1 - 0.01 + rng.normal(0, 0.02, (6, 8)))  # six seeds
    one = paired_comparison("a", "b", "rmse", _gains(values, reference))
    assert one.p < 0.05 and with_verdicts([one])[0].verdict == BETTER
    assert with_verdicts([one] * 20)[0].verdict == NO_DIFFERENCE  # 20 x p > 0.05


def test_the_bootstrap_interval_covers_the_true_mean_about_95_percent():
    # 1,000 simulated experiments of the transfer design: 6 training runs (3 seed triples x 2 seeds)
    # x 10 test sequences, a run effect of sd 0.35 and a sequence noise of sd 1; true mean 0. (The
    # interval is conservative where run effects vanish and too narrow where they dominate few
    # runs: benchmarks/bootstrap_coverage.py, docs/statistics.md.)
    rng = np.random.default_rng(2026)
    hits = 0
    for _ in range(1000):
        groups = [rng.normal(0, 0.35) + rng.normal(0, 1, 10) for _ in range(6)]
        _, low, high = hierarchical_bootstrap(groups, "mean", n_boot=1000, rng=rng)
        hits += low <= 0 <= high
    assert 0.93 <= hits / 1000 <= 0.97


def test_bootstrap_of_groups_of_unequal_size_and_the_median():
    rng = np.random.default_rng(7)
    groups = [rng.normal(5, 1, 10), rng.normal(5, 1, 3), [np.nan, 5.0]]
    est, low, high = hierarchical_bootstrap(groups, "median", rng=rng)
    assert est == pytest.approx(np.median(np.concatenate([groups[0], groups[1], [5.0]])))
    assert low <= est <= high
    s = summarize(groups, rng=rng)
    assert s.n_runs == 3 and s.n_values == 14 and s.mean_low <= s.mean <= s.mean_high
    est, low, high = hierarchical_bootstrap([[2.0]])
    assert est == 2.0 and np.isnan(low) and np.isnan(high)  # one value: no interval
    with pytest.raises(ValueError, match="no finite values"):
        hierarchical_bootstrap([[np.nan]])
    with pytest.raises(ValueError, match="statistic"):
        hierarchical_bootstrap([[1.0, 2.0]], "mode")
