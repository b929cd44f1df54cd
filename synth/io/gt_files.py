"""Files for the ground-truth extras: surface normals and optical flow (writers and readers).

Encodings (each writer has a matching reader; the dicts `NORMALS_PNG_ENCODING`,
`NORMALS_EXR_ENCODING`, `FLOW_PNG_ENCODING` and `FLOW_FLO_ENCODING` say the same for meta.json):

Normals, 16-bit PNG (`write_normals_png`): three channels R, G, B = camera-frame n_x, n_y, n_z
(OpenCV frame: x right, y down, z forward; normals point toward the camera), each component
n in [-1, 1] stored as round((n + 1) / 2 * 65535). (0, 0, 0) marks pixels without a normal
(no unit vector encodes to it: it would be n = (-1, -1, -1)). Quantisation error per component
<= 1 / 65535, angle error < 3e-5 rad; the reader renormalises to unit length.

Normals, float32 EXR (`write_normals_exr`): channels 'R', 'G', 'B' = n_x, n_y, n_z, uncompressed;
(0, 0, 0) = no normal. Lossless.

Flow, 16-bit PNG in the KITTI 2015 convention (`write_flow_png`): R = u * 64 + 2^15,
G = v * 64 + 2^15 (rounded), B = 1 where the flow is valid, 0 where not (R = G = 0 there).
u, v in pixels of the written image (u right, v down), range [-512, 511.98]; quantisation
error <= 1/128 px. Readable by every KITTI flow loader.

Flow, Middlebury `.flo` (`write_flo`): the float32 tag 202021.25 ('PIEH'), int32 width,
int32 height, then float32 (u, v) pairs row by row, little-endian. Lossless; invalid pixels
hold 1e10 (Middlebury's "unknown flow", > 1e9).
"""

from __future__ import annotations

import io
from pathlib import Path

import cv2
import numpy as np
import OpenEXR

from synth.io.atomic import atomic_write_bytes
from synth.io.images import EXR_COMPRESSION
from synth.io.png import encode_png

PNG16_MAX = 65535
FLOW_PNG_SCALE = 64.0
FLOW_PNG_OFFSET = 2**15
FLOW_PNG_MIN = -FLOW_PNG_OFFSET / FLOW_PNG_SCALE  # -512 px
FLOW_PNG_MAX = (PNG16_MAX - FLOW_PNG_OFFSET) / FLOW_PNG_SCALE  # 511.984375 px
FLO_TAG = 202021.25
FLO_UNKNOWN = 1e10
FLO_UNKNOWN_THRESHOLD = 1e9
UNIT_NORM_TOLERANCE = 1e-3

NORMALS_PNG_ENCODING = {
    "dtype": "uint16", "channels": "R,G,B = n_x,n_y,n_z (camera frame, OpenCV axes, toward the camera)",
    "encode": "round((n + 1) / 2 * 65535)", "decode": "c / 65535 * 2 - 1, renormalised", "invalid": [0, 0, 0],
}
NORMALS_EXR_ENCODING = {"dtype": "float32", "channels": "R,G,B = n_x,n_y,n_z", "invalid": [0, 0, 0]}
FLOW_PNG_ENCODING = {
    "convention": "KITTI 2015", "dtype": "uint16", "channels": "R = u*64 + 32768, G = v*64 + 32768, B = valid (0/1)",
    "unit": "px", "range_px": [FLOW_PNG_MIN, FLOW_PNG_MAX], "resolution_px": 1 / FLOW_PNG_SCALE,
}
FLOW_FLO_ENCODING = {"convention": "Middlebury .flo", "dtype": "float32", "unit": "px", "invalid": FLO_UNKNOWN}


def _read_png16_rgb(path: str | Path) -> np.ndarray:
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise OSError(f"cannot read image {path}")
    if raw.dtype != np.uint16 or raw.ndim != 3 or raw.shape[2] != 3:
        raise OSError(f"{path} is not a 3-channel 16-bit PNG (got {raw.shape} {raw.dtype})")
    return raw[..., ::-1]  # BGR -> RGB


def _check_valid(valid: np.ndarray | None, shape: tuple[int, int], default: np.ndarray) -> np.ndarray:
    if valid is None:
        return default
    valid = np.asarray(valid)
    if valid.shape != shape or valid.dtype != np.bool_:
        raise ValueError(f"valid must be an (H, W) = {shape} bool array, got {valid.shape} {valid.dtype}")
    return valid


# ----------------------------------------------------------------------------------------- normals
def _check_normals(normals: np.ndarray, valid: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """-> (float64 normals with invalid pixels zeroed, valid). Raises ValueError."""
    normals = np.asarray(normals)
    if normals.ndim != 3 or normals.shape[2] != 3 or not np.issubdtype(normals.dtype, np.floating):
        raise ValueError(f"normals must be (H, W, 3) float, got {normals.shape} {normals.dtype}")
    n = normals.astype(np.float64)
    if not np.all(np.isfinite(n)):
        raise ValueError("normals must be finite (use (0, 0, 0) or valid=False for missing ones)")
    norm = np.linalg.norm(n, axis=-1)
    valid = _check_valid(valid, n.shape[:2], norm > 0)
    bad = valid & (np.abs(norm - 1.0) > UNIT_NORM_TOLERANCE)
    if bad.any():
        raise ValueError(
            f"normals must be unit vectors where valid: {int(bad.sum())} pixels have |n| off by more than "
            f"{UNIT_NORM_TOLERANCE} (worst |n| = {norm[bad][np.argmax(np.abs(norm[bad] - 1))]:.4g})"
        )
    return np.where(valid[..., None], n, 0.0), valid


def encode_normals_png(normals: np.ndarray, valid: np.ndarray | None = None) -> bytes:
    """(H, W, 3) float unit normals (+ optional (H, W) bool valid; default |n| > 0) -> 16-bit PNG bytes."""
    n, valid = _check_normals(normals, valid)
    counts = np.round((np.clip(n, -1.0, 1.0) + 1.0) * 0.5 * PNG16_MAX).astype(np.uint16)
    counts[~valid] = 0
    return encode_png(counts)


def write_normals_png(path: str | Path, normals: np.ndarray, valid: np.ndarray | None = None) -> None:
    """Normals (H, W, 3) -> 16-bit RGB PNG (encoding in the module docstring), atomically."""
    atomic_write_bytes(path, encode_normals_png(normals, valid))


def read_normals_png(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """16-bit normals PNG -> (normals (H, W, 3) float32 unit vectors, 0 where invalid; valid (H, W) bool)."""
    counts = _read_png16_rgb(path)
    valid = np.any(counts != 0, axis=-1)
    n = counts.astype(np.float64) / PNG16_MAX * 2.0 - 1.0
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.where(valid[..., None], n / np.maximum(norm, 1e-12), 0.0)
    return n.astype(np.float32), valid


def encode_normals_exr(normals: np.ndarray, valid: np.ndarray | None = None) -> bytes:
    """(H, W, 3) float unit normals -> float32 EXR bytes, channels R, G, B = n_x, n_y, n_z."""
    n, _ = _check_normals(normals, valid)
    n32 = n.astype(np.float32)
    channels = {c: np.ascontiguousarray(n32[..., k]) for k, c in enumerate("RGB")}
    header = {"compression": EXR_COMPRESSION, "type": OpenEXR.scanlineimage}
    stream = io.BytesIO()
    with OpenEXR.File(header, channels) as exr:
        exr.write(stream)
    return stream.getvalue()


def write_normals_exr(path: str | Path, normals: np.ndarray, valid: np.ndarray | None = None) -> None:
    """Normals (H, W, 3) -> float32 EXR (channels R, G, B; (0, 0, 0) = invalid), atomically."""
    atomic_write_bytes(path, encode_normals_exr(normals, valid))


def read_normals_exr(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """EXR from `write_normals_exr` -> (normals (H, W, 3) float32, valid (H, W) bool)."""
    with OpenEXR.File(str(path), separate_channels=True) as exr:
        channels = exr.channels()
        missing = [c for c in "RGB" if c not in channels]
        if missing:
            raise OSError(f"{path} lacks channels {missing} (has {sorted(channels)})")
        n = np.stack([np.array(channels[c].pixels, dtype=np.float32) for c in "RGB"], axis=-1)
    return n, np.any(n != 0, axis=-1)


# -------------------------------------------------------------------------------------------- flow
def _check_flow(flow: np.ndarray, valid: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    flow = np.asarray(flow)
    if flow.ndim != 3 or flow.shape[2] != 2 or not np.issubdtype(flow.dtype, np.floating):
        raise ValueError(f"flow must be (H, W, 2) float pixels, got {flow.shape} {flow.dtype}")
    finite = np.all(np.isfinite(flow), axis=-1)
    valid = _check_valid(valid, flow.shape[:2], finite)
    if (valid & ~finite).any():
        raise ValueError("flow must be finite where valid")
    return np.where(valid[..., None], flow.astype(np.float64), 0.0), valid


def encode_flow_png(flow: np.ndarray, valid: np.ndarray | None = None) -> bytes:
    """(H, W, 2) float flow in pixels (+ optional (H, W) bool valid; default: finite) -> KITTI 16-bit PNG bytes.

    Raises ValueError if a valid flow component lies outside [-512, 511.98] px.
    """
    f, valid = _check_flow(flow, valid)
    counts = np.round(f * FLOW_PNG_SCALE + FLOW_PNG_OFFSET)
    out_of_range = valid & np.any((counts < 0) | (counts > PNG16_MAX), axis=-1)
    if out_of_range.any():
        raise ValueError(
            f"flow outside the KITTI PNG range [{FLOW_PNG_MIN}, {FLOW_PNG_MAX}] px at {int(out_of_range.sum())} "
            f"pixels (max |flow| {np.abs(f[valid]).max():.1f} px); use write_flo for large flow"
        )
    image = np.zeros(f.shape[:2] + (3,), dtype=np.uint16)
    image[..., :2] = np.where(valid[..., None], counts, 0).astype(np.uint16)
    image[..., 2] = valid
    return encode_png(image)


def write_flow_png(path: str | Path, flow: np.ndarray, valid: np.ndarray | None = None) -> None:
    """Flow (H, W, 2) px -> KITTI-convention 16-bit PNG (see the module docstring), atomically."""
    atomic_write_bytes(path, encode_flow_png(flow, valid))


def read_flow_png(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """KITTI flow PNG -> (flow (H, W, 2) float32 px, 0 where invalid; valid (H, W) bool)."""
    counts = _read_png16_rgb(path)
    valid = counts[..., 2] > 0
    flow = (counts[..., :2].astype(np.float64) - FLOW_PNG_OFFSET) / FLOW_PNG_SCALE
    return np.where(valid[..., None], flow, 0.0).astype(np.float32), valid


def encode_flo(flow: np.ndarray, valid: np.ndarray | None = None) -> bytes:
    """(H, W, 2) float flow in pixels -> Middlebury .flo bytes (float32; invalid pixels = 1e10)."""
    f, valid = _check_flow(flow, valid)
    data = np.where(valid[..., None], f, FLO_UNKNOWN).astype("<f4")
    h, w = f.shape[:2]
    return np.array([FLO_TAG], "<f4").tobytes() + np.array([w, h], "<i4").tobytes() + data.tobytes()


def write_flo(path: str | Path, flow: np.ndarray, valid: np.ndarray | None = None) -> None:
    """Flow (H, W, 2) px -> Middlebury .flo file, atomically."""
    atomic_write_bytes(path, encode_flo(flow, valid))


def read_flo(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Middlebury .flo -> (flow (H, W, 2) float32 px, 0 where unknown; valid (H, W) bool)."""
    raw = Path(path).read_bytes()
    if len(raw) < 12 or np.frombuffer(raw[:4], "<f4")[0] != np.float32(FLO_TAG):
        raise OSError(f"{path} is not a Middlebury .flo file (bad tag)")
    w, h = (int(x) for x in np.frombuffer(raw[4:12], "<i4"))
    if w <= 0 or h <= 0 or len(raw) != 12 + 8 * w * h:
        raise OSError(f"{path}: size {len(raw)} bytes does not match a {w}x{h} .flo file")
    flow = np.frombuffer(raw[12:], "<f4").reshape(h, w, 2).astype(np.float32)
    valid = np.all(np.abs(flow) < FLO_UNKNOWN_THRESHOLD, axis=-1) & np.all(np.isfinite(flow), axis=-1)
    return np.where(valid[..., None], flow, 0.0).astype(np.float32), valid


def write_flow(path: str | Path, flow: np.ndarray, valid: np.ndarray | None = None) -> None:
    """Write flow by file suffix: '.png' (KITTI 16-bit) or '.flo' (Middlebury)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".png":
        write_flow_png(path, flow, valid)
    elif suffix == ".flo":
        write_flo(path, flow, valid)
    else:
        raise ValueError(f"flow file must end in .png or .flo, got {str(path)!r}")


def read_flow(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read flow by file suffix: '.png' (KITTI 16-bit) or '.flo' (Middlebury)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".png":
        return read_flow_png(path)
    if suffix == ".flo":
        return read_flo(path)
    raise ValueError(f"flow file must end in .png or .flo, got {str(path)!r}")
