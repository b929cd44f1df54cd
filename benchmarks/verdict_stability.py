"""Do a report's verdict words survive a re-run? Compares two learn-experiment report folders
(e.g. the same file with a row retrained at another thread count) comparison by comparison.

    python benchmarks/verdict_stability.py docs/reports/transfer_spline docs/reports/transfer_spline_threads1

Prints one line per comparison whose verdict differs (with both effects and Holm p-values), then
a JSON summary: comparisons compared, verdicts changed, those of them that changed between clear
zones (Holm p < 0.01 on one side and > 0.2 on the other, or clear and opposite: the declared
stability criterion, docs/statistics.md), and the largest change of a mean gain.
--rows: only the comparisons of these rows (those retrained); default: every comparison.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from learn.experiment.analysis import analyse
from learn.stats import NEAR


def verdicts(folder: Path) -> dict[tuple[str, str, str, str], object]:
    analysis = analyse(json.loads((folder / "results.json").read_text()))
    if analysis is None:
        raise SystemExit(f"verdict_stability: {folder}/results.json has no per-sequence numbers")
    items = analysis["comparisons"] + ((analysis.get("real") or {}).get("comparisons") or [])
    return {(i["test_set"], i["comparison"].row, i["comparison"].reference, i["comparison"].metric): i["comparison"]
            for i in items}


def zone(c) -> str:
    """'better' / 'worse' / 'no difference shown' where the Holm p is clear of the NEAR band, else 'near'."""
    return "near" if NEAR[0] <= c.p_holm <= NEAR[1] else c.verdict


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("first", type=Path)
    parser.add_argument("second", type=Path)
    parser.add_argument("--rows", nargs="+", help="only these rows' comparisons")
    args = parser.parse_args()
    a, b = verdicts(args.first), verdicts(args.second)
    keys = [k for k in a if k in b and (not args.rows or k[1] in args.rows)]
    changed = [k for k in keys if a[k].verdict != b[k].verdict]
    clear = [k for k in keys if "near" not in (zone(a[k]), zone(b[k])) and zone(a[k]) != zone(b[k])]
    for k in changed:
        print(f"{' / '.join(k)}: {a[k].verdict} ({100 * a[k].effect:+.1f}%, p_holm {a[k].p_holm:.3g}) -> "
              f"{b[k].verdict} ({100 * b[k].effect:+.1f}%, p_holm {b[k].p_holm:.3g})"
              f"{'  CLEAR' if k in clear else ''}")
    shift = max((abs(a[k].effect - b[k].effect) for k in keys), default=0.0)
    print(json.dumps({"compared": len(keys), "changed": len(changed), "changed_between_clear_zones": len(clear),
                      "near_threshold": [sum(zone(x[k]) == "near" for k in keys) for x in (a, b)],
                      "max_mean_gain_change_pct": 100 * shift, "rows": args.rows or "all"}))


if __name__ == "__main__":
    main()
