"""Our frames beside real reference frames, one row per camera: two real frames of that
device (EndoSLAM, `../shared/reference_frames/`), then our ex-vivo and in-vivo colon frames
rendered with the same camera preset and its default response.

    python scripts/reference_sheet.py [--out docs/reference_comparison.png] [--frames 45]

The MiroCam references are calibration frames of a checkerboard (no tissue frames of that
capsule are shipped): they show its colour cast, vignetting and blur, not tissue.
Real frames: EndoSLAM dataset (MIT licence, (c) 2022 DeepMIA Lab).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from synth.cli import main as synth_main
from synth.io.images import read_rgb_png

ROWS = {  # camera preset -> its real reference frames
    "pillcam": ("pillcam_colon2_1.png", "pillcam_colon2_2.png"),
    "highcam": ("highcam_exvivo_1.png", "highcam_exvivo_2.png"),
    "lowcam": ("lowcam_exvivo_1.png", "lowcam_exvivo_2.png"),
    "mirocam": ("mirocam_checkerboard_1.jpg", "mirocam_checkerboard_6.jpg"),
}
TILE = 220


def _tile(rgb: np.ndarray, label: str) -> np.ndarray:
    """A TILE x TILE picture of `rgb` (aspect kept, padded black) with a label."""
    h, w = rgb.shape[:2]
    s = TILE / max(h, w)
    small = cv2.resize(rgb, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)
    out = np.zeros((TILE, TILE, 3), np.uint8)
    y, x = (TILE - small.shape[0]) // 2, (TILE - small.shape[1]) // 2
    out[y:y + small.shape[0], x:x + small.shape[1]] = small
    cv2.putText(out, label, (4, TILE - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 0), 1, cv2.LINE_AA)
    return np.pad(out, ((2, 2), (2, 2), (0, 0)), constant_values=255)


def _render(tmp: Path, camera: str, domain: str, frames: int, seed: int) -> Path:
    out = tmp / f"{camera}_{domain}"
    if synth_main(["render", "--camera", camera, "--domain", domain, "--frames", str(frames), "--seed", str(seed),
                   "--out", str(out), "--no-progress"]):
        raise SystemExit(f"render of {camera} {domain} failed")
    return next(p for p in out.iterdir() if p.is_dir())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="docs/reference_comparison.png")
    parser.add_argument("--reference-dir", default=str(Path(__file__).resolve().parents[2] / "shared" /
                                                          "reference_frames"))
    parser.add_argument("--frames", type=int, default=45, help="frames rendered per sequence (two are shown)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    ref = Path(args.reference_dir)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for camera, files in ROWS.items():
            tiles = [_tile(read_rgb_png(ref / f), f"real {camera}") for f in files]
            for domain in ("ex-vivo", "in-vivo"):
                seq = _render(Path(tmp), camera, domain, args.frames, args.seed)
                for i in (args.frames // 3, args.frames - 1):
                    tiles.append(_tile(read_rgb_png(seq / "Frames" / f"image_{i:06d}.png"), f"ours {domain} #{i}"))
            rows.append(np.concatenate(tiles, axis=1))
    sheet = np.concatenate(rows, axis=0)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(args.out, sheet[..., ::-1])
    print(args.out)


if __name__ == "__main__":
    main()
