"""cam.txt (the 3x3 intrinsic matrix, as SC-SfMLearner-style loaders read it) and meta.json."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from synth.io.atomic import atomic_write_text


def write_cam_txt(path: str | Path, K: np.ndarray) -> None:  # noqa: N803
    """3 lines of 3 numbers: the intrinsic matrix K (pixels, OpenCV convention)."""
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise ValueError(f"K must be a finite (3, 3) matrix, got {K.shape}")
    atomic_write_text(path, "\n".join(" ".join(f"{v:.9g}" for v in row) for row in K) + "\n")


def read_cam_txt(path: str | Path) -> np.ndarray:
    values = np.array(Path(path).read_text().split(), dtype=float)
    if values.size != 9:
        raise ValueError(f"{path}: expected 9 numbers (a 3x3 K), found {values.size}")
    return values.reshape(3, 3)


def write_meta_json(path: str | Path, meta: dict[str, Any]) -> None:
    atomic_write_text(path, json.dumps(meta, indent=2, sort_keys=False) + "\n")


def read_meta_json(path: str | Path) -> dict[str, Any]:
    return json.loads(Path(path).read_text())


def camera_from_meta(meta: dict[str, Any]):
    """The camera model of a sequence from its meta.json (any model synth writes):
    CameraModel, KannalaBrandtCamera or ScaramuzzaCamera."""
    from synth.geometry.camera import CameraModel, Distortion, ImageCircle
    from synth.geometry.fisheye import KannalaBrandtCamera, ScaramuzzaCamera

    c = meta["camera"]
    model = c.get("model", "opencv")
    circle = c.get("image_circle")
    dof = c.get("depth_of_field_m")
    common = dict(
        name=c.get("preset", "camera"), width=int(c["width"]), height=int(c["height"]),
        fps=float(c.get("fps", 30.0)), leds=int(c.get("leds", 6)),
        image_circle=ImageCircle(circle["cx"], circle["cy"], circle["radius"]) if circle else None,
        depth_of_field_m=tuple(dof) if dof else None,
    )
    K = np.array(c["K"], dtype=float)
    if model == "opencv":
        return CameraModel(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], skew=K[0, 1],
                           distortion=Distortion(**{k: float(v) for k, v in (c.get("distortion") or {}).items()}),
                           **common)
    if model == "kannala-brandt":
        return KannalaBrandtCamera(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2],
                                   **{k: float(v) for k, v in c["kannala_brandt"].items()}, **common)
    if model == "scaramuzza":
        s = c["scaramuzza"]
        return ScaramuzzaCamera(**{k: float(s[k]) for k in ("a0", "a2", "a3", "a4", "cx", "cy")}, **common)
    raise ValueError(f"unknown camera model {model!r} in meta.json; allowed: opencv, kannala-brandt, scaramuzza")
