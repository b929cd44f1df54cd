"""The camera model registry: model name (the `model` key of a preset or of meta.json's
camera block) -> its `CameraDevice` subclass. Adding a model: its class + one entry here."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

from synth.errors import ConfigError
from synth.geometry.camera import CameraModel
from synth.geometry.device import CameraDevice
from synth.geometry.fisheye import KannalaBrandtCamera, ScaramuzzaCamera

CAMERA_CLASSES: Mapping[str, type[CameraDevice]] = MappingProxyType(
    {cls.model: cls for cls in (CameraModel, KannalaBrandtCamera, ScaramuzzaCamera)})
CAMERA_MODELS: tuple[str, ...] = tuple(CAMERA_CLASSES)
DEFAULT_MODEL = "opencv"  # a preset or meta.json block without a `model` key


def camera_class(model: Any, where: str = "camera") -> type[CameraDevice]:
    """The class of camera model `model`; ConfigError naming the allowed models otherwise."""
    cls = CAMERA_CLASSES.get(model) if isinstance(model, str) else None
    if cls is None:
        raise ConfigError(f"{where}: unknown camera model {model!r}; allowed: {', '.join(CAMERA_MODELS)}")
    return cls


def camera_from_dict(data: dict[str, Any], where: str = "camera") -> CameraDevice:
    """A camera from a preset mapping (see assets/cameras/*.yaml), by its `model` key."""
    return camera_class(data.get("model", DEFAULT_MODEL), where).from_dict(data, where)


def camera_from_meta_block(block: dict[str, Any]) -> CameraDevice:
    """A camera from the `camera` block of a sequence's meta.json, by its `model` key."""
    return camera_class(block.get("model", DEFAULT_MODEL), "meta.json camera").from_meta_block(block)
