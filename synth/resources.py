"""Locating and reading the shipped data files: `scenes.yaml` and `assets/`.

Found through `importlib.resources` from the `synth` package, not from the interpreter's
prefix (which is wrong for --user and --target installs): as package data in `synth/data/`
(in the repository, symbolic links to the root's `scenes.yaml` and `assets/`; a wheel ships their
content there), then beside the package (the repository root).

Config files and camera presets are read with `read_config_text` and `load_yaml` (YAML 1.2
floats such as 2e-5, duplicate keys refused, one-line ConfigError messages).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from synth.errors import ConfigError, short
from synth.geometry.camera_registry import CAMERA_MODELS as _REGISTERED_MODELS
from synth.geometry.camera_registry import camera_from_dict as _registry_from_dict
from synth.geometry.device import CameraDevice

PACKAGE_DATA = "data"  # synth/data/: scenes.yaml and assets/ as package data


def _roots() -> list[Path]:
    package = Path(str(resources.files("synth")))  # a folder for any file-system install
    return [package / PACKAGE_DATA, package.parent]


def data_root() -> Path:
    """The folder holding `scenes.yaml` and `assets/`."""
    for root in _roots():
        if (root / "scenes.yaml").is_file() and (root / "assets").is_dir():
            return root
    raise FileNotFoundError(
        "cannot find scenes.yaml and assets/ (looked in: "
        + ", ".join(str(r) for r in _roots())
        + "); reinstall the package (pip install endosynth) or run from a source checkout"
    )


# A config file is a few kB; anything much larger is not one (e.g. --config /dev/zero).
MAX_CONFIG_BYTES = 1_000_000


class ConfigLoader(yaml.SafeLoader):
    """PyYAML's safe loader with two fixes for config files:

    - numbers in scientific notation without a dot or an exponent sign (`2e-5`, `1e5`,
      `1.0e5`) are floats, as in YAML 1.2 (PyYAML's YAML 1.1 rules read them as strings);
    - a key given twice in one mapping is an error (PyYAML keeps the last one silently).
    """


ConfigLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _construct_mapping(loader: ConfigLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict[Any, yaml.Node] = {}
    for key_node, _ in node.value:
        if not isinstance(key_node, yaml.ScalarNode) or key_node.tag == "tag:yaml.org,2002:merge":
            continue
        key = loader.construct_object(key_node)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping", node.start_mark,
                f"duplicate key {short(key)} (first at line {seen[key].start_mark.line + 1})", key_node.start_mark)
        seen[key] = key_node
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


ConfigLoader.construct_mapping = _construct_mapping  # type: ignore[method-assign]


def load_yaml(text: str, where: str) -> Any:
    """Parse config YAML (ConfigLoader); ConfigError with a one-line message naming `where`."""
    try:
        return yaml.load(text, Loader=ConfigLoader)  # ConfigLoader is a SafeLoader
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ConfigError(f"{where}: invalid YAML ({exc.problem or exc.context}{at})") from None
    except (yaml.YAMLError, ValueError, RecursionError) as exc:  # e.g. an integer of more than 4300 digits
        first = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise ConfigError(f"{where}: invalid YAML ({short(first, 200)})") from None


def read_config_text(path: Path) -> str:
    """The text of config file `path` (UTF-8); ConfigError for a missing, unreadable,
    oversized or non-UTF-8 file or a folder."""
    where = short(str(path), 200)
    try:
        if not path.exists():
            raise ConfigError(f"config file not found: {where}")
        if path.is_dir():
            raise ConfigError(f"config file {where} is a folder; give the path of a YAML file (e.g. scenes.yaml)")
        if not path.is_file():
            raise ConfigError(f"config file {where} is not a regular file")
        if path.stat().st_size > MAX_CONFIG_BYTES:
            raise ConfigError(f"config file {where} is larger than {MAX_CONFIG_BYTES // 1_000_000} MB: "
                              "not a config file")
        raw = path.read_bytes()
    except ConfigError:
        raise
    except (OSError, ValueError) as exc:  # ValueError: e.g. a NUL character in the path
        raise ConfigError(f"cannot read config file {where}: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file {where} is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                          f"{exc.start}); save it as UTF-8") from None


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
    return camera_from_dict(load_yaml(path.read_text(), str(path)), str(path))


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
    path = camera_dir() / f"{name}.yaml"
    block = load_yaml(path.read_text(), str(path)).get("render_defaults") or {}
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
    path = camera_dir() / f"{name}.yaml"
    data = load_yaml(path.read_text(), str(path))
    rig = data.get("rig")
    if not rig:
        return None
    if set(rig) != {"back_camera", "baseline_m"}:
        raise ValueError(f"camera {name!r}: rig needs exactly back_camera and baseline_m, got {sorted(rig)}")
    if rig["back_camera"] not in camera_names():
        raise ValueError(f"camera {name!r}: unknown rig back_camera {rig['back_camera']!r}")
    return Rig(str(rig["back_camera"]), float(rig["baseline_m"]))
