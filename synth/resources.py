"""Locating the shipped data files: `scenes.yaml` and `assets/` at the repository root.

Looked up beside the package (source checkout, editable install) and then under
`<prefix>/share/endosynth` (where a wheel installs them).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from synth.geometry.camera import CameraModel, Distortion, ImageCircle
from synth.geometry.fisheye import KannalaBrandtCamera, ScaramuzzaCamera


def _roots() -> list[Path]:
    return [Path(__file__).resolve().parents[1], Path(sys.prefix) / "share" / "endosynth"]


def data_root() -> Path:
    """The folder holding `scenes.yaml` and `assets/`."""
    for root in _roots():
        if (root / "scenes.yaml").is_file() and (root / "assets").is_dir():
            return root
    raise FileNotFoundError(
        "cannot find scenes.yaml and assets/ (looked in: "
        + ", ".join(str(r) for r in _roots())
        + "); install the package from a source checkout"
    )


def default_scenes_path() -> Path:
    return data_root() / "scenes.yaml"


def camera_dir() -> Path:
    return data_root() / "assets" / "cameras"


def camera_names() -> list[str]:
    """Names of the camera presets shipped under assets/cameras."""
    return sorted(p.stem for p in camera_dir().glob("*.yaml"))


_COMMON_KEYS = {"name", "description", "width", "height", "fps", "leds", "fov_deg_spec", "depth_of_field_m",
                "source", "model", "image_circle", "rig", "render_defaults"}
_MODEL_KEYS = {
    "opencv": {"fx", "fy", "skew", "cx", "cy", "k1", "k2", "p1", "p2", "k3"},
    "kannala-brandt": {"fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4"},
    "scaramuzza": {"a0", "a2", "a3", "a4", "cx", "cy"},
}
CAMERA_MODELS = tuple(_MODEL_KEYS)


def load_camera(name: str):
    """Load the camera preset `name` from assets/cameras/<name>.yaml (a CameraModel,
    KannalaBrandtCamera or ScaramuzzaCamera by its `model` key; default opencv)."""
    path = camera_dir() / f"{name}.yaml"
    if not path.is_file():
        raise KeyError(f"unknown camera {name!r}; allowed: {', '.join(camera_names())}")
    return camera_from_dict(yaml.safe_load(path.read_text()), str(path))


def camera_from_dict(data: dict, where: str = "camera"):
    """A camera model from a preset's mapping (see assets/cameras/*.yaml)."""
    model = data.get("model", "opencv")
    if model not in _MODEL_KEYS:
        raise ValueError(f"{where}: unknown camera model {model!r}; allowed: {', '.join(CAMERA_MODELS)}")
    unknown = set(data) - _COMMON_KEYS - _MODEL_KEYS[model]
    if unknown:
        raise ValueError(f"{where}: unknown keys {sorted(unknown)} for model {model!r}")
    dof = data.get("depth_of_field_m")
    circle = data.get("image_circle")
    common = dict(
        name=data["name"], width=int(data["width"]), height=int(data["height"]),
        fps=float(data["fps"]), leds=int(data["leds"]), description=str(data.get("description", "")),
        fov_deg_spec=data.get("fov_deg_spec"), depth_of_field_m=tuple(dof) if dof else None,
        source=str(data.get("source", "")),
        image_circle=ImageCircle(*(float(v) for v in circle)) if circle else None,
    )
    if model == "kannala-brandt":
        return KannalaBrandtCamera(
            fx=float(data["fx"]), fy=float(data["fy"]), cx=float(data["cx"]), cy=float(data["cy"]),
            **{k: float(data.get(k, 0.0)) for k in ("k1", "k2", "k3", "k4")}, **common)
    if model == "scaramuzza":
        return ScaramuzzaCamera(**{k: float(data[k]) for k in ("a0", "a2", "a3", "a4", "cx", "cy")}, **common)
    return CameraModel(
        fx=float(data["fx"]), fy=float(data["fy"]), cx=float(data["cx"]), cy=float(data["cy"]),
        skew=float(data.get("skew", 0.0)),
        distortion=Distortion(*(float(data.get(k, 0.0)) for k in ("k1", "k2", "p1", "p2", "k3"))),
        **common,
    )


def camera_render_defaults(name: str) -> dict:
    """The preset's `render_defaults` block: config sections (e.g. the device's calibrated
    `effects` and its `light_control`) merged over scenes.yaml when this camera is chosen,
    under the user's CLI flags and --set overrides; {} when the preset has none or `name`
    is not a preset (the config check reports unknown cameras)."""
    if name not in camera_names():
        return {}
    block = yaml.safe_load((camera_dir() / f"{name}.yaml").read_text()).get("render_defaults") or {}
    if not isinstance(block, dict):
        raise ValueError(f"camera {name!r}: render_defaults must be a mapping of config sections")
    return block


@dataclass(frozen=True)
class Rig:
    """A two-camera capsule (PillCam COLON2): this preset looks forward, `back_camera`
    backward, the lenses `baseline_m` apart on the capsule axis. The capsule frame is the
    front camera's axes at the capsule centre."""

    back_camera: str
    baseline_m: float

    @property
    def front_offset(self) -> np.ndarray:
        """Capsule-to-front-camera transform (4, 4): half the baseline forward."""
        t = np.eye(4)
        t[2, 3] = 0.5 * self.baseline_m
        return t

    @property
    def back_offset(self) -> np.ndarray:
        """Capsule-to-back-camera transform: half the baseline backward, turned 180 degrees
        about the camera y axis (x and z flipped)."""
        t = np.diag([-1.0, 1.0, -1.0, 1.0])
        t[2, 3] = -0.5 * self.baseline_m
        return t


def load_rig(name: str) -> Rig | None:
    """The rig of camera preset `name` (its `rig:` block), or None for a single camera."""
    data = yaml.safe_load((camera_dir() / f"{name}.yaml").read_text())
    rig = data.get("rig")
    if not rig:
        return None
    if set(rig) != {"back_camera", "baseline_m"}:
        raise ValueError(f"camera {name!r}: rig needs exactly back_camera and baseline_m, got {sorted(rig)}")
    if rig["back_camera"] not in camera_names():
        raise ValueError(f"camera {name!r}: unknown rig back_camera {rig['back_camera']!r}")
    return Rig(str(rig["back_camera"]), float(rig["baseline_m"]))
