"""Render a few frames of an organ and write a contact sheet: RGB frames on top, z-depth
(0-10 cm, turbo colour map) below. Usage: python scripts/contact_sheet.py [--organ stomach
--out docs/stomach.png] [-- extra synth render arguments]"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from synth.cli import main as synth_main
from synth.io.images import read_depth_exr, read_rgb_png


def depth_colour(depth: np.ndarray, max_m: float = 0.10) -> np.ndarray:
    scaled = (np.clip(depth / max_m, 0, 1) * 255).astype(np.uint8)
    out = cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO)[..., ::-1]
    out[depth <= 0] = 0
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="docs/contact_sheet.png")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--frames", type=int, nargs="+", default=[0, 15, 30, 45, 60, 75])
    parser.add_argument("--organ", default="colon")
    parser.add_argument("extra", nargs="*", help="more synth render arguments (after --)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        n = max(args.frames) + 1
        if synth_main(["render", "--frames", str(n), "--seed", str(args.seed), "--out", tmp, "--no-progress",
                       "--organ", args.organ, *args.extra]):
            raise SystemExit("render failed")
        seq = next(p for p in Path(tmp).iterdir() if p.is_dir())
        tiles = []
        for i in args.frames:
            rgb = read_rgb_png(seq / "Frames" / f"image_{i:06d}.png")
            depth = read_depth_exr(seq / "Pixelwise Depths" / f"depth_{i:06d}.exr")
            tiles.append(np.concatenate([rgb, depth_colour(depth)], axis=0))
        sheet = np.concatenate([np.pad(t, ((2, 2), (2, 2), (0, 0))) for t in tiles], axis=1)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(args.out, sheet[..., ::-1])
    print(args.out)


if __name__ == "__main__":
    main()
