"""`learn metrics`: ATE and RPE of an estimated trajectory file against a ground-truth file.

Both files may be TUM text or VR-Caps pose CSV (recognised by the CSV header on the first line);
poses are matched by timestamp. Prints one JSON object on stdout; exit status 2 on bad input
(a synth.errors.UserError: ConfigError for a bad flag, DataError for a bad file).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from learn.metrics.trajectory import associate, ate, rpe
from synth.errors import ConfigError, DataError, UserError
from synth.io.poses import VRCAPS_HEADER, read_tum, read_vrcaps_csv

PROG = "learn metrics"


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the `learn metrics` options to `parser` (a top-level parser or a subcommand's)."""
    parser.add_argument("--gt", required=True, metavar="GT", help="ground-truth trajectory (TUM or VR-Caps CSV)")
    parser.add_argument("--est", required=True, metavar="EST", help="estimated trajectory (TUM or VR-Caps CSV)")
    parser.add_argument("--no-scale", action="store_true",
                        help="rigid (SE(3)) alignment instead of similarity (Sim(3)); RPE without scale correction")
    parser.add_argument("--delta", type=int, default=1, help="RPE frame step (default 1)")
    parser.add_argument("--max-dt", type=float, default=1e-3, metavar="S",
                        help="largest timestamp difference for matching poses, seconds (default 0.001)")
    return parser


def read_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a TUM or VR-Caps CSV trajectory, chosen by content -> times (N,), poses (N, 4, 4).

    Raises DataError (a ValueError; message starting with the path) for unreadable or malformed files.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: not a text file") from exc
    lines = text.splitlines()
    is_csv = bool(lines) and lines[0].strip() == VRCAPS_HEADER
    kind = "VR-Caps CSV" if is_csv else "TUM"
    rows = lines[1:] if is_csv else [line for line in lines if not line.startswith("#")]
    for line in rows:
        fields = line.split(",") if is_csv else line.split()
        if line.strip() and len(fields) != 8:
            raise DataError(f"{path}: not a valid {kind} trajectory (a row has {len(fields)} values, expected 8)")
    try:
        times, poses = (read_vrcaps_csv if is_csv else read_tum)(path)
    except ValueError as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DataError(f"{path}: not a valid {kind} trajectory ({reason})") from exc
    if len(times) == 0:
        raise DataError(f"{path}: no poses in {kind} trajectory")
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(poses))):
        raise DataError(f"{path}: non-finite values in {kind} trajectory")
    return times, poses


def run(args: argparse.Namespace) -> int:
    """Execute parsed `learn metrics` arguments; prints JSON or a one-line error. -> exit status."""
    try:
        if args.delta < 1:
            raise ConfigError(f"--delta must be >= 1, got {args.delta}")
        if not args.max_dt >= 0.0:
            raise ConfigError(f"--max-dt must be >= 0, got {args.max_dt}")
        gt_times, gt_poses = read_trajectory(args.gt)
        est_times, est_poses = read_trajectory(args.est)
        try:
            gt_idx, est_idx = associate(gt_times, est_times, args.max_dt)
        except ValueError as exc:  # too few matching timestamps
            raise DataError(f"{args.gt} vs {args.est}: {exc}") from exc
        gt, est = gt_poses[gt_idx], est_poses[est_idx]
        with_scale = not args.no_scale
        if args.delta >= len(gt):
            raise DataError(f"--delta {args.delta} needs more than {args.delta} matched poses, got {len(gt)}")
        result = {
            "ate": ate(gt, est, with_scale=with_scale),
            "rpe": rpe(gt, est, delta=args.delta, align_scale=with_scale),
            "frames": int(len(gt)),
            "aligned_with_scale": with_scale,
        }
    except UserError as exc:
        message = " ".join(str(exc).split())
        print(f"{PROG}: error: {message}", file=sys.stderr)
        return 2
    print(json.dumps(result))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of `learn metrics` (argv without the subcommand name)."""
    parser = add_arguments(
        argparse.ArgumentParser(prog=PROG, description="ATE / RPE of an estimated trajectory against ground truth.")
    )
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
