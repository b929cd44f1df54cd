"""PNG encoding benchmark on rendered frames: milliseconds per image and file size.

Renders a short default colon sequence (MiroCam, 320x320) and encodes its RGB frames and
16-bit depth maps with synth.io.png (ISA-L deflate, and the stdlib zlib fallback) and with
OpenCV's libpng writer at the settings the frame writers used before (zlib level 1, RLE,
'up' filter). The last line of output is JSON.

    python benchmarks/png_encoding.py --frames 30 --repeats 5
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import zlib

import cv2
import numpy as np

from synth.io import png

OPENCV_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE,
                 cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]


def _opencv(image: np.ndarray) -> bytes:
    if image.ndim == 3:
        image = np.ascontiguousarray(image[..., ::-1])
    return cv2.imencode(".png", image, OPENCV_PARAMS)[1].tobytes()


def _time(encode, images: list[np.ndarray], repeats: int) -> dict[str, float]:
    sizes = [len(encode(im)) for im in images]
    start = time.perf_counter()
    for _ in range(repeats):
        for im in images:
            encode(im)
    ms = (time.perf_counter() - start) / (repeats * len(images)) * 1e3
    return {"ms": round(ms, 3), "kb": round(float(np.mean(sizes)) / 1e3, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    from synth.config import load_config
    from synth.pipeline import render_sequence

    with tempfile.TemporaryDirectory() as tmp:
        root = render_sequence(load_config(None, [{"frames": args.frames, "out": tmp}]), progress=False, workers=1)
        rgb = [cv2.imread(str(p), cv2.IMREAD_COLOR)[..., ::-1].copy() for p in sorted((root / "Frames").glob("*.png"))]
        depth = [cv2.imread(str(p), cv2.IMREAD_UNCHANGED) for p in sorted((root / "Pixelwise Depths").glob("*.png"))]

    def ours(backend):
        def encode(image: np.ndarray) -> bytes:
            saved, png._deflate = png._deflate, backend
            try:
                return png.encode_png(image)
            finally:
                png._deflate = saved
        return encode

    result: dict[str, dict] = {"deflate_backend": png.deflate_backend(), "frames": len(rgb)}
    for kind, images in (("rgb", rgb), ("depth16", depth)):
        result[kind] = {"opencv_libpng_zlib1": _time(_opencv, images, args.repeats),
                        "synth_png_" + png.deflate_backend(): _time(ours(png._deflate), images, args.repeats),
                        "synth_png_zlib1_rle": _time(ours(zlib), images, args.repeats)}
        for name, r in result[kind].items():
            print(f"{kind:8s} {name:24s} {r['ms']:7.3f} ms {r['kb']:7.1f} kB")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
