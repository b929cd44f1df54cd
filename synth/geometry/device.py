"""The device part shared by every camera model: image size, frame rate, LEDs, image circle,
provenance, and the three dict forms of a camera (preset, meta.json block, resize).

A model is a frozen dataclass subclass of `CameraDevice` that adds only its intrinsics and
implements the `_intrinsics_*` hooks; `synth.geometry.camera_registry` maps each model name
(`CameraDevice.model`, the preset's and meta.json's `model` key) to its class.

Pixels follow OpenCV: 0-based, pixel centres at integer coordinates, u right, v down.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from synth.errors import ConfigError

# Preset keys (assets/cameras/*.yaml) of every model, in the order `to_dict` writes them
# around the model's own keys; `rig` and `render_defaults` are read by synth.resources.
DEVICE_KEYS = ("name", "description", "model", "width", "height", "fps", "leds", "fov_deg_spec",
               "depth_of_field_m", "image_circle", "source")
PRESET_ONLY_KEYS = ("rig", "render_defaults")


@dataclass(frozen=True)
class ImageCircle:
    """The lit image circle of a capsule camera: pixels farther than `radius` px from
    (cx, cy) are black in real frames (and written as 0 in RGB and depth)."""

    cx: float
    cy: float
    radius: float


def pixel_grid(width: int, height: int) -> np.ndarray:
    """(H, W, 2) pixel-centre coordinates (u, v), OpenCV convention."""
    u, v = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    return np.stack([u, v], axis=-1)


def circle_mask(width: int, height: int, circle: ImageCircle | None) -> np.ndarray:
    """(H, W) bool: True inside `circle` (everywhere if None)."""
    if circle is None:
        return np.ones((height, width), dtype=bool)
    uv = pixel_grid(width, height)
    return np.hypot(uv[..., 0] - circle.cx, uv[..., 1] - circle.cy) <= circle.radius


class CameraLike(Protocol):
    """What pixel-level code (ground truth, effects) needs from a camera model: every
    `CameraDevice` subclass satisfies it. uv (..., 2) px; points (..., 3) camera frame, metres."""

    def pixel_grid(self) -> np.ndarray: ...

    def unproject(self, uv: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


def resized_coordinate(c: float, s: float) -> float:
    """A pixel coordinate (px) after resizing the image by `s`, pixel centres at integers:
    (c + 0.5) s - 0.5 (as synth.augment.resize_intrinsics moves the principal point);
    exactly c for s == 1 (the formula can round there)."""
    return c if s == 1 else (c + 0.5) * s - 0.5


def resized_affine(fx: float, fy: float, cx: float, cy: float, sx: float, sy: float) -> dict[str, float]:
    """fx, fy, cx, cy (px) of a camera whose image is resized by (sx, sy)."""
    return {"fx": fx * sx, "fy": fy * sy, "cx": resized_coordinate(cx, sx), "cy": resized_coordinate(cy, sy)}


@dataclass(frozen=True)
class CameraDevice:
    """A camera preset's device facts (the intrinsics live in the model subclasses).

    name: preset name; width, height: image size (px); fps: frame rate (Hz); leds: LED
    count; description, source: free text; fov_deg_spec: the datasheet field of view
    (degrees, not used for rendering); depth_of_field_m: (near, far) in metres or None;
    image_circle: the lit circle (px) or None. The device fields after `height` are
    keyword-only, so a subclass's intrinsics follow `name, width, height` positionally.
    """

    name: str
    width: int
    height: int
    fps: float = field(default=30.0, kw_only=True)
    leds: int = field(default=6, kw_only=True)
    description: str = field(default="", kw_only=True)
    fov_deg_spec: float | None = field(default=None, kw_only=True)
    depth_of_field_m: tuple[float, float] | None = field(default=None, kw_only=True)
    source: str = field(default="", kw_only=True)
    image_circle: ImageCircle | None = field(default=None, kw_only=True)

    model: ClassVar[str] = ""  # the `model` key of presets and meta.json
    intrinsic_keys: ClassVar[tuple[str, ...]] = ()  # the model's preset keys, in file order
    required_keys: ClassVar[tuple[str, ...]] = ()  # those of them without a default
    # how synth.geometry.render_plan renders it: "pinhole" (one view, distortion maps) or
    # "cube" (cube-map faces, for fields of view a single pinhole cannot hold)
    render_plan: ClassVar[str] = "cube"

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the standard name of the intrinsic matrix
        """(3, 3) intrinsic matrix (px)."""
        raise NotImplementedError

    @property
    def is_plain_pinhole(self) -> bool:
        """True when the frames are already an undistorted pinhole image (K alone describes
        them, no image circle): learn uses them without resampling."""
        return False

    def pixel_grid(self) -> np.ndarray:
        """(H, W, 2) pixel-centre coordinates (u, v)."""
        return pixel_grid(self.width, self.height)

    # --- the model's hooks ---------------------------------------------------------------

    @classmethod
    def _intrinsics_from_dict(cls, data: dict[str, Any]) -> dict[str, Any]:
        """Constructor keywords of the intrinsics from a preset mapping."""
        raise NotImplementedError

    def _intrinsics_to_dict(self) -> dict[str, Any]:
        """The intrinsics as preset keys (`intrinsic_keys`, in that order)."""
        raise NotImplementedError

    @classmethod
    def _intrinsics_from_meta(cls, block: dict[str, Any]) -> dict[str, Any]:
        """Constructor keywords of the intrinsics from a meta.json camera block."""
        raise NotImplementedError

    def _intrinsics_scaled(self, sx: float, sy: float) -> dict[str, Any]:
        """The intrinsics (as `dataclasses.replace` changes) of the image resized by (sx, sy)."""
        raise NotImplementedError

    def meta_dict(self) -> dict[str, Any]:
        """The model's parameters as written into meta.json (`model`, `K`, ...)."""
        raise NotImplementedError

    def focal_scaled(self, sx: float, sy: float) -> CameraDevice:
        """The camera with its focal lengths multiplied by (sx, sy) and the principal point,
        image size and circle kept (domain randomization's intrinsics jitter)."""
        raise NotImplementedError

    # --- preset mapping (assets/cameras/*.yaml) -----------------------------------------

    @classmethod
    def _check_model(cls, model: Any, where: str) -> None:
        if model != cls.model:
            raise ConfigError(f"{where}: camera model {model!r} given to the {cls.model!r} model; "
                              f"allowed: {cls.model}")

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "camera") -> CameraDevice:
        """The camera of a preset mapping (the keys of assets/cameras/*.yaml; `model`
        defaults to opencv). ConfigError on unknown or missing keys."""
        cls._check_model(data.get("model", "opencv"), where)
        allowed = (*DEVICE_KEYS, *cls.intrinsic_keys, *PRESET_ONLY_KEYS)
        unknown = set(data) - set(allowed)
        if unknown:
            raise ConfigError(f"{where}: unknown keys {sorted(unknown)} for model {cls.model!r}; "
                              f"allowed: {', '.join(allowed)}")
        required = ("name", "width", "height", "fps", "leds", *cls.required_keys)
        missing = [k for k in required if k not in data]
        if missing:
            raise ConfigError(f"{where}: missing keys {missing} for model {cls.model!r}; "
                              f"required: {', '.join(required)}")
        dof = data.get("depth_of_field_m")
        circle = data.get("image_circle")
        return cls(
            name=data["name"], width=int(data["width"]), height=int(data["height"]),
            fps=float(data["fps"]), leds=int(data["leds"]), description=str(data.get("description", "")),
            fov_deg_spec=data.get("fov_deg_spec"), depth_of_field_m=tuple(dof) if dof else None,
            source=str(data.get("source", "")),
            image_circle=ImageCircle(*(float(v) for v in circle)) if circle else None,
            **cls._intrinsics_from_dict(data),
        )

    def to_dict(self) -> dict[str, Any]:
        """The preset mapping of this camera (`from_dict(to_dict())` gives it back)."""
        circle = self.image_circle
        return {
            "name": self.name, "description": self.description, "model": self.model,
            "width": self.width, "height": self.height, **self._intrinsics_to_dict(),
            "fps": self.fps, "leds": self.leds, "fov_deg_spec": self.fov_deg_spec,
            "depth_of_field_m": list(self.depth_of_field_m) if self.depth_of_field_m else None,
            "image_circle": None if circle is None else [circle.cx, circle.cy, circle.radius],
            "source": self.source,
        }

    # --- meta.json camera block ----------------------------------------------------------

    def meta_block(self) -> dict[str, Any]:
        """The `camera` block of a sequence's meta.json (key order as written there)."""
        circle = self.image_circle
        return {
            "preset": self.name,
            "description": self.description,
            **self.meta_dict(),
            "width": self.width,
            "height": self.height,
            "fps": self.fps,
            "leds": self.leds,
            "image_circle": None if circle is None else {"cx": circle.cx, "cy": circle.cy, "radius": circle.radius},
            "depth_of_field_m": list(self.depth_of_field_m) if self.depth_of_field_m else None,
            "source": self.source,
        }

    @classmethod
    def from_meta_block(cls, block: dict[str, Any]) -> CameraDevice:
        """The camera of a meta.json `camera` block (older blocks may lack fps, leds,
        description, source: 30 Hz, 6 LEDs, empty). The datasheet FOV is not stored there."""
        cls._check_model(block.get("model", "opencv"), "meta.json camera")
        circle = block.get("image_circle")
        dof = block.get("depth_of_field_m")
        return cls(
            name=block.get("preset", "camera"), width=int(block["width"]), height=int(block["height"]),
            fps=float(block.get("fps", 30.0)), leds=int(block.get("leds", 6)),
            description=str(block.get("description") or ""), source=str(block.get("source") or ""),
            image_circle=ImageCircle(circle["cx"], circle["cy"], circle["radius"]) if circle else None,
            depth_of_field_m=tuple(dof) if dof else None,
            **cls._intrinsics_from_meta(block),
        )

    # --- resizing ------------------------------------------------------------------------

    def scaled(self, sx: float, sy: float) -> CameraDevice:
        """The same camera for the image resized by (sx, sy) (new size = round(size * s)):
        every pixel coordinate c maps to (c + 0.5) s - 0.5. The image circle is scaled with
        it when sx == sy and dropped (None) otherwise, as `synth augment --resize` does."""
        if not (sx > 0 and sy > 0):
            raise ConfigError(f"camera {self.name!r}: scale factors must be positive, got ({sx!r}, {sy!r})")
        circle = self.image_circle
        if circle is not None:
            circle = (ImageCircle(resized_coordinate(circle.cx, sx), resized_coordinate(circle.cy, sy),
                                  circle.radius * sx) if abs(sx - sy) < 1e-12 else None)
        return dataclasses.replace(self, width=int(round(self.width * sx)), height=int(round(self.height * sy)),
                                   image_circle=circle, **self._intrinsics_scaled(sx, sy))
