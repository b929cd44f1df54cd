"""Sweep of look settings against the real ex-vivo frames: renders a short ex-vivo colon sequence
per camera for each named setting (a list of --set overrides) and prints the per-frame medians
of synth.realism_look's statistics beside the real sets' range (the calibration of the wet
sparkle and the crumpled relief, docs/look.md). The last line of output is JSON.

    python benchmarks/look_sweep.py --frames 20 --seeds 0 1 \
        --setting base= --setting film='sparkle.enabled=true sparkle.gain=12'

Each setting is NAME=OVERRIDES (space-separated key=value pairs, as `synth render --set`);
renders go to --work (reused when present with the same settings: delete it to render again).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from synth import realism, realism_look  # noqa: E402
from synth.cli import main as synth_main  # noqa: E402
from synth.io.images import read_rgb_png  # noqa: E402

CAMERAS = ("pillcam", "highcam", "lowcam")
REFERENCE_DIR = REPO.parent / "shared" / "reference_frames"


def _real_range() -> dict[str, tuple[float, float]]:
    sets = realism.load_reference_sets(REFERENCE_DIR, CAMERAS)
    per_set = {cam: realism_look.set_look([realism_look.frame_look(x, realism.content_mask(x)) for x in frames])
               for cam, frames in sets.items()}
    return realism_look.look_range(list(per_set.values()))


def _render(folder: Path, camera: str, seed: int, frames: int, overrides: list[str]) -> Path:
    name = f"{camera}_seed{seed}"
    seq = folder / name
    if (seq / "meta.json").is_file():
        return seq
    args = ["render", "--domain", "ex-vivo", "--camera", camera, "--frames", str(frames), "--seed", str(seed),
            "--out", str(folder), "--name", name, "--no-progress"]
    for o in overrides:
        args += ["--set", o]
    if synth_main(args) != 0:
        raise SystemExit(f"render failed: {camera} seed {seed} {overrides}")
    return seq


def _look(seq: Path) -> list[dict[str, float]]:
    """Look statistics of each frame (content mask found from the frame, as benchmarks/realism.py)."""
    out = []
    for path in sorted((seq / "Frames").glob("*.png")):
        rgb = read_rgb_png(path)
        out.append(realism_look.frame_look(rgb, realism.content_mask(rgb)))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--setting", action="append", required=True, help="NAME=key=value key=value ...")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--cameras", nargs="+", default=list(CAMERAS), choices=CAMERAS)
    ap.add_argument("--work", type=Path, default=Path("/tmp/look_sweep"))
    args = ap.parse_args(argv)
    t0 = time.time()
    real = _real_range()
    print("real range (median per frame of each set):",
          "  ".join(f"{k} {lo:.4g}..{hi:.4g}" for k, (lo, hi) in real.items()))
    result = {"real_range": real, "settings": {}}
    for setting in args.setting:
        name, _, rest = setting.partition("=")
        overrides = shlex.split(rest)
        result["settings"][name] = {"overrides": overrides, "cameras": {}}
        for cam in args.cameras:
            frames = []
            for seed in args.seeds:
                frames += _look(_render(args.work / name, cam, seed, args.frames, overrides))
            med = realism_look.set_look(frames)
            inside = {k: real[k][0] <= med[k] <= real[k][1] for k in med}
            result["settings"][name]["cameras"][cam] = {"median": med, "inside": inside, "frames": len(frames)}
            print(f"{name:>14} {cam:>8}  " + "  ".join(
                f"{k} {med[k]:.4g}{'' if inside[k] else '*'}" for k in realism_look.LOOK_KEYS))
    result["seconds"] = round(time.time() - t0, 1)
    print("(* outside the real range)")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
