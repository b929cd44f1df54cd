"""Depth on real frames of a known scene: the MiroCam calibration checkerboard.

Each real frame (10 MiroCam MC1000-W calibration frames in the EndoSLAM repository, 320 x 320,
a board of 2 mm squares with 7 x 6 inner corners) gives ground truth without a depth sensor:
the board's inner corners (OpenCV), its pose by PnP through the calibrated camera
(`mirocam-dataset`: pinhole + k1, k2), and so the depth of the board plane at every pixel of
the board's squares. The network sees the frame as in training (undistorted to the pinhole with
the same K, resized to its input size); its depth is median-scaled per frame and scored on the
board (AbsRel, RMSE). What it shows: whether a model's depth is right in shape and relative
scale on a real capsule image of a flat, slanted surface at 1-3 cm. What it does not show:
anything about tissue (texture, folds, fluid, specular mucosa) or about motion; the board is
printed paper under the capsule's own LEDs.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from learn.data.snippets import Undistorter, read_image
from learn.health import COLLAPSED_DISP_SPREAD
from learn.infer import check_eval_output, load_models, model_size, training_in_progress
from learn.metrics import depth_metrics
from learn.outdir import staged_output
from learn.report import depth_panels, markdown_table
from synth.errors import DataError
from synth.geometry.board import board_pose, find_corners, pinhole_board_depth
from synth.geometry.transforms import scale_intrinsics
from synth.resources import load_camera

PATTERN = (7, 6)  # inner corners per row, rows
SQUARE_M = 0.002
CAMERA = "mirocam-dataset"
FRAME_GLOB = "mirocam_checkerboard_*.jpg"
COLUMNS = ["reprojection_px", "board_distance_mm", "abs_rel", "rmse", "constant_abs_rel"]


@dataclass(frozen=True)
class BoardFrame:
    """One real frame with its board: the pinhole image (H, W, 3) uint8 as the networks see it
    (before resizing), the board's pose (R, t: board -> camera, metres), the PnP RMS
    reprojection error (px) and the image-content mask (H, W) of the undistorted frame."""

    name: str
    image: np.ndarray
    R: np.ndarray
    t: np.ndarray
    reprojection_px: float
    content: np.ndarray


def _natural(path: Path) -> list:
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", path.name)]


def load_board_frames(folder: str | Path, camera_name: str = CAMERA, pattern: str = FRAME_GLOB) -> list[BoardFrame]:
    """The checkerboard frames in `folder` (files matching `pattern`, in natural order), each
    with its board found and posed; a DataError names a folder without frames and a frame
    without a board."""
    folder = Path(folder)
    paths = sorted(folder.glob(pattern), key=_natural)
    if not paths:
        raise DataError(f"{folder}: no checkerboard frames ({pattern})")
    camera = load_camera(camera_name)
    und = Undistorter.for_camera(camera)
    out = []
    for path in paths:
        rgb = np.ascontiguousarray(read_image(path))
        if rgb.shape[:2] != (camera.height, camera.width):
            raise DataError(f"{path}: {rgb.shape[1]}x{rgb.shape[0]} frame, but {camera_name} is "
                            f"{camera.width}x{camera.height}")
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        poses = [board_pose(camera, c, PATTERN, SQUARE_M) for c in find_corners(gray, PATTERN)]
        if not poses:
            raise DataError(f"{path}: no {PATTERN[0]}x{PATTERN[1]} checkerboard found")
        R, t, rms = min(poses, key=lambda p: p[2])
        out.append(BoardFrame(path.stem, und.image(rgb), R, t, rms, und.mask > 0.5))
    return out


def board_ground_truth(frame: BoardFrame, K: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(h, w) board depth (metres, 0 off the board or outside the image content) at the network
    input size `size`, K being the frame's pinhole intrinsics."""
    h, w = size
    H, W = frame.content.shape
    depth = pinhole_board_depth(scale_intrinsics(K, w / W, h / H), size, frame.R, frame.t, PATTERN, SQUARE_M)
    content = cv2.resize(frame.content.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0
    return np.where(content, depth, 0.0)


@torch.no_grad()
def evaluate_checkerboard(checkpoint: str, folder: str, out: str, device: str = "cpu",
                          camera_name: str = CAMERA) -> dict:
    """Score `checkpoint`'s depth on the board of every checkerboard frame in `folder`; writes
    metrics.json, report.md and figures/checkerboard_depth.png under `out` (not inside the frames'
    folder or the checkpoint's: `check_eval_output`). Returns the metrics; "depth_spread" is the
    predictions' disparity spread, "warning" a one-line note when the depth is flat (the training's
    collapse test) or the checkpoint's run is still training."""
    from learn.evaluate import depth_spread, flat_depth_note

    models = load_models(checkpoint, device)
    disp_net, cfg = models.disp_net, models.cfg
    frames = load_board_frames(folder, camera_name)
    camera = load_camera(camera_name)
    size = model_size(cfg, camera)
    rows, images, gts, preds = {}, [], [], []
    for f in frames:
        img = np.ascontiguousarray(cv2.resize(f.image, (size[1], size[0]), interpolation=cv2.INTER_AREA))
        x = torch.from_numpy(img).permute(2, 0, 1).float()[None].to(device) / 255.0
        pred = (1.0 / disp_net(x)[0])[0, 0].cpu().numpy().astype(np.float64)
        gt = board_ground_truth(f, camera.K, size)
        m = depth_metrics(pred[None], gt[None], scaling="median")
        # The baseline a model must beat: one depth everywhere (median-scaled: the board's median).
        flat = depth_metrics(np.ones_like(gt)[None], gt[None], scaling="median")
        distance = float(np.median(gt[gt > 0])) * 1000.0
        rows[f.name] = {"reprojection_px": f.reprojection_px, "board_distance_mm": distance,
                        "abs_rel": m["abs_rel"], "rmse": m["rmse"], "constant_abs_rel": flat["abs_rel"]}
        images.append(img)
        gts.append(gt)
        preds.append(pred)
    mean = {k: float(np.mean([r[k] for r in rows.values()])) for k in COLUMNS}
    spread = depth_spread(preds)
    result = {"checkpoint": str(checkpoint), "camera": camera_name, "size": list(size), "frames": rows,
              "mean": mean, "depth_spread": {"frames": spread, "collapse_threshold": COLLAPSED_DISP_SPREAD}}
    notes = [n for n in (flat_depth_note({Path(folder).name or str(folder): spread}), training_in_progress(checkpoint))
             if n]
    if notes:
        result["warning"] = "; ".join(notes)
    warning = "".join(f"**Warning: {n}.**\n\n" for n in notes)
    with staged_output(check_eval_output(out, checkpoint, folder)) as stage:
        (stage / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
        (stage / "figures").mkdir()
        pick = np.linspace(0, len(frames) - 1, min(4, len(frames))).round().astype(int)
        depth_panels([images[k] for k in pick], [gts[k] for k in pick], [preds[k] for k in pick],
                     stage / "figures" / "checkerboard_depth.png")
        table = markdown_table({**rows, "mean": mean}, COLUMNS)
        (stage / "report.md").write_text(
            f"# Depth on the real {camera_name} checkerboard frames\n\n{warning}"
            f"{__doc__.split(chr(10) + chr(10))[1]}\n\n"
            f"Checkpoint `{checkpoint}`, input {size[1]}x{size[0]}; depth median-scaled per frame, scored on the "
            f"board's squares; constant_abs_rel: one depth everywhere (the baseline to beat: the boards are "
            f"nearly frontal).\n\n{table}\n\n![depth](figures/checkerboard_depth.png)\n")
    return result
