"""PNG encoder for the per-frame outputs: fixed 'up' row filter and fast deflate.

The frame writers spend most of their encoding time in zlib. This writes the PNG container
itself (signature, IHDR, one IDAT, IEND; PNG spec, 2nd ed.) so the compressed stream can come
from ISA-L's deflate (python-isal), which at level 1 encodes a 320x320 RGB frame about 3.5x
faster than libpng + zlib level 1 for similar file sizes (measured in
`benchmarks/png_encoding.py`). Without python-isal the stdlib zlib (level 1, run-length matching) is used; both
produce standard zlib streams, so any PNG reader decodes the same pixels.
Images are given in channel order (grey, grey + alpha, RGB, RGBA), not OpenCV's BGR.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

try:
    from isal import isal_zlib as _deflate
except ImportError:  # pragma: no cover - exercised by monkeypatching in the tests
    _deflate = zlib

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# PNG colour types by channel count: grey, grey + alpha, RGB, RGBA.
COLOR_TYPES = {1: 0, 2: 4, 3: 2, 4: 6}
DEFLATE_LEVEL = 1
FILTER_NONE, FILTER_UP = 0, 2


def deflate_backend() -> str:
    """Name of the deflate implementation in use ('isal' or 'zlib')."""
    return "zlib" if _deflate is zlib else "isal"


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(data, zlib.crc32(kind)))


def _compress(data: bytes, level: int) -> bytes:
    if _deflate is zlib:  # run-length matching: as fast as libpng's settings, smaller files
        c = zlib.compressobj(level, zlib.DEFLATED, zlib.MAX_WBITS, 9, zlib.Z_RLE)
        return c.compress(data) + c.flush()
    return _deflate.compress(data, level)


def up_filtered_rows(image: np.ndarray) -> bytes:
    """(H, W[, C]) uint8 / uint16 image -> PNG scanlines with the 'up' filter, as bytes.

    Each row is a filter-type byte followed by the row's bytes (16-bit samples big-endian)
    minus the previous row's, modulo 256; the first row has no row above and uses 'none'.
    """
    if image.dtype == np.uint16:
        image = image.astype(">u2")
    rows = np.ascontiguousarray(image).reshape(image.shape[0], -1).view(np.uint8)
    out = np.empty((rows.shape[0], rows.shape[1] + 1), np.uint8)
    out[:, 0] = FILTER_UP
    out[0, 0] = FILTER_NONE
    out[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=out[1:, 1:])
    return out.tobytes()


def encode_png(image: np.ndarray, level: int = DEFLATE_LEVEL) -> bytes:
    """(H, W) or (H, W, C) uint8 / uint16 image, C in 1..4 -> PNG file bytes.

    Channels are in PNG order (grey, grey + alpha, RGB, RGBA); no interlacing, no ancillary
    chunks, so equal pixels give equal bytes with the same deflate backend and level.
    """
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"PNG image must be uint8 or uint16, got {image.dtype}")
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in COLOR_TYPES):
        raise ValueError(f"PNG image must be (H, W) or (H, W, C) with C in 1..4, got shape {image.shape}")
    height, width = image.shape[:2]
    if height < 1 or width < 1:
        raise ValueError(f"PNG image must not be empty, got shape {image.shape}")
    channels = 1 if image.ndim == 2 else image.shape[2]
    bit_depth = 8 * image.dtype.itemsize
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, COLOR_TYPES[channels], 0, 0, 0)
    idat = _compress(up_filtered_rows(image), level)
    return PNG_SIGNATURE + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", idat) + _chunk(b"IEND", b"")
