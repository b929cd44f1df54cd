"""How often does a comparison's test say "different" when the row and its reference do not
differ? Simulates the nested design of the transfer experiment under the null hypothesis and
prints, per design, the share of unadjusted p < 0.05 of two tests:

- `sequences`: the method before the model-level change: Wilcoxon signed-rank over the test
  sequences, each sequence's gain averaged over the training seeds that share it;
- `models`: a one-sample t-test of the per-model mean gains (each trained model's gain averaged
  over its test sequences), the models as independent units;
- `triples`: a t-test of the seed triples' mean gains (T - 1 degrees of freedom);
- `nested`: learn.stats.nested_t_test, the report's test: per triple a crossed models x
  sequences design, mean squares pooled, Satterthwaite's degrees of freedom (the triples' training
  data held fixed); it falls back on `triples` where a triple has one model.

The gain of training seed s of seed triple t on its test sequence q is
a_t + b_ts + c_tq + e_tsq: a triple effect (sd `triple_sd`: the triple's training data), a model
effect (sd `model_sd`: the training seed, the thread count), the sequence's own difficulty
relative to the reference (sd 1, shared by the triple's seeds) and noise (sd 0.3). True mean 0.
The last line is JSON.

    python benchmarks/false_positive_rate.py --sims 2000
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from scipy.stats import ttest_1samp, wilcoxon

from learn.stats import nested_t_test

DESIGNS = [  # (triples, seeds per triple, sequences per triple, model-effect sd, triple-effect sd)
    (3, 1, 10, 0.0, 0.0), (3, 1, 10, 0.35, 0.0), (3, 2, 10, 0.0, 0.0), (3, 2, 10, 0.35, 0.0), (3, 2, 10, 1.0, 0.0),
    (3, 6, 10, 0.0, 0.0), (3, 6, 10, 0.35, 0.0), (3, 6, 10, 1.0, 0.0), (1, 18, 10, 0.35, 0.0),
    (3, 6, 10, 0.35, 0.35), (10, 1, 3, 0.35, 0.35),
]


def rejection_rates(triples: int, seeds: int, n: int, model_sd: float, triple_sd: float, sims: int,
                    rng: np.random.Generator, alpha: float = 0.05) -> dict[str, float]:
    """Share of simulated null experiments with p < alpha, per test."""
    hits = {"sequences": 0, "models": 0, "triples": 0, "nested": 0}
    for _ in range(sims):
        a = rng.normal(0, triple_sd, (triples, 1, 1))
        b = rng.normal(0, model_sd, (triples, seeds, 1))
        c = rng.normal(0, 1, (triples, 1, n))
        gains = a + b + c + rng.normal(0, 0.3, (triples, seeds, n))  # (T, S, n)
        hits["sequences"] += wilcoxon(gains.mean(axis=1).ravel()).pvalue < alpha
        hits["models"] += ttest_1samp(gains.mean(axis=2).ravel(), 0).pvalue < alpha if seeds * triples > 1 else 0
        hits["triples"] += ttest_1samp(gains.mean(axis=(1, 2)), 0).pvalue < alpha
        hits["nested"] += nested_t_test(list(gains))[3] < alpha
    return {k: v / sims for k, v in hits.items()}


hits_order = ("sequences", "models", "triples", "nested")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sims", type=int, default=2000, help="simulated null experiments per design")
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    rows = []
    print("| triples | seeds | sequences per triple | model sd | triple sd | p<0.05: sequences (Wilcoxon) | "
          "models (t-test) | triples (t-test) | nested (the report's) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for design in DESIGNS:
        rates = rejection_rates(*design, sims=args.sims, rng=rng)
        rows.append({"design": design, **rates})
        print(f"| {' | '.join(map(str, design))} | " + " | ".join(f"{rates[k]:.3f}" for k in hits_order) + " |",
              flush=True)
    print(json.dumps({"sims": args.sims, "seed": args.seed, "rows": rows}))


if __name__ == "__main__":
    main()
