"""The named output streams of a sequence: one entry per kind of per-frame file.

Each `Stream` says where its files live (folder, file stem and suffix: the pattern recorded in
meta.json's `files`), how a frame's layers are encoded into it, how a file is decoded again,
when a render writes it, how `synth augment` carries it through a geometric op, and the
encoding block recorded in meta.json. Writing, resume checks, meta.json, augment and preview
loop over `STREAMS`; adding a stream (say, a specular mask) is one entry here plus, if the
renderer or the effects must produce a new layer, that layer.

Frame layers (the dict a stream encodes from, see `FrameLayers`): "rgb" (H, W, 3) uint8,
"depth" (H, W) float32 z-depth in metres (0 = no surface), "labels" (H, W) int (0 = wall,
> 0 = polyp; only with polyps), plus the frame's context (index, camera, poses, depth unit).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from synth.artefacts.classes import ARTEFACT_CLASSES
from synth.ground_truth import forward_flow, normals_from_depth
from synth.io.gt_files import (
    FLOW_PNG_ENCODING,
    NORMALS_PNG_ENCODING,
    encode_flow_png,
    encode_normals_png,
    read_flow_png,
    read_normals_png,
)
from synth.io.images import (
    encode_class_png,
    encode_depth_exr,
    encode_depth_png16,
    encode_mask_png,
    encode_rgb_png,
    encode_scene_flow_exr,
    read_class_png,
    read_depth_exr,
    read_depth_png16,
    read_mask_png,
    read_rgb_png,
    read_scene_flow_exr,
)
from synth.render.interface import SURFACE_MASK, SURFACE_POLYP

INDEX_WIDTH = 6  # sortable up to 1,000,000 frames
FLOW_MAX_PX = 511.0  # range of the KITTI flow encoding


@dataclass(frozen=True)
class StreamOptions:
    """What a render writes beside RGB and depth (from the config's `output` and `polyps`)."""

    write_exr: bool = True
    write_normals: bool = False
    write_flow: bool = False
    write_scene_flow: bool = False
    polyps: bool = False
    artefacts: bool = False  # any artefact on (synth.artefacts): the class map


@dataclass(frozen=True)
class FrameLayers:
    """One frame's layers and the context the derived streams are computed from.

    rgb (H, W, 3) uint8; depth (H, W) float32 metres; labels (H, W) int or None; poses
    (N, 4, 4) camera-to-world of the whole sequence; depth_unit_m: the 16-bit PNG's unit."""

    index: int
    rgb: np.ndarray
    depth: np.ndarray
    labels: np.ndarray | None
    camera: Any
    poses: np.ndarray
    depth_unit_m: float
    # (H, W, 3) float32 metres, camera frame: the seen surface's own motion to frame i + 1
    # (a peristaltic wall); None: a rigid scene
    scene_flow: np.ndarray | None = None
    # (H, W) uint8 artefact class codes (synth.artefacts.classes); None: no artefact is on
    artefacts: np.ndarray | None = None


def _scene_flow(f: FrameLayers) -> bytes:
    flow = f.scene_flow if f.scene_flow is not None else np.zeros((*f.depth.shape, 3), np.float32)
    return encode_scene_flow_exr(flow)


def _flow(f: FrameLayers) -> bytes:
    flow, valid = forward_flow(f.depth, f.poses[f.index], f.poses[f.index + 1], f.camera, scene_flow=f.scene_flow)
    valid &= np.abs(flow).max(axis=-1) < FLOW_MAX_PX
    return encode_flow_png(np.where(valid[..., None], flow, 0.0).astype(np.float32), valid)


def _normals(f: FrameLayers) -> bytes:
    normals, valid = normals_from_depth(f.depth, f.camera)
    return encode_normals_png(normals, valid)


def _artefact_codes(f: FrameLayers) -> np.ndarray:
    if f.artefacts is None or f.artefacts.shape != f.depth.shape:  # encode_class_png checks the dtype
        raise ValueError("the artefacts stream needs the frame's (H, W) class map")
    return f.artefacts


def _depth_png_encoding(meta: dict) -> dict:
    return meta["depth_png"]


@dataclass(frozen=True)
class Stream:
    """One per-frame output: files <folder>/<stem><index><suffix>.

    carry: how `synth augment` treats it through a geometric op (resize, fisheye):
    "image" (the RGB, resampled bilinear / area), "nearest" (every value stays a source value),
    or "drop" (not carried: it depends on pixel coordinates or frame pairs)."""

    name: str
    folder: str
    stem: str
    suffix: str
    description: str
    enabled: Callable[[StreamOptions], bool]
    encode: Callable[[FrameLayers], bytes]
    decode: Callable[[Path, dict], Any]
    carry: str
    encoding: Callable[[StreamOptions], dict | None] = lambda options: None
    meta_key: str | None = None  # the meta.json block that documents the encoding
    pairwise: bool = False  # computed from frames i and i + 1: the last frame has no file

    def pattern(self, width: int = INDEX_WIDTH) -> str:
        """The file pattern relative to the sequence folder, as recorded in meta.json."""
        return f"{self.folder}/{self.stem}{{index:0{width}d}}{self.suffix}"

    def path(self, root: Path, index: int, width: int = INDEX_WIDTH) -> Path:
        return root / self.pattern(width).format(index=index)


def _unit(meta: dict) -> float:
    return float(meta["depth_png"]["unit_m"])


# In reading order; a render writes each frame's files in reverse order, so that the RGB frame
# (which readers index by) is the last file of a frame to appear.
STREAMS: tuple[Stream, ...] = (
    Stream("rgb", "Frames", "image_", ".png", "8-bit RGB frame",
           enabled=lambda o: True, encode=lambda f: encode_rgb_png(f.rgb),
           decode=lambda p, meta: read_rgb_png(p), carry="image"),
    Stream("depth_png", "Pixelwise Depths", "aov_image_", ".png", "16-bit z-depth, depth_png.unit_m per count",
           enabled=lambda o: True, encode=lambda f: encode_depth_png16(f.depth, f.depth_unit_m),
           decode=lambda p, meta: read_depth_png16(p, _unit(meta)), carry="nearest"),
    Stream("depth_exr", "Pixelwise Depths", "depth_", ".exr", "float32 z-depth in metres (channel Z)",
           enabled=lambda o: o.write_exr, encode=lambda f: encode_depth_exr(f.depth),
           decode=lambda p, meta: read_depth_exr(p), carry="nearest",
           encoding=lambda o: {"channel": "Z", "dtype": "float32", "unit": "m"}, meta_key="depth_exr"),
    Stream("mask", "Masks", "mask_", ".png", "8-bit polyp mask, 255 = polyp",
           enabled=lambda o: o.polyps, encode=lambda f: encode_mask_png((f.labels & SURFACE_MASK) == SURFACE_POLYP),
           decode=lambda p, meta: read_mask_png(p), carry="nearest"),
    Stream("artefacts", "Artefacts", "artefact_", ".png", "8-bit artefact class codes (synth.artefacts.classes)",
           enabled=lambda o: o.artefacts, encode=lambda f: encode_class_png(_artefact_codes(f)),
           decode=lambda p, meta: read_class_png(p), carry="nearest",
           encoding=lambda o: {"dtype": "uint8", "codes": dict(ARTEFACT_CLASSES)}, meta_key="artefacts_png"),
    Stream("normals", "Normals", "normal_", ".png", "camera-frame surface normals from the depth",
           enabled=lambda o: o.write_normals, encode=_normals,
           decode=lambda p, meta: read_normals_png(p), carry="nearest",
           encoding=lambda o: NORMALS_PNG_ENCODING, meta_key="normals_png"),
    Stream("flow", "Flow", "flow_", ".png", "forward optical flow frame i -> i + 1 (KITTI 16-bit)",
           enabled=lambda o: o.write_flow, encode=_flow,
           decode=lambda p, meta: read_flow_png(p), carry="drop",
           encoding=lambda o: FLOW_PNG_ENCODING, meta_key="flow_png", pairwise=True),
    Stream("scene_flow", "SceneFlow", "scene_flow_", ".exr",
           "3D motion of each pixel's surface point to frame i + 1 (float32 X, Y, Z metres, camera i axes)",
           enabled=lambda o: o.write_scene_flow, encode=_scene_flow,
           decode=lambda p, meta: read_scene_flow_exr(p), carry="drop",
           encoding=lambda o: SCENE_FLOW_EXR_ENCODING, meta_key="scene_flow_exr", pairwise=True),
)
SCENE_FLOW_EXR_ENCODING = {
    "channels": "X, Y, Z", "dtype": "float32", "unit": "m", "frame": "camera i (OpenCV axes)",
    "meaning": "p_(i+1) - p_i of the surface point seen at the pixel in frame i (its own motion, camera "
               "motion excluded); 0 where there is no surface; all 0 for a rigid scene",
}
STREAM_NAMES = tuple(s.name for s in STREAMS)
BY_NAME: dict[str, Stream] = {s.name: s for s in STREAMS}


def stream(name: str) -> Stream:
    """The stream called `name`; KeyError names the allowed ones."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise KeyError(f"unknown stream {name!r}; allowed: {', '.join(STREAM_NAMES)}") from None


def enabled_streams(options: StreamOptions) -> tuple[Stream, ...]:
    return tuple(s for s in STREAMS if s.enabled(options))


def frame_streams(options: StreamOptions, index: int, frames: int) -> tuple[Stream, ...]:
    """The streams with a file for frame `index` of a `frames`-frame sequence, reading order."""
    return tuple(s for s in enabled_streams(options) if not (s.pairwise and index + 1 >= frames))


def encode_frame(layers: FrameLayers, options: StreamOptions) -> list[tuple[Stream, bytes]]:
    """The encoded files of one frame, in writing order (RGB last)."""
    todo = frame_streams(options, layers.index, len(layers.poses))
    return [(s, s.encode(layers)) for s in reversed(todo)]
