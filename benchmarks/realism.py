"""Realism benchmark: distance of sets of our rendered frames to sets of real endoscope frames.

Each SET argument is one "ours" set: a rendered sequence folder (its Frames/*.png) or a
folder of PNG/JPEG frames, subsampled evenly to at most --max-frames. The real sets are the
tissue reference frames in --reference-dir (pillcam, highcam, lowcam; --checkerboard adds
the MiroCam checkerboard frames as an extra set, kept out of the scale and of the real level).
The distance (synth.realism) is the per-channel Wasserstein-1 distance of the pooled pixel
samples inside the content mask (8-bit Lab L, a, b and log10 gradient magnitude of L), each
divided by that channel's std over the pooled real tissue frames, and `mean` their average.

Printed: a summary per set; the distance between every pair of real sets; per reference set
R the real-to-real level (mean and max distance from the other real tissue sets to R); and,
per ours set, the distance to each reference set and its ratio to R's mean real level. With
no SET only the real part is printed. The last line of output is JSON.

    python benchmarks/realism.py runs/colon_mirocam_seed0003 --label colon --max-frames 30
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import time
from pathlib import Path

import numpy as np

from synth import realism, realism_look
from synth.io.images import read_rgb_png

REPO = Path(__file__).resolve().parents[1]
DEFAULT_REFERENCE_DIR = REPO.parent / "shared" / "reference_frames"
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def _frame_paths(folder: Path) -> tuple[list[Path], dict | None]:
    """Frame files of an ours set (sorted) and the sequence's image circle from meta.json, if any."""
    if not folder.is_dir():
        raise SystemExit(f"not a folder: {folder}")
    frames_dir = folder / "Frames"
    if frames_dir.is_dir():
        paths = sorted(frames_dir.glob("*.png"))
    else:
        paths = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())
    if not paths:
        raise SystemExit(f"no PNG/JPEG frames in {frames_dir if frames_dir.is_dir() else folder}")
    circle = None
    meta = folder / "meta.json"
    if meta.is_file():
        circle = (json.loads(meta.read_text()).get("camera") or {}).get("image_circle")
    return paths, circle


def _even_subsample(items: list, n: int) -> list:
    if len(items) <= n:
        return items
    return [items[i] for i in np.unique(np.round(np.linspace(0, len(items) - 1, n)).astype(int))]


def _rounded(value, digits: int = 5):
    if isinstance(value, float):
        return float(f"{value:.{digits}g}") if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _rounded(v, digits) for k, v in value.items()}
    if isinstance(value, list):
        return [_rounded(v, digits) for v in value]
    return value


def _distance_row(name: str, d: dict, extra: str = "") -> str:
    cells = " ".join(f"{d[c]:8.3f}" for c in realism.CHANNELS)
    return f"{name:34s} {d['mean']:8.3f} {cells}{extra}"


def _summary_row(name: str, frames: int, s: dict) -> str:
    return (f"{name:22s} {frames:6d} {s['pixels']:8d} {s['median_L']:6.1f} {s['p90_L']:6.1f} {s['median_a']:6.1f} "
            f"{s['median_b']:6.1f} {s['median_chroma']:7.1f} {100 * s['highlight_fraction']:9.3f} "
            f"{s['median_log_grad']:9.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sets", nargs="*", metavar="SET", type=Path,
                        help="a rendered sequence folder (Frames/) or a folder of PNG/JPEG frames")
    parser.add_argument("--label", action="extend", nargs="+", default=None, metavar="NAME",
                        help="one name per SET (default: the folder names)")
    parser.add_argument("--max-frames", type=int, default=30, help="frames per ours set, evenly spaced (default 30)")
    parser.add_argument("--reference-dir", type=Path, default=DEFAULT_REFERENCE_DIR,
                        help="folder of the real reference frames (default: ../shared/reference_frames "
                             "relative to the repository root)")
    parser.add_argument("--checkerboard", action="store_true",
                        help="add the MiroCam checkerboard frames as an extra (non-tissue) reference set")
    parser.add_argument("--meta-circle", action="store_true",
                        help="for sequence folders, use meta.json's camera.image_circle as the content "
                             "region (eroded like the found one) instead of finding it")
    args = parser.parse_args()
    if args.max_frames < 1:
        raise SystemExit("--max-frames must be at least 1")
    if args.label is not None and len(args.label) != len(args.sets):
        raise SystemExit(f"--label gives {len(args.label)} names for {len(args.sets)} sets")
    if not args.reference_dir.is_dir():
        raise SystemExit(f"reference folder not found: {args.reference_dir}")
    start = time.perf_counter()

    tissue = list(realism.TISSUE_REFERENCE_SETS)
    names = tissue + (list(realism.EXTRA_REFERENCE_SETS) if args.checkerboard else [])
    files = {**realism.TISSUE_REFERENCE_SETS, **realism.EXTRA_REFERENCE_SETS}
    try:
        ref_frames = realism.load_reference_sets(args.reference_dir, names)
    except (OSError, ValueError) as exc:
        raise SystemExit(str(exc)) from None
    ref_stats = {n: realism.set_statistics(f) for n, f in ref_frames.items()}
    ref_look = {n: realism_look.set_look([realism_look.frame_look(x, realism.content_mask(x)) for x in f])
                for n, f in ref_frames.items()}
    scale = realism.reference_scale(ref_stats[n] for n in tissue)

    labels = args.label or [p.resolve().name for p in args.sets]
    seen: dict[str, int] = {}
    unique = []
    for label in labels:
        seen[label] = seen.get(label, 0) + 1
        unique.append(label if seen[label] == 1 else f"{label}#{seen[label]}")
    ours_stats: dict[str, dict] = {}
    ours_look: dict[str, dict] = {}
    ours_info: dict[str, dict] = {}
    for label, folder in zip(unique, args.sets, strict=True):
        paths, circle = _frame_paths(folder)
        chosen = _even_subsample(paths, args.max_frames)
        try:
            frames = [read_rgb_png(p) for p in chosen]
            masks = None
            if args.meta_circle and circle is not None:
                c = (circle["cx"], circle["cy"], circle["radius"])
                masks = [realism.content_mask(f, c) for f in frames]
            ours_stats[label] = realism.set_statistics(frames, masks)
            frame_masks = masks or [realism.content_mask(f) for f in frames]
            ours_look[label] = realism_look.set_look([realism_look.frame_look(f, m)
                                                      for f, m in zip(frames, frame_masks, strict=True)])
        except (OSError, ValueError) as exc:
            raise SystemExit(f"{folder}: {exc}") from None
        ours_info[label] = {"source": str(folder), "frames": len(chosen), "frames_available": len(paths),
                            "mask": "meta image_circle" if masks is not None else "found"}

    pairs = []
    for a, b in itertools.combinations(names, 2):
        pairs.append({"sets": [a, b], **realism.set_distance(ref_stats[a], ref_stats[b], scale)})
    level: dict[str, dict] = {}
    for r in names:
        others = [p["mean"] for p in pairs if r in p["sets"] and set(p["sets"]) - {r} <= set(tissue)]
        level[r] = {"mean": float(np.mean(others)), "max": float(np.max(others)),
                    "from": [n for n in tissue if n != r]}
    ours_vs = {label: {r: realism.set_distance(s, ref_stats[r], scale) for r in names}
               for label, s in ours_stats.items()}
    for dists in ours_vs.values():
        for r, d in dists.items():
            d["vs_real_level"] = d["mean"] / level[r]["mean"]

    print(f"reference frames: {args.reference_dir}")
    print("scale (std over the pooled real tissue frames): "
          + "  ".join(f"{c} {scale[c]:.4g}" for c in realism.CHANNELS))
    print()
    print(f"{'set':22s} {'frames':>6s} {'pixels':>8s} {'med L':>6s} {'p90 L':>6s} {'med a':>6s} {'med b':>6s} "
          f"{'chroma':>7s} {'L>250 %':>9s} {'log_grad':>9s}")
    for r in names:
        print(_summary_row(r, len(ref_frames[r]), realism.set_summary(ref_stats[r])))
    for label, s in ours_stats.items():
        print(_summary_row(label, ours_info[label]["frames"], realism.set_summary(s)))
    print()
    header = " ".join(f"{c:>8s}" for c in realism.CHANNELS)
    print(f"{'real vs real (W1 / scale)':34s} {'mean':>8s} {header}")
    for p in pairs:
        print(_distance_row(" - ".join(p["sets"]), p))
    print()
    print("real-to-real level of R (distance from the other real tissue sets to R)")
    for r in names:
        print(f"  {r:22s} mean {level[r]['mean']:6.3f}   max {level[r]['max']:6.3f}")
    if ours_vs:
        print()
        print(f"{'ours vs real (W1 / scale)':34s} {'mean':>8s} {header} {'mean/level':>10s}")
        for label, dists in ours_vs.items():
            for r, d in dists.items():
                print(_distance_row(f"{label} -> {r}", d, f" {d['vs_real_level']:10.2f}"))

    # the look statistics (synth.realism_look): medians per frame, the real tissue sets' range
    look_range = {k: list(v) for k, v in realism_look.look_range([ref_look[n] for n in tissue]).items()}
    print()
    print(f"{'look (median per frame)':22s} " + " ".join(f"{k:>16s}" for k in realism_look.LOOK_KEYS))
    for name, look in [*ref_look.items(), *ours_look.items()]:
        cells = []
        for k in realism_look.LOOK_KEYS:
            lo, hi = look_range[k]
            mark = "" if name in ref_look else (" in" if lo <= look[k] <= hi else " out")
            cells.append(f"{look[k]:12.4g}{mark:>4s}")
        print(f"{name:22s} " + " ".join(cells))
    print("real tissue range      " + " ".join(f"{lo:7.4g}..{hi:<7.4g}" for lo, hi in look_range.values()))

    result = {
        "reference_dir": str(args.reference_dir), "channels": list(realism.CHANNELS), "scale": scale,
        "reference": {r: {"files": list(files[r]), "frames": len(ref_frames[r]), "tissue": r in tissue,
                          "summary": realism.set_summary(ref_stats[r])} for r in names},
        "real_vs_real": pairs, "real_level": level,
        "look": {"reference": ref_look, "real_range": look_range, "ours": ours_look},
        "ours": {label: {**ours_info[label], "summary": realism.set_summary(ours_stats[label]),
                         "vs_reference": ours_vs[label]} for label in ours_stats},
        "seconds": time.perf_counter() - start,
    }
    print(json.dumps(_rounded(result)))


if __name__ == "__main__":
    main()
