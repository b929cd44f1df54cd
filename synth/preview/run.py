"""`preview_sequence`: the one-picture summary of a sequence (3-D views beside the contact sheet); CLI.

The sequence is opened with `synth.sequence.open_sequence`; its camera (the one stored in
meta.json) is used for the normals from depth and the frustums alike.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from synth.errors import ConfigError
from synth.io.atomic import atomic_write_bytes
from synth.io.images import encode_rgb_png
from synth.preview.colour import BACKGROUND
from synth.preview.sheet import contact_sheet, pick_frames, text, title
from synth.preview.view3d import organ_mesh, render_3d
from synth.sequence import Sequence, open_sequence


def output_path(seq: Sequence, out: str | Path | None, default_name: str, kind: str) -> Path:
    """The file a tool writes for `seq`: `out` (default <sequence folder>/`default_name`),
    checked to have default_name's suffix and an existing folder. Raises ConfigError."""
    path = Path(out) if out is not None else seq.root / default_name
    suffix = Path(default_name).suffix
    if path.suffix.lower() != suffix:
        raise ConfigError(f"{kind} output must end in {suffix}, got {str(path)!r}")
    if not path.parent.is_dir():
        raise ConfigError(f"output folder {str(path.parent)!r} does not exist")
    return path


def preview_sequence(
    seq_dir: str | Path,
    out_png: str | Path | None = None,
    mesh: Any | None = None,
    frames: int = 4,
    tile: int = 256,
    max_faces: int = 150_000,
) -> Path:
    """Write one PNG summarising the sequence in `seq_dir`; returns its path.

    out_png: default <seq_dir>/preview.png. mesh: the organ as a trimesh.Trimesh (world
    metres); default: rebuilt from meta.json's config with `synth.scene.build_scene` (about
    1-2 s). frames: how many frames the contact sheet shows (spread over the sequence); tile:
    their size in pixels. max_faces: the mesh is decimated (quadric clustering) for display
    beyond this. Raises DataError for a folder that is not a synth sequence, ConfigError for
    bad arguments.
    """
    seq = open_sequence(seq_dir)
    out = output_path(seq, out_png, "preview.png", "preview")
    chosen = pick_frames(seq.indices, frames)
    if mesh is None:
        mesh = organ_mesh(seq.meta)
    sheet = contact_sheet(seq, chosen, seq.camera, tile)
    height = sheet.shape[0]
    side = int(np.clip(height * 0.55, 360, 900)) // 2 * 2
    if seq.poses is not None and len(seq.poses):
        view3d = render_3d(mesh, seq.poses, chosen, seq.camera, (side, height), max_faces)
    else:
        view3d = np.full((height, side, 3), BACKGROUND, np.uint8)
        text(view3d, "no poses found", (20, 40), 0.7)
    body = np.concatenate([view3d, np.full((height, 8, 3), BACKGROUND, np.uint8), sheet], axis=1)
    image = np.concatenate([title(seq, body.shape[1]), body], axis=0)
    atomic_write_bytes(out, encode_rgb_png(image))
    return out


def add_preview_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `synth preview SEQ [--out PNG] [--frames N] [--tile PX]`."""
    parser.add_argument("seq", metavar="SEQ", help="sequence folder written by synth render")
    parser.add_argument("--out", metavar="PNG", help="output PNG (default SEQ/preview.png)")
    parser.add_argument("--frames", type=int, default=4, help="frames on the contact sheet (default 4)")
    parser.add_argument("--tile", type=int, default=256, help="contact-sheet tile size in pixels (default 256)")


def run_preview(args: argparse.Namespace) -> Path:
    """Run `synth preview` from parsed arguments; returns the PNG path. Raises ConfigError / DataError."""
    if args.tile < 32:
        raise ConfigError(f"--tile must be at least 32 pixels, got {args.tile}")
    return preview_sequence(args.seq, args.out, frames=args.frames, tile=args.tile)


__all__ = ["add_preview_arguments", "output_path", "preview_sequence", "run_preview"]
