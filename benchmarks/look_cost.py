"""Cost of the clinical look: the ex-vivo render with and without the crumpled relief and wet
sparkle, the in-vivo render without artefacts, with each artefact at its default density and with
all of them, each timed end to end in one run (`synth render`, fresh folders), and lens fouling's
own cost per frame.

    python benchmarks/look_cost.py --frames 60

Prints one line per case (seconds, frames per second) and the last line as JSON.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from synth.artefacts.apply import ArtefactsParams, render_artefacts  # noqa: E402
from synth.artefacts.lens_fouling import LensFoulingParams  # noqa: E402
from synth.cli import main as synth_main  # noqa: E402

OLD_EX_VIVO = ["sparkle.enabled=false", "ex_vivo.crumple_height_m=0", "ex_vivo.ring_spacing_m=0.001",
               "ex_vivo.segments_across=80"]
CASES = {
    "ex-vivo colon, before (smooth, no film)": (["--domain", "ex-vivo"], OLD_EX_VIVO),
    "ex-vivo colon, default (crumpled, film)": (["--domain", "ex-vivo"], []),
    "in-vivo colon, default": ([], []),
    "in-vivo colon, lens fouling": ([], ["artefacts.lens_fouling.enabled=true"]),
    "in-vivo colon, bubbles (default density)": ([], ["artefacts.bubbles.enabled=true"]),
    "in-vivo colon, fluid (default)": ([], ["artefacts.fluid.enabled=true"]),
    "in-vivo colon, residue (default density)": ([], ["artefacts.residue.enabled=true"]),
    "in-vivo colon, mucus (default density)": ([], ["artefacts.mucus.enabled=true"]),
    "in-vivo colon, every artefact": ([], [f"artefacts.{a}.enabled=true" for a in
                                          ("bubbles", "fluid", "residue", "mucus", "lens_fouling")]),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    result = {}
    work = Path(tempfile.mkdtemp(prefix="look_cost_"))
    try:
        for k, (label, (flags, sets)) in enumerate(CASES.items()):
            argv_k = ["render", *flags, "--frames", str(args.frames), "--seed", str(args.seed), "--out",
                      str(work / str(k)), "--workers", str(args.workers), "--no-progress"]
            for s in sets:
                argv_k += ["--set", s]
            t0 = time.perf_counter()
            if synth_main(argv_k) != 0:
                raise SystemExit(f"render failed: {label}")
            dt = time.perf_counter() - t0
            result[label] = {"seconds": round(dt, 2), "fps": round(args.frames / dt, 2)}
            print(f"{label:>44}: {dt:7.2f} s  {args.frames / dt:6.2f} frames/s")
        rng = np.random.default_rng(0)
        rgb = rng.integers(0, 255, (320, 320, 3), dtype=np.uint8)
        yy, xx = np.indices((320, 320))
        valid = np.hypot(xx - 159.5, yy - 159.5) < 160
        params = ArtefactsParams(lens_fouling=LensFoulingParams(enabled=True))
        render_artefacts(rgb, valid, params, 0)
        n = 50
        t0 = time.perf_counter()
        for _ in range(n):  # one sequence: the same seed, so the deposits are drawn once
            render_artefacts(rgb, valid, params, 0)
        per = (time.perf_counter() - t0) / n * 1e3
        result["lens fouling per 320x320 frame (ms)"] = round(per, 2)
        print(f"{'lens fouling per 320x320 frame':>42}: {per:7.2f} ms")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
