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
from synth.sequence.guard import check_output

MAX_SHEET_FRAMES = 64  # rows of the contact sheet
TILE_RANGE_PX = (32, 1024)  # contact-sheet tile side: 64 rows x 4 tiles of 1024 px is ~800 MB of RGB already


def default_output(seq_root: Path, suffix: str) -> Path:
    """Where a tool writes for the sequence `seq_root` by default: beside the folder, never in
    it (<parent>/<name>.preview<suffix>), since no command writes into its input."""
    return seq_root.parent / f"{seq_root.name}.preview{suffix}"


def output_path(seq: Sequence, out: str | Path | None, default_name: str, kind: str) -> Path:
    """The file a tool writes for `seq`: `out` (default: default_output, beside the sequence
    folder), checked to have default_name's suffix, to lie in an existing folder, and to lie
    outside the sequence and any other sequence or run folder (synth.sequence.guard). Raises
    ConfigError."""
    suffix = Path(default_name).suffix
    path = Path(out) if out is not None else default_output(seq.root, suffix)
    if path.suffix.lower() != suffix:
        raise ConfigError(f"{kind} output must end in {suffix}, got {str(path)!r}")
    real = check_output(path, inputs=[seq.root], what=f"{kind} output")
    if not real.parent.is_dir():
        raise ConfigError(f"output folder {str(path.parent)!r} does not exist")
    if real.is_dir():
        raise ConfigError(f"{kind} output {str(path)!r} is a folder; give a file name ending in {suffix}")
    return path


def preview_sequence(
    seq_dir: str | Path,
    out_png: str | Path | None = None,
    mesh: Any | None = None,
    frames: int = 4,
    tile: int = 256,
    max_faces: int = 150_000,
    allow_partial: bool = False,
) -> Path:
    """Write one PNG summarising the sequence in `seq_dir`; returns its path.

    out_png: default <seq_dir's parent>/<name>.preview.png. mesh: the organ as a trimesh.Trimesh (world
    metres); default: rebuilt from meta.json's config with `synth.scene.build_scene` (about
    1-2 s). frames: how many frames the contact sheet shows (spread over the sequence); tile:
    their size in pixels. max_faces: the mesh is decimated (quadric clustering) for display
    beyond this. allow_partial: also show an unfinished folder (status 'rendering' or
    'augmenting'). Raises DataError for a folder that is not a (finished) synth sequence,
    ConfigError for bad arguments.
    """
    if not 1 <= frames <= MAX_SHEET_FRAMES:
        raise ConfigError(f"--frames must be an integer in 1..{MAX_SHEET_FRAMES} (rows of the contact sheet), "
                          f"got {frames}")
    if not TILE_RANGE_PX[0] <= tile <= TILE_RANGE_PX[1]:
        raise ConfigError(f"--tile must be in {TILE_RANGE_PX[0]}..{TILE_RANGE_PX[1]} pixels, got {tile}")
    seq = open_sequence(seq_dir, allow_partial=allow_partial)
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
    parser.add_argument("--out", metavar="PNG", help="output PNG, outside the sequence folder "
                                                     "(default SEQ.preview.png beside it)")
    parser.add_argument("--frames", type=int, default=4,
                        help=f"frames on the contact sheet, 1..{MAX_SHEET_FRAMES} (default 4)")
    parser.add_argument("--tile", type=int, default=256,
                        help=f"contact-sheet tile size in pixels, {TILE_RANGE_PX[0]}..{TILE_RANGE_PX[1]} (default 256)")
    parser.add_argument("--allow-partial", action="store_true",
                        help="also preview an unfinished folder (a render or augment in progress or interrupted)")


def run_preview(args: argparse.Namespace) -> Path:
    """Run `synth preview` from parsed arguments; returns the PNG path. Raises ConfigError / DataError."""
    return preview_sequence(args.seq, args.out, frames=args.frames, tile=args.tile,
                            allow_partial=args.allow_partial)


__all__ = ["add_preview_arguments", "default_output", "output_path", "preview_sequence", "run_preview"]
