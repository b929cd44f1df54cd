"""MP4 of a rendered sequence: each RGB frame beside its colour-mapped z-depth.

Written with OpenCV's VideoWriter and the MPEG-4 Part 2 codec ('mp4v'), which the
opencv-python-headless wheels ship through their bundled FFmpeg, so no extra dependency is
needed. The file is written under a temporary name in the target folder and renamed when
complete (readers never see a partial video). The sequence is read with
`synth.sequence.open_sequence`; the colours are the preview's (`synth.preview.colour`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from synth.errors import ConfigError
from synth.io.atomic import atomic_write
from synth.preview.colour import BACKGROUND, TEXT, colorize_depth, depth_range
from synth.preview.run import output_path
from synth.preview.sheet import pick_frames, text
from synth.progress import progress_bar
from synth.sequence import Sequence, open_sequence

FOURCC = "mp4v"
DEPTH_RANGE_SAMPLES = 16  # frames read to fix the shared depth colour scale


def video_frame(seq: Sequence, index: int, near: float, far: float) -> np.ndarray:
    """(H, 2W + gap, 3) uint8 RGB: frame `index` and its depth (log turbo scale near..far metres),
    with the frame number, time and depth scale written in a strip below."""
    rgb = seq.rgb(index)
    h, w = rgb.shape[:2]
    depth = seq.depth(index)
    depth_rgb = colorize_depth(depth, near, far) if depth is not None and depth.shape == (h, w) else np.zeros_like(rgb)
    gap, strip = 4, 22
    out = np.full((h + strip, 2 * w + gap, 3), BACKGROUND, np.uint8)
    out[:h, :w] = rgb
    out[:h, w + gap:] = depth_rgb
    label = f"frame {index}"
    if seq.times is not None and index < len(seq.times):
        label += f"  t = {seq.times[index]:.2f} s"
    text(out, label, (4, h + 16), 0.45, TEXT)
    scale = f"depth {near * 1000:.0f}-{far * 1000:.0f} mm (log)"
    text(out, scale, (w + gap + 4, h + 16), 0.45, TEXT)
    # Even sizes: many MPEG-4 decoders and players require them.
    return np.pad(out, ((0, out.shape[0] % 2), (0, out.shape[1] % 2), (0, 0)), constant_values=BACKGROUND[0])


def write_video(seq_dir: str | Path, out_mp4: str | Path | None = None, fps: float | None = None,
                progress: bool = True) -> Path:
    """Write an MP4 of every frame of the sequence in `seq_dir` beside its depth; returns its path.

    out_mp4: default <seq_dir>/preview.mp4. fps: frames per second of the video (default: the
    camera's frame rate from meta.json). The depth colour scale (1st-99th percentile of
    depth over up to 16 frames spread over the sequence) is shared by all frames. Raises
    DataError for a folder that is not a sequence, ConfigError for bad arguments, OSError if
    the video cannot be encoded.
    """
    seq = open_sequence(seq_dir)
    out = output_path(seq, out_mp4, "preview.mp4", "video")
    fps = seq.fps if fps is None else float(fps)
    if not (np.isfinite(fps) and fps > 0):
        raise ConfigError(f"--fps must be a positive number, got {fps}")
    samples = [seq.depth(i) for i in pick_frames(seq.indices, DEPTH_RANGE_SAMPLES)]
    near, far = depth_range([d for d in samples if d is not None])
    first = video_frame(seq, seq.indices[0], near, far)
    size = (first.shape[1], first.shape[0])

    def encode(tmp: Path) -> None:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*FOURCC), fps, size)
        if not writer.isOpened():
            raise OSError(f"OpenCV cannot open an {FOURCC!r} video writer for {tmp.name}")
        try:
            for k, i in enumerate(progress_bar(seq.indices, unit="frame", desc=out.name, enabled=progress)):
                frame = first if k == 0 else video_frame(seq, i, near, far)
                if (frame.shape[1], frame.shape[0]) != size:
                    raise ConfigError(f"frame {i} has size {frame.shape[1]}x{frame.shape[0]}, expected {size}")
                writer.write(np.ascontiguousarray(frame[..., ::-1]))
        finally:
            writer.release()
        if tmp.stat().st_size == 0:
            raise OSError(f"OpenCV wrote an empty video for {out}")

    atomic_write(out, encode)
    return out


def add_video_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `synth video SEQ [--out MP4] [--fps N] [--no-progress]`."""
    parser.add_argument("seq", metavar="SEQ", help="sequence folder written by synth render")
    parser.add_argument("--out", metavar="MP4", help="output MP4 (default SEQ/preview.mp4)")
    parser.add_argument("--fps", type=float, help="video frame rate (default: the camera's fps)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run_video(args: argparse.Namespace) -> Path:
    """Run `synth video` from parsed arguments; returns the MP4 path. Raises ConfigError / DataError."""
    return write_video(args.seq, args.out, fps=args.fps, progress=not args.no_progress)
