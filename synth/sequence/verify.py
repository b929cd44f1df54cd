"""What `--resume` keeps: every frame file checked to be whole before it is trusted.

Each file is written atomically (a renamed temporary file), so an interrupted render leaves
whole files or none; but a file can still be damaged afterwards (a crash before the data
reached the disk, a copy cut short, a hand edit). The checks are cheap enough for thousands of
frames (a stat and two small reads per file; see `scan_frames` for the cost), and read the
files themselves, so the sequence folder holds no extra file (no manifest):

- PNG: the signature, IHDR's width and height equal to the frame's, the stream's bit depth and
  colour type (the one most of its files have), and an IEND chunk closing the file (a PNG cut
  anywhere ends without one);
- EXR (single-part scanline): the magic number, dataWindow equal to the frame's size, and the
  offset table's last chunk ending exactly at the end of the file;
- the `recent` frames written last (by modification time: the ones an interruption is most
  likely to have hit) are decoded in full.
"""

from __future__ import annotations

import math
import os
import struct
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from synth.sequence.layout import SequenceLayout
from synth.sequence.streams import Stream, StreamOptions, frame_streams

DECODE_RECENT = 16  # frames decoded in full: the last ones written
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_IEND = b"\x00\x00\x00\x00IEND\xaeB`\x82"
EXR_MAGIC = b"\x76\x2f\x31\x01"
EXR_TILED, EXR_LONG_NAMES, EXR_NON_IMAGE, EXR_MULTIPART = 0x200, 0x400, 0x800, 0x1000
# scanlines per chunk by compression (OpenEXR: NO, RLE, ZIPS, ZIP, PIZ, PXR24, B44, B44A, DWAA, DWAB)
EXR_LINES_PER_CHUNK = {0: 1, 1: 1, 2: 1, 3: 16, 4: 32, 5: 16, 6: 32, 7: 32, 8: 32, 9: 256}
EXR_HEADER_READ = 4096  # synth's headers are ~400 bytes; the offset table often follows in the same read
EXR_HEADER_MAX = 1 << 20


@dataclass
class FrameScan:
    """The frames of a sequence stream folder: `kept` (every file present and whole),
    `missing` (a file absent) and `damaged` (frame -> why: a file present but not whole)."""

    kept: list[int] = field(default_factory=list)
    missing: list[int] = field(default_factory=list)
    damaged: dict[int, str] = field(default_factory=dict)

    @property
    def todo(self) -> list[int]:
        """The frames to render, ascending."""
        return sorted([*self.missing, *self.damaged])


def png_header(head: bytes) -> tuple[int, int, int, int] | None:
    """(width, height, bit depth, colour type) from a PNG's first 29 bytes, or None."""
    if len(head) < 29 or head[:8] != PNG_SIGNATURE or head[12:16] != b"IHDR":
        return None
    width, height, depth, colour = struct.unpack(">IIBB", head[16:26])
    return width, height, depth, colour


def _png_problem(f, size: int, shape: tuple[int, int]) -> tuple[str | None, tuple | None]:
    head = f.read(29)
    ihdr = png_header(head)
    if ihdr is None:
        return "not a PNG file", None
    if (ihdr[1], ihdr[0]) != shape:
        return f"{ihdr[0]}x{ihdr[1]} pixels, the frames are {shape[1]}x{shape[0]}", None
    if size < 29 + 12 + len(PNG_IEND):
        return f"truncated ({size} bytes)", None
    f.seek(size - len(PNG_IEND))
    if f.read(len(PNG_IEND)) != PNG_IEND:
        return f"truncated or damaged ({size} bytes, no IEND chunk at the end)", None
    return None, ihdr[2:]


def _exr_problem(f, size: int, shape: tuple[int, int]) -> str | None:
    head = f.read(EXR_HEADER_READ)
    problem = _exr_layout_problem(f, head, size, shape)
    if problem == "truncated or damaged header" and len(head) == EXR_HEADER_READ < size:
        f.seek(0)  # a larger header than synth writes
        problem = _exr_layout_problem(f, f.read(EXR_HEADER_MAX), size, shape)
    return problem


def _exr_layout_problem(f, head: bytes, size: int, shape: tuple[int, int]) -> str | None:
    if head[:4] != EXR_MAGIC:
        return "not an EXR file"
    flags = struct.unpack("<I", head[4:8])[0]
    if flags & (EXR_TILED | EXR_MULTIPART | EXR_NON_IMAGE):
        return None  # not what synth writes: the size check only
    pos, attrs = 8, {}
    while True:
        end = head.find(b"\0", pos)
        if end < 0:
            return "truncated or damaged header"
        if end == pos:  # the empty name ending the header
            pos += 1
            break
        name = head[pos:end]
        t_end = head.find(b"\0", end + 1)
        if t_end < 0 or t_end + 5 > len(head):
            return "truncated or damaged header"
        n = struct.unpack("<i", head[t_end + 1:t_end + 5])[0]
        value_at = t_end + 5
        if n < 0 or value_at + n > len(head):
            return "truncated or damaged header"
        attrs[name] = head[value_at:value_at + n]
        pos = value_at + n
    try:
        xmin, ymin, xmax, ymax = struct.unpack("<iiii", attrs[b"dataWindow"])
        compression = attrs[b"compression"][0]
    except (KeyError, struct.error, IndexError):
        return "damaged header (no dataWindow or compression)"
    if (ymax - ymin + 1, xmax - xmin + 1) != shape:
        return f"{xmax - xmin + 1}x{ymax - ymin + 1} pixels, the frames are {shape[1]}x{shape[0]}"
    lines = EXR_LINES_PER_CHUNK.get(compression)
    if lines is None:
        return None
    chunks = math.ceil(shape[0] / lines)
    table_end = pos + 8 * chunks
    if table_end > size:
        return f"truncated ({size} bytes)"
    if table_end <= len(head):
        table = head[pos:table_end]
    else:
        f.seek(pos)
        table = f.read(8 * chunks)
    offsets = struct.unpack(f"<{chunks}Q", table)
    last = max(offsets)
    if min(offsets) < table_end or last + 8 > size:
        return f"truncated or damaged ({size} bytes, chunk offsets beyond the end)"
    f.seek(last)
    _, data = struct.unpack("<ii", f.read(8))
    if last + 8 + data != size:
        return f"truncated or damaged ({size} bytes, the last chunk ends at {last + 8 + data})"
    return None


def file_problem(path: Path, size: int, shape: tuple[int, int]) -> tuple[str | None, tuple | None]:
    """Why the frame file `path` (`size` bytes) is not whole, or None; and, for a PNG, its
    (bit depth, colour type). `shape`: the frames' (height, width)."""
    if size == 0:
        return "empty", None
    try:
        with open(path, "rb") as f:
            if path.suffix.lower() == ".png":
                return _png_problem(f, size, shape)
            if path.suffix.lower() == ".exr":
                return _exr_problem(f, size, shape), None
    except (OSError, struct.error) as exc:
        return f"unreadable ({exc})", None
    return None, None


def _decode_problem(s: Stream, path: Path, shape: tuple[int, int], unit_m: float) -> str | None:
    try:
        data = s.decode(path, {"depth_png": {"unit_m": unit_m}})
    except Exception as exc:  # noqa: BLE001 - any decoding failure means a damaged file
        return f"does not decode ({type(exc).__name__}: {exc})"
    got = getattr(data, "shape", None)
    if isinstance(data, tuple):  # (values, valid) of the ground-truth decoders
        got = getattr(data[0], "shape", None)
    if got is None or tuple(got[:2]) != shape:
        return f"decodes to shape {got}, the frames are {shape}"
    return None


def scan_frames(layout: SequenceLayout, options: StreamOptions, frames: int, shape: tuple[int, int],
                depth_unit_m: float, indices: Iterable[int] | None = None, recent: int = DECODE_RECENT) -> FrameScan:
    """Check the files of frames `indices` (default all) of a `frames`-frame sequence in
    `layout`, written with stream `options`, frames of `shape` (height, width).

    Cost, measured for 2000 frames of 320x320 (RGB, 16-bit depth PNG and EXR: 6000 files, on a
    2-core VM's ext4): 0.45-0.7 s with the files in the page cache (0.35-0.6 s of header checks,
    ~0.1 s decoding the last 16 frames), 2.6 s right after dropping the caches; checking only
    that the files exist took 0.07-0.15 s."""
    scan = FrameScan()
    stats: dict[int, list[tuple[Stream, Path, os.stat_result]]] = {}
    headers: dict[str, Counter] = {}
    png_kind: dict[tuple[int, str], tuple] = {}
    for i in range(frames) if indices is None else indices:
        entries = []
        for s in frame_streams(options, i, frames):
            p = s.path(layout.root, i)
            try:
                entries.append((s, p, os.stat(p)))
            except OSError:
                entries = None
                break
        if entries is None:
            scan.missing.append(i)
            continue
        problem = None
        for s, p, st in entries:
            why, kind = file_problem(p, st.st_size, shape)
            if why is not None:
                problem = f"{p.relative_to(layout.root)}: {why}"
                break
            if kind is not None:
                headers.setdefault(s.name, Counter())[kind] += 1
                png_kind[(i, s.name)] = kind
        if problem is not None:
            scan.damaged[i] = problem
        else:
            stats[i] = entries
    usual = {name: c.most_common(1)[0][0] for name, c in headers.items()}
    for i, entries in stats.items():
        for s, p, _ in entries:
            kind = png_kind.get((i, s.name))
            if kind is not None and kind != usual[s.name]:
                scan.damaged[i] = (f"{p.relative_to(layout.root)}: bit depth {kind[0]}, colour type {kind[1]}; "
                                   f"the stream's files have {usual[s.name][0]}, {usual[s.name][1]}")
                break
    candidates = [i for i in stats if i not in scan.damaged]
    newest = sorted(candidates, key=lambda i: max(st.st_mtime_ns for _, _, st in stats[i]), reverse=True)[:recent]
    for i in newest:
        for s, p, _ in stats[i]:
            why = _decode_problem(s, p, shape, depth_unit_m)
            if why is not None:
                scan.damaged[i] = f"{p.relative_to(layout.root)}: {why}"
                break
    scan.kept = [i for i in stats if i not in scan.damaged]
    return scan


def describe_resume(scan: FrameScan, frames: int, show: int = 3) -> str:
    """One line on what a resume keeps and renders again."""
    text = f"resume: {len(scan.kept)} of {frames} frames kept, {len(scan.todo)} to render"
    if scan.damaged:
        reasons = "; ".join(scan.damaged[i] for i in sorted(scan.damaged)[:show])
        more = f"; and {len(scan.damaged) - show} more" if len(scan.damaged) > show else ""
        text += f" ({len(scan.damaged)} damaged, rendered again: {reasons}{more})"
    return text


__all__ = ["DECODE_RECENT", "FrameScan", "describe_resume", "file_problem", "png_header", "scan_frames"]
