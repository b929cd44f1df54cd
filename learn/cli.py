"""`learn` command line (training and evaluation are tracked in the learn issues)."""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="learn", description="Depth and pose learning on synth output.")
    parser.add_argument("command", choices=["train", "infer", "eval"])
    parser.parse_args(argv)
    print("learn: error: training and evaluation are not implemented yet", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
