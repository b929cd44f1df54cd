"""The PNG encoder: every layout decodes (libpng via OpenCV) to the same pixels, with either deflate backend."""

import zlib

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from synth.io import png
from synth.io.png import encode_png


def _decode(data: bytes) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert image is not None, "libpng rejected the file"
    if image.ndim == 3:  # OpenCV returns BGR / BGRA
        image = image[..., [2, 1, 0, 3][: image.shape[2]]] if image.shape[2] == 4 else image[..., ::-1]
    return image


def _unfilter(rows: bytes, shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
    """Reference PNG decoder of 'none' / 'up' scanlines (PNG spec, section 9)."""
    height = shape[0]
    data = np.frombuffer(rows, np.uint8).reshape(height, -1)
    out = np.zeros((height, data.shape[1] - 1), np.uint8)
    for y in range(height):
        kind = data[y, 0]
        assert kind in (0, 2)
        out[y] = data[y, 1:] + (out[y - 1] if kind == 2 and y > 0 else 0)
    big = np.dtype(dtype).newbyteorder(">") if np.dtype(dtype).itemsize > 1 else np.dtype(dtype)
    return out.view(big).astype(dtype).reshape(shape)


def _reference_decode(data: bytes, shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
    """Parse the chunks (checking each CRC), inflate the IDAT stream and unfilter it."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks = 8, []
    while pos < len(data):
        n = int.from_bytes(data[pos:pos + 4], "big")
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        assert int.from_bytes(data[pos + 8 + n:pos + 12 + n], "big") == zlib.crc32(kind + body)
        chunks.append((kind, body))
        pos += 12 + n
    assert [k for k, _ in chunks] == [b"IHDR", b"IDAT", b"IEND"]
    return _unfilter(zlib.decompress(chunks[1][1]), shape, dtype)


layouts = st.sampled_from([(np.uint8, None), (np.uint8, 2), (np.uint8, 3), (np.uint8, 4),
                           (np.uint16, None), (np.uint16, 2), (np.uint16, 3), (np.uint16, 4)])


@settings(max_examples=40, deadline=None)
@given(layout=layouts, h=st.integers(1, 9), w=st.integers(1, 9), seed=st.integers(0, 2**31 - 1))
def test_png_round_trip_every_layout(layout, h, w, seed):
    dtype, channels = layout
    shape = (h, w) if channels is None else (h, w, channels)
    image = np.random.default_rng(seed).integers(0, np.iinfo(dtype).max, shape, endpoint=True).astype(dtype)
    data = encode_png(image)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    np.testing.assert_array_equal(_reference_decode(data, shape, dtype), image)
    if channels != 2:  # OpenCV has no grey + alpha layout
        back = _decode(data)
        assert back.dtype == dtype
        np.testing.assert_array_equal(back, image)


def test_png_of_a_rendered_like_frame_and_its_chunks():
    y, x = np.mgrid[0:64, 0:80]
    rgb = np.stack([x * 3, y * 4, (x + y) % 256], axis=-1).astype(np.uint8)
    data = encode_png(rgb[::-1])  # non-contiguous view
    np.testing.assert_array_equal(_decode(data), rgb[::-1])
    # IHDR: width, height, bit depth 8, colour type 2 (RGB); CRCs checked by libpng above.
    assert data[12:16] == b"IHDR" and data[16:29] == bytes.fromhex("00000050 00000040 08 02 000000".replace(" ", ""))
    assert data.endswith(b"IEND\xaeB`\x82")


def test_zlib_fallback_gives_the_same_pixels(monkeypatch):
    image = np.random.default_rng(3).integers(0, 65535, (17, 23, 3), endpoint=True).astype(np.uint16)
    fast = encode_png(image)
    monkeypatch.setattr(png, "_deflate", zlib)
    assert png.deflate_backend() == "zlib"
    slow = encode_png(image)
    np.testing.assert_array_equal(_decode(slow), image)
    np.testing.assert_array_equal(_decode(fast), image)


@pytest.mark.parametrize("image, message", [
    (np.zeros((4, 4), np.float32), "uint8 or uint16"),
    (np.zeros((4, 4, 5), np.uint8), "C in 1..4"),
    (np.zeros((4,), np.uint8), "C in 1..4"),
    (np.zeros((0, 4), np.uint8), "empty"),
])
def test_png_rejects_bad_images(image, message):
    with pytest.raises(ValueError, match=message):
        encode_png(image)
