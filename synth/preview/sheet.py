"""The contact sheet of the preview: per sampled frame RGB, z-depth, normals and masks; the title.

Frames come from an opened sequence (`synth.sequence.Sequence`); sizes are in pixels.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from synth.errors import ConfigError
from synth.ground_truth import normals_from_depth
from synth.preview.colour import (
    BACKGROUND,
    ROW_COLOURS,
    TEXT,
    colorize_depth,
    colorize_mask,
    colorize_normals,
    depth_range,
)
from synth.sequence import Sequence

FONT = cv2.FONT_HERSHEY_SIMPLEX


def text(img: np.ndarray, text: str, org: tuple[int, int], scale: float = 0.5, colour: tuple[int, int, int] = TEXT,
         thick: int = 1) -> None:
    """Draw `text` into the (H, W, 3) uint8 image `img` with its baseline starting at `org` (x, y) px."""
    cv2.putText(img, text, org, FONT, scale, colour, thick, cv2.LINE_AA)


def fit(img: np.ndarray, size: int) -> np.ndarray:
    """Scale an (H, W, 3) image so that its longer side is `size` px."""
    h, w = img.shape[:2]
    s = size / max(h, w)
    interp = cv2.INTER_AREA if s < 1 else cv2.INTER_NEAREST
    return cv2.resize(img, (max(1, round(w * s)), max(1, round(h * s))), interpolation=interp)


def depth_colourbar(width: int, near: float, far: float) -> np.ndarray:
    """(36, width, 3) uint8 RGB: the log depth colour scale from `near` to `far` metres, labelled in mm."""
    bar_h, pad = 12, 16
    img = np.full((bar_h + pad + 4, width, 3), BACKGROUND, np.uint8)
    depth = np.exp(np.linspace(np.log(near), np.log(far), width - 8))[None, :].repeat(bar_h, 0)
    img[2:2 + bar_h, 4:width - 4] = colorize_depth(depth.astype(np.float32), near, far)
    text(img, f"{near * 1000:.0f} mm", (4, bar_h + pad), 0.4)
    label = f"{far * 1000:.0f} mm (log)"
    (tw, _), _ = cv2.getTextSize(label, FONT, 0.4, 1)
    text(img, label, (width - tw - 4, bar_h + pad), 0.4)
    return img


def contact_sheet(seq: Sequence, indices: list[int], camera: Any | None = None, tile: int = 256) -> np.ndarray:
    """(H, W, 3) uint8 RGB grid: one row per frame index, columns RGB, depth, normals[, masks],
    tiles `tile` px. The normals come from the depth through `camera` (default: the camera
    stored in the sequence's meta.json, the one the frames were taken with)."""
    camera = seq.camera if camera is None else camera
    rgbs = [seq.rgb(i) for i in indices]
    depths = [seq.depth(i) for i in indices]
    masks = [seq.mask(i) for i in indices]
    near, far = depth_range([d for d in depths if d is not None])
    has_masks = any(m is not None for m in masks)
    columns = ["RGB", "z-depth", "normals (from depth)"] + (["masks"] if has_masks else [])
    gap, tag_w, head_h, label_h = 6, 14, 26, 20
    width = tag_w + len(columns) * (tile + gap) + gap
    rows = []
    header = np.full((head_h, width, 3), BACKGROUND, np.uint8)
    for c, name in enumerate(columns):
        text(header, name, (tag_w + gap + c * (tile + gap), head_h - 8), 0.55, thick=1)
    rows.append(header)
    for r, (i, rgb, depth, mask) in enumerate(zip(indices, rgbs, depths, masks, strict=True)):
        h, w = rgb.shape[:2]
        blank = np.zeros((h, w, 3), np.uint8)
        tiles = [rgb]
        if depth is not None and depth.shape == (h, w):
            normals, nvalid = normals_from_depth(depth, camera)
            tiles += [colorize_depth(depth, near, far), colorize_normals(normals, nvalid)]
        else:
            tiles += [blank, blank]
        if has_masks:
            tiles.append(colorize_mask(mask, rgb) if mask is not None and mask.shape == (h, w) else blank)
        scaled = [fit(t, tile) for t in tiles]
        th = max(s.shape[0] for s in scaled)
        row = np.full((label_h + th + gap, width, 3), BACKGROUND, np.uint8)
        colour = ROW_COLOURS[r % len(ROW_COLOURS)]
        row[label_h:label_h + th, 2:tag_w - 2] = colour
        for c, s in enumerate(scaled):
            x = tag_w + gap + c * (tile + gap)
            row[label_h:label_h + s.shape[0], x:x + s.shape[1]] = s
        info = f"frame {i}"
        if seq.times is not None and i < len(seq.times):
            info += f"   t = {seq.times[i]:.2f} s"
        if depth is not None and (depth > 0).any():
            dv = depth[depth > 0]
            info += f"   depth {dv.min() * 1000:.1f}-{dv.max() * 1000:.1f} mm, median {np.median(dv) * 1000:.1f} mm"
        text(row, info, (tag_w + gap, label_h - 6), 0.45, colour=tuple(int(0.7 * c) for c in colour))
        rows.append(row)
    bar = np.full((0, width, 3), BACKGROUND, np.uint8)
    if any(d is not None for d in depths):
        cb = depth_colourbar(tile, near, far)
        bar = np.full((cb.shape[0] + 4, width, 3), BACKGROUND, np.uint8)
        x = tag_w + gap + tile + gap
        bar[:cb.shape[0], x:x + tile] = cb
    return np.concatenate(rows + [bar], axis=0)


def pick_frames(indices: list[int], count: int) -> list[int]:
    """`count` frame indices spread evenly over `indices` (first and last included)."""
    if count < 1:
        raise ConfigError(f"--frames must be a positive integer, got {count}")
    if len(indices) <= count:
        return list(indices)
    picks = np.round(np.linspace(0, len(indices) - 1, count)).astype(int)
    return [indices[k] for k in picks]


def title(seq: Sequence, width: int) -> np.ndarray:
    """(54, width, 3) uint8 RGB: the sequence's name and facts (organ, camera, frames, path)."""
    meta = seq.meta or {}
    cam = seq.camera
    img = np.full((54, width, 3), BACKGROUND, np.uint8)
    text(img, seq.root.name, (10, 22), 0.65, thick=2)
    facts = [f"organ {meta.get('organ', '?')}",
             f"camera {cam.name} {cam.width}x{cam.height}",
             f"{len(seq.indices)}/{meta.get('frames', '?')} frames at {seq.fps:g} fps",
             f"seed {meta.get('seed', '?')}"]
    if seq.poses is not None and len(seq.poses) > 1:
        pos = seq.poses[:, :3, 3]
        facts.append(f"path {np.linalg.norm(np.diff(pos, axis=0), axis=1).sum() * 100:.1f} cm")
    if "min_wall_distance_m" in meta:
        facts.append(f"min wall distance {meta['min_wall_distance_m'] * 1000:.1f} mm")
    if meta.get("status") not in (None, "complete"):
        facts.append(f"status: {meta['status']}")
    text(img, "   |   ".join(facts), (10, 44), 0.45)
    return img


__all__ = ["FONT", "contact_sheet", "depth_colourbar", "fit", "pick_frames", "text", "title"]
