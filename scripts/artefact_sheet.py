"""The artefacts with their masks: per row, an artefacted frame, its class map over the frame
(class colours), and the same frame of the clean twin (`synth render --clean-twin`).

    python scripts/artefact_sheet.py [--out docs/artefacts.png]

Rows: lens fouling on an in-vivo MiroCam colon and on an ex-vivo PillCam colon, bubbles on an
in-vivo MiroCam colon and on an ex-vivo HighCam colon (the artefacts rendered so far; docs/look.md).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from synth.artefacts.classes import ARTEFACT_CLASSES
from synth.cli import main as synth_main
from synth.io.images import read_class_png, read_rgb_png

TILE = 260
CLASS_COLORS = {ARTEFACT_CLASSES["lens_fouling"]: (60, 220, 60), ARTEFACT_CLASSES["bubble"]: (60, 140, 255)}
FOULING = ["artefacts.lens_fouling.enabled=true", "artefacts.lens_fouling.count=3"]
BUBBLES = ["artefacts.bubbles.enabled=true"]
ROWS = {  # label: (render flags, --set overrides, artefact)
    "in-vivo MiroCam colon": (["--camera", "mirocam", "--seed", "2"], FOULING, "lens_fouling"),
    "ex-vivo PillCam colon": (["--camera", "pillcam", "--domain", "ex-vivo", "--seed", "1"], FOULING, "lens_fouling"),
    "in-vivo MiroCam colon ": (["--camera", "mirocam", "--seed", "5"],
                               [*BUBBLES, "artefacts.bubbles.clusters_per_cm2=0.3"], "bubble"),
    "ex-vivo HighCam colon": (["--camera", "highcam", "--domain", "ex-vivo", "--seed", "3"],
                              [*BUBBLES, "artefacts.bubbles.clusters_per_cm2=0.5"], "bubble"),
}


def _tile(rgb: np.ndarray, label: str) -> np.ndarray:
    h, w = rgb.shape[:2]
    s = TILE / max(h, w)
    small = cv2.resize(rgb, (round(w * s), round(h * s)), interpolation=cv2.INTER_AREA)
    out = np.zeros((TILE, TILE, 3), np.uint8)
    y, x = (TILE - small.shape[0]) // 2, (TILE - small.shape[1]) // 2
    out[y:y + small.shape[0], x:x + small.shape[1]] = small
    cv2.putText(out, label, (6, TILE - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/artefacts.png"))
    ap.add_argument("--frames", type=int, default=8)
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, (label, (flags, sets, artefact)) in enumerate(ROWS.items()):
            out = Path(tmp) / str(k)
            cmd = ["render", *flags, "--frames", str(args.frames), "--out", str(out), "--name", "seq",
                   "--clean-twin", "--no-progress"]
            for s in sets:
                cmd += ["--set", s]
            if synth_main(cmd) != 0:
                raise SystemExit(f"render failed: {label}")
            i = 2 if artefact == "bubble" else args.frames // 2
            rgb = read_rgb_png(out / "seq" / "Frames" / f"image_{i:06d}.png")
            classes = read_class_png(out / "seq" / "Artefacts" / f"artefact_{i:06d}.png")
            clean = read_rgb_png(out / "seq_clean" / "Frames" / f"image_{i:06d}.png")
            overlay = rgb.copy()
            for code, color in CLASS_COLORS.items():
                sel = classes == code
                overlay[sel] = (0.45 * overlay[sel] + 0.55 * np.array(color)).astype(np.uint8)
            title = f"{label.strip()}: {artefact.replace('_', ' ')}"
            rows.append(np.concatenate([_tile(rgb, title), _tile(overlay, f"class map ({ARTEFACT_CLASSES[artefact]})"),
                                        _tile(clean, "clean twin")], axis=1))
    sheet = np.concatenate(rows, axis=0)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
