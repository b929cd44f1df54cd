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

from synth.geometry.camera_registry import CAMERA_MODELS as _REGISTERED_MODELS
from synth.geometry.camera_registry import camera_from_dict as _registry_from_dict
from synth.geometry.device import CameraDevice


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


CAMERA_MODELS = _REGISTERED_MODELS  # the camera model names (synth.geometry.camera_registry)


def load_camera(name: str) -> CameraDevice:
    """Load the camera preset `name` from assets/cameras/<name>.yaml (a CameraModel,
    KannalaBrandtCamera or ScaramuzzaCamera by its `model` key; default opencv). KeyError
    for an unknown name."""
    path = camera_dir() / f"{name}.yaml"
    if not path.is_file():
        raise KeyError(f"unknown camera {name!r}; allowed: {', '.join(camera_names())}")
    return camera_from_dict(yaml.safe_load(path.read_text()), str(path))


def camera_from_dict(data: dict, where: str = "camera") -> CameraDevice:
    """A camera model from a preset's mapping (see assets/cameras/*.yaml): the class that
    synth.geometry.camera_registry registers for its `model` key (default opencv)."""
    return _registry_from_dict(data, where)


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
