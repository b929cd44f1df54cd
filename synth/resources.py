"""Locating the shipped data files: `scenes.yaml` and `assets/` at the repository root.

Looked up beside the package (source checkout, editable install) and then under
`<prefix>/share/endosynth` (where a wheel installs them).
"""

from __future__ import annotations

import sys
from pathlib import Path

import yaml

from synth.geometry.camera import CameraModel, Distortion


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


_CAMERA_KEYS = {
    "name", "description", "width", "height", "fx", "fy", "skew", "cx", "cy",
    "k1", "k2", "p1", "p2", "k3", "fps", "leds", "fov_deg_spec", "depth_of_field_m", "source",
}


def load_camera(name: str) -> CameraModel:
    """Load the camera preset `name` from assets/cameras/<name>.yaml."""
    path = camera_dir() / f"{name}.yaml"
    if not path.is_file():
        raise KeyError(f"unknown camera {name!r}; allowed: {', '.join(camera_names())}")
    data = yaml.safe_load(path.read_text())
    unknown = set(data) - _CAMERA_KEYS
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)}")
    dof = data.get("depth_of_field_m")
    return CameraModel(
        name=data["name"],
        width=int(data["width"]),
        height=int(data["height"]),
        fx=float(data["fx"]),
        fy=float(data["fy"]),
        cx=float(data["cx"]),
        cy=float(data["cy"]),
        skew=float(data.get("skew", 0.0)),
        distortion=Distortion(*(float(data.get(k, 0.0)) for k in ("k1", "k2", "p1", "p2", "k3"))),
        fps=float(data["fps"]),
        leds=int(data["leds"]),
        description=str(data.get("description", "")),
        fov_deg_spec=data.get("fov_deg_spec"),
        depth_of_field_m=tuple(dof) if dof else None,
        source=str(data.get("source", "")),
    )
