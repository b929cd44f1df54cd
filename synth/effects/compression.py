"""10. JPEG compression artefacts: cv2.imencode at `quality`, decoded back (8-bit, 4:2:0)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from synth.effects.context import fail


@dataclass(frozen=True)
class CompressionParams:
    """quality: JPEG quality 1..100 (OpenCV's scale; 95 mild, 50 strong artefacts)."""

    enabled: bool = False
    quality: int = 85

    def __post_init__(self) -> None:
        if not 1 <= self.quality <= 100:
            fail(f"'effects.compression.quality' must be an integer in 1..100, got {self.quality!r}")


def jpeg_roundtrip(rgb: np.ndarray, quality: int) -> np.ndarray:
    """(H, W, 3) uint8 RGB -> the same image after JPEG encoding at `quality` and decoding."""
    ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(rgb[..., ::-1]), [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise OSError("JPEG encoding failed")
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1].copy()
