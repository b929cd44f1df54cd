"""Do a report's verdict words survive a re-run? Compares two learn-experiment report folders
(e.g. the same file with a row retrained at another thread count) comparison by comparison.

    python benchmarks/verdict_stability.py reports/transfer reports/transfer_threads1 --rows target_supervised

Prints one line per comparison whose verdict differs (with both effects and Holm p-values), then
a JSON summary: comparisons compared, verdicts changed, and the largest change of a median gain.
--rows: only the comparisons of these rows (those retrained); default: every comparison.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from learn.experiment.analysis import analyse


def verdicts(folder: Path) -> dict[tuple[str, str, str, str], object]:
    analysis = analyse(json.loads((folder / "results.json").read_text()))
    if analysis is None:
        raise SystemExit(f"verdict_stability: {folder}/results.json has no per-sequence numbers")
    items = analysis["comparisons"] + ((analysis.get("real") or {}).get("comparisons") or [])
    return {(i["test_set"], i["comparison"].row, i["comparison"].reference, i["comparison"].metric): i["comparison"]
            for i in items}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("first", type=Path)
    parser.add_argument("second", type=Path)
    parser.add_argument("--rows", nargs="+", help="only these rows' comparisons")
    args = parser.parse_args()
    a, b = verdicts(args.first), verdicts(args.second)
    keys = [k for k in a if k in b and (not args.rows or k[1] in args.rows)]
    changed = [k for k in keys if a[k].verdict != b[k].verdict]
    for k in changed:
        print(f"{' / '.join(k)}: {a[k].verdict} ({100 * a[k].median:+.1f}%, p_holm {a[k].p_holm:.3g}) -> "
              f"{b[k].verdict} ({100 * b[k].median:+.1f}%, p_holm {b[k].p_holm:.3g})")
    shift = max((abs(a[k].median - b[k].median) for k in keys), default=0.0)
    print(json.dumps({"compared": len(keys), "changed": len(changed), "max_median_gain_change_pct": 100 * shift,
                      "rows": args.rows or "all"}))


if __name__ == "__main__":
    main()
