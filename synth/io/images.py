"""RGB PNG, 16-bit depth PNG and float32 EXR depth: encoders, writers and matching readers."""

from __future__ import annotations

import io
from pathlib import Path

import cv2
import numpy as np
import OpenEXR

from synth.io.atomic import atomic_write_bytes
from synth.io.png import encode_png

DEPTH_PNG_MAX = 65535
# Float32 depth mantissas hardly compress (ZIP saved 3% at 5x the time): store uncompressed.
EXR_COMPRESSION = OpenEXR.NO_COMPRESSION


def encode_rgb_png(rgb: np.ndarray) -> bytes:
    """(H, W, 3) uint8 RGB -> 8-bit PNG bytes."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"RGB frame must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    return encode_png(rgb)


def write_rgb_png(path: str | Path, rgb: np.ndarray) -> None:
    """(H, W, 3) uint8 RGB -> 8-bit PNG file."""
    atomic_write_bytes(path, encode_rgb_png(rgb))


def encode_mask_png(mask: np.ndarray) -> bytes:
    """(H, W) bool mask -> 8-bit grey PNG bytes (255 = inside, 0 = outside)."""
    if mask.dtype != np.bool_ or mask.ndim != 2:
        raise ValueError(f"mask must be (H, W) bool, got {mask.shape} {mask.dtype}")
    return encode_png(mask.astype(np.uint8) * 255)


def write_mask_png(path: str | Path, mask: np.ndarray) -> None:
    """(H, W) bool mask -> 8-bit PNG file (255 / 0)."""
    atomic_write_bytes(path, encode_mask_png(mask))


def read_mask_png(path: str | Path) -> np.ndarray:
    """8-bit mask PNG -> (H, W) bool (pixel >= 128)."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None or img.ndim != 2 or img.dtype != np.uint8:
        raise ValueError(f"{path}: not an 8-bit single-channel mask PNG")
    return img >= 128


def encode_class_png(classes: np.ndarray) -> bytes:
    """(H, W) uint8 class codes -> 8-bit grey PNG bytes (the codes as they are)."""
    if classes.dtype != np.uint8 or classes.ndim != 2:
        raise ValueError(f"class map must be (H, W) uint8, got {classes.shape} {classes.dtype}")
    return encode_png(classes)


def read_class_png(path: str | Path) -> np.ndarray:
    """8-bit class PNG -> (H, W) uint8 codes."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None or img.ndim != 2 or img.dtype != np.uint8:
        raise ValueError(f"{path}: not an 8-bit single-channel class PNG")
    return img


def read_rgb_png(path: str | Path) -> np.ndarray:
    """8-bit PNG (or JPEG) -> (H, W, 3) uint8 RGB."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise OSError(f"cannot read image {path}")
    return bgr[..., ::-1].copy()


def _check_depth(depth: np.ndarray) -> None:
    if depth.dtype != np.float32 or depth.ndim != 2:
        raise ValueError(f"depth must be (H, W) float32, got {depth.shape} {depth.dtype}")
    if not np.all(np.isfinite(depth)) or depth.min(initial=0.0) < 0:
        raise ValueError("depth must be finite and >= 0 (0 = no surface)")


def quantize_depth(depth: np.ndarray, unit_m: float) -> np.ndarray:
    """Metres -> uint16 counts of `unit_m`, saturating at 65535; 0 stays 0 (no surface)."""
    _check_depth(depth)
    counts = depth.astype(np.float64)
    np.divide(counts, unit_m, out=counts)
    np.rint(counts, out=counts)  # half to even, as np.round
    np.clip(counts, 0, DEPTH_PNG_MAX, out=counts)
    np.maximum(counts, depth > 0, out=counts)  # a surface closer than unit_m / 2 is 1, not "no surface"
    return counts.astype(np.uint16)


def encode_depth_png16(depth: np.ndarray, unit_m: float) -> bytes:
    """(H, W) float32 metres -> 16-bit PNG bytes of depth / unit_m (rounded, saturated)."""
    return encode_png(quantize_depth(depth, unit_m))


def write_depth_png16(path: str | Path, depth: np.ndarray, unit_m: float) -> None:
    atomic_write_bytes(path, encode_depth_png16(depth, unit_m))


def read_depth_png16(path: str | Path, unit_m: float) -> np.ndarray:
    """16-bit depth PNG -> (H, W) float32 metres."""
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None or raw.dtype != np.uint16 or raw.ndim != 2:
        raise OSError(f"{path} is not a single-channel 16-bit PNG")
    return (raw.astype(np.float64) * unit_m).astype(np.float32)


def encode_depth_exr(depth: np.ndarray) -> bytes:
    """(H, W) float32 metres -> single-channel ('Z') float32 EXR bytes (uncompressed)."""
    _check_depth(depth)
    header = {"compression": EXR_COMPRESSION, "type": OpenEXR.scanlineimage}
    stream = io.BytesIO()
    with OpenEXR.File(header, {"Z": np.ascontiguousarray(depth)}) as exr:
        exr.write(stream)
    return stream.getvalue()


def write_depth_exr(path: str | Path, depth: np.ndarray) -> None:
    atomic_write_bytes(path, encode_depth_exr(depth))


def encode_scene_flow_exr(flow: np.ndarray) -> bytes:
    """(H, W, 3) float32 metres (camera-frame X, Y, Z motion) -> 3-channel float32 EXR bytes."""
    if flow.dtype != np.float32 or flow.ndim != 3 or flow.shape[2] != 3 or not np.all(np.isfinite(flow)):
        raise ValueError(f"scene flow must be finite (H, W, 3) float32, got {flow.shape} {flow.dtype}")
    header = {"compression": EXR_COMPRESSION, "type": OpenEXR.scanlineimage}
    stream = io.BytesIO()
    channels = {c: np.ascontiguousarray(flow[..., k]) for k, c in enumerate("XYZ")}
    with OpenEXR.File(header, channels) as exr:
        exr.write(stream)
    return stream.getvalue()


def read_scene_flow_exr(path: str | Path) -> np.ndarray:
    """EXR written by `encode_scene_flow_exr` -> (H, W, 3) float32 metres."""
    with OpenEXR.File(str(path)) as exr:
        channels = exr.channels()
        if not all(c in channels for c in "XYZ"):
            raise OSError(f"{path} has no X, Y, Z channels (has {sorted(channels)})")
        return np.stack([np.array(channels[c].pixels, dtype=np.float32) for c in "XYZ"], axis=-1)


def read_depth_exr(path: str | Path) -> np.ndarray:
    """EXR written by `write_depth_exr` -> (H, W) float32 metres."""
    with OpenEXR.File(str(path)) as exr:
        channels = exr.channels()
        if "Z" not in channels:
            raise OSError(f"{path} has no 'Z' channel (has {sorted(channels)})")
        return np.array(channels["Z"].pixels, dtype=np.float32)
