"""Each trained model's depth on real capsule and endoscope frames, as a picture (no ground
truth there), for the experiment report.

The frames are the real reference frames (EndoSLAM's PillCam COLON2, HighCam and LowCam ex-vivo
crops and a MiroCam calibration frame), resized to each model's input size as they are: their
cameras' distortion is not removed (the crops have no calibration), so the picture shows how a
model's depth looks on real images, not whether it is right; the checkerboard frames give
numbers (learn.checkerboard).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch

from learn.data.snippets import read_image
from learn.infer import colorize_depth, load_models

FRAMES = ("pillcam_colon2_1.png", "highcam_exvivo_1.png", "lowcam_exvivo_1.png", "mirocam_checkerboard_1.jpg")
TILE = 160  # px per picture in the figure


def _label(tile: np.ndarray, text: str) -> np.ndarray:
    out = tile.copy()
    cv2.putText(out, text[:22], (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return out


@torch.no_grad()
def real_frame_figure(checkpoints: dict[str, str], folder: str | Path, path: str | Path,
                      device: str = "cpu") -> list[str]:
    """Write a PNG grid to `path`: one row per real frame of FRAMES found in `folder`, the frame
    then each model's depth (near = bright, per-image percentile scaling), one column per
    checkpoint ({label: path}). Returns the frames used ([] and no file when none is there)."""
    folder = Path(folder)
    names = [f for f in FRAMES if (folder / f).is_file()]
    if not names:
        return []
    images = [np.ascontiguousarray(read_image(folder / f)) for f in names]
    columns = [[_label(cv2.resize(img, (TILE, TILE), interpolation=cv2.INTER_AREA), name.rsplit(".", 1)[0])
                for img, name in zip(images, names, strict=True)]]
    for label, ckpt in checkpoints.items():
        models = load_models(ckpt, device)
        disp_net, cfg = models.disp_net, models.cfg
        h, w = cfg.size or (TILE // 32 * 32, TILE // 32 * 32)
        tiles = []
        for img in images:
            x = torch.from_numpy(cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)).permute(2, 0, 1).float()
            depth = (1.0 / disp_net(x[None].to(device) / 255.0)[0])[0, 0].cpu().numpy()
            tile = cv2.resize(colorize_depth(depth), (TILE, TILE), interpolation=cv2.INTER_NEAREST)
            tiles.append(_label(tile, label))
        columns.append(tiles)
    grid = np.concatenate([np.concatenate(col, axis=0) for col in columns], axis=1)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), grid[..., ::-1])
    return names
