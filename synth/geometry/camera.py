"""Camera models: pinhole intrinsics with the OpenCV radial-tangential distortion model.

Pixel coordinates follow OpenCV: 0-based, pixel centres at integer coordinates, u to the
right, v down. Normalised coordinates are (X/Z, Y/Z) in the OpenCV camera frame.
K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]; distortion coefficients (k1, k2, p1, p2, k3).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from synth.geometry.device import (  # noqa: F401 - ImageCircle, pixel_grid: re-exported
    CameraDevice,
    ImageCircle,
    circle_mask,
    pixel_grid,
    resized_affine,
)


@dataclass(frozen=True)
class Distortion:
    """OpenCV distortion coefficients (radial k1, k2, k3; tangential p1, p2)."""

    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0

    def as_dict(self) -> dict[str, float]:
        return {"k1": self.k1, "k2": self.k2, "p1": self.p1, "p2": self.p2, "k3": self.k3}

    @property
    def is_zero(self) -> bool:
        return all(v == 0.0 for v in self.as_dict().values())


def distort(xy: np.ndarray, d: Distortion) -> np.ndarray:
    """Undistorted normalised coordinates (..., 2) -> distorted normalised coordinates."""
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3))
    xd = x * radial + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x)
    yd = y * radial + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y
    return np.stack([xd, yd], axis=-1)


def distortion_jacobian(xy: np.ndarray, d: Distortion) -> np.ndarray:
    """Jacobian d(distorted)/d(undistorted) of `distort`, shape (..., 2, 2)."""
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3))
    dradial = d.k1 + 2.0 * d.k2 * r2 + 3.0 * d.k3 * r2 * r2  # d radial / d r2
    jac = np.empty(xy.shape[:-1] + (2, 2))
    jac[..., 0, 0] = radial + 2.0 * x * x * dradial + 2.0 * d.p1 * y + 6.0 * d.p2 * x
    jac[..., 0, 1] = 2.0 * x * y * dradial + 2.0 * d.p1 * x + 2.0 * d.p2 * y
    jac[..., 1, 0] = 2.0 * x * y * dradial + 2.0 * d.p1 * x + 2.0 * d.p2 * y
    jac[..., 1, 1] = radial + 2.0 * y * y * dradial + 6.0 * d.p1 * y + 2.0 * d.p2 * x
    return jac


def max_monotonic_radius(d: Distortion, r_limit: float = 20.0, steps: int = 200_000) -> float:
    """Largest undistorted radius up to which the radial distortion r -> r*radial(r) increases.

    Beyond it the model folds back and cannot describe the image (e.g. the PillCam pinhole
    fit). Returns `r_limit` if the model stays monotonic up to it.
    """
    r = np.linspace(0.0, r_limit, steps)
    r2 = r * r
    deriv = 1.0 + 3.0 * d.k1 * r2 + 5.0 * d.k2 * r2 * r2 + 7.0 * d.k3 * r2**3
    bad = np.nonzero(deriv <= 0.0)[0]
    return float(r[bad[0] - 1]) if len(bad) else r_limit


def undistort(
    xy_d: np.ndarray, d: Distortion, iterations: int = 30, r_max: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Invert `distort` by Newton's method.

    Returns (xy, valid): undistorted normalised coordinates (..., 2) and a boolean mask of
    points that converged inside the model's monotonic range (r <= r_max).
    """
    xy_d = np.asarray(xy_d, dtype=float)
    if d.is_zero:
        return xy_d.copy(), np.ones(xy_d.shape[:-1], dtype=bool)
    if r_max is None:
        r_max = max_monotonic_radius(d)
    xy = xy_d.copy()
    for _ in range(iterations):
        residual = distort(xy, d) - xy_d
        jac = distortion_jacobian(xy, d)
        det = jac[..., 0, 0] * jac[..., 1, 1] - jac[..., 0, 1] * jac[..., 1, 0]
        det = np.where(np.abs(det) < 1e-12, 1e-12, det)
        dx = (jac[..., 1, 1] * residual[..., 0] - jac[..., 0, 1] * residual[..., 1]) / det
        dy = (-jac[..., 1, 0] * residual[..., 0] + jac[..., 0, 0] * residual[..., 1]) / det
        step = np.stack([dx, dy], axis=-1)
        # Damp steps so iterates cannot jump past the fold of the radial model.
        step_norm = np.linalg.norm(step, axis=-1, keepdims=True)
        step = step * np.minimum(1.0, 0.5 / np.maximum(step_norm, 1e-12))
        xy = xy - step
        r = np.linalg.norm(xy, axis=-1, keepdims=True)
        xy = np.where(r > r_max, xy * (r_max / np.maximum(r, 1e-12)), xy)
    err = np.linalg.norm(distort(xy, d) - xy_d, axis=-1)
    valid = (err < 1e-9) & (np.linalg.norm(xy, axis=-1) < r_max)
    return xy, valid


_DISTORTION_KEYS = ("k1", "k2", "p1", "p2", "k3")


@dataclass(frozen=True)
class CameraModel(CameraDevice):
    """A pinhole camera with OpenCV radial-tangential distortion (`model: opencv`):
    fx, fy, skew, cx, cy in pixels and the `Distortion` coefficients; device facts in
    `CameraDevice`."""

    fx: float
    fy: float
    cx: float
    cy: float
    skew: float = 0.0
    distortion: Distortion = field(default_factory=Distortion)

    model: ClassVar[str] = "opencv"
    intrinsic_keys: ClassVar[tuple[str, ...]] = ("fx", "fy", "skew", "cx", "cy", *_DISTORTION_KEYS)
    required_keys: ClassVar[tuple[str, ...]] = ("fx", "fy", "cx", "cy")
    render_plan: ClassVar[str] = "pinhole"

    @property
    def is_plain_pinhole(self) -> bool:
        return self.distortion.is_zero and self.image_circle is None

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the standard name of the intrinsic matrix
        """(3, 3) intrinsic matrix."""
        return np.array([[self.fx, self.skew, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def pixels_to_normalized(self, uv: np.ndarray) -> np.ndarray:
        """Pixels (..., 2) -> distorted normalised coordinates (..., 2)."""
        y = (uv[..., 1] - self.cy) / self.fy
        x = (uv[..., 0] - self.cx - self.skew * y) / self.fx
        return np.stack([x, y], axis=-1)

    def normalized_to_pixels(self, xy_d: np.ndarray) -> np.ndarray:
        """Distorted normalised coordinates (..., 2) -> pixels (..., 2)."""
        u = self.fx * xy_d[..., 0] + self.skew * xy_d[..., 1] + self.cx
        v = self.fy * xy_d[..., 1] + self.cy
        return np.stack([u, v], axis=-1)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Camera-frame points (..., 3) in metres -> pixels (..., 2) and a validity mask.

        A point is valid if it lies in front of the camera (z > 0) and inside the
        monotonic range of the distortion model; the pixel may still lie outside the image.
        """
        z = points[..., 2]
        safe_z = np.where(z > 1e-12, z, 1.0)
        xy = points[..., :2] / safe_z[..., None]
        r_max = max_monotonic_radius(self.distortion)
        valid = (z > 1e-12) & (np.linalg.norm(xy, axis=-1) < r_max)
        return self.normalized_to_pixels(distort(xy, self.distortion)), valid

    def unproject(self, uv: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (..., 2) with z-depth (...) in metres -> camera-frame points (..., 3), valid."""
        xy, valid = undistort(self.pixels_to_normalized(uv), self.distortion)
        points = np.concatenate([xy * depth[..., None], depth[..., None]], axis=-1)
        return points, valid & (depth > 0)

    def pixel_rays(self, uv: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (..., 2) (default: every pixel) -> unit rays (..., 3) and a validity mask."""
        uv = self.pixel_grid() if uv is None else np.asarray(uv, dtype=float)
        xy, valid = undistort(self.pixels_to_normalized(uv), self.distortion)
        rays = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
        return rays / np.linalg.norm(rays, axis=-1, keepdims=True), valid

    def valid_pixels(self) -> np.ndarray:
        """(H, W) bool: inside the distortion model's range and the image circle."""
        _, valid = undistort(self.pixels_to_normalized(self.pixel_grid()), self.distortion)
        return valid & circle_mask(self.width, self.height, self.image_circle)

    def meta_dict(self) -> dict:
        """The model's parameters as written into meta.json."""
        return {"model": self.model, "K": self.K.tolist(), "distortion": self.distortion.as_dict()}

    @classmethod
    def _intrinsics_from_dict(cls, data: dict[str, Any]) -> dict[str, Any]:
        return dict(fx=float(data["fx"]), fy=float(data["fy"]), cx=float(data["cx"]), cy=float(data["cy"]),
                    skew=float(data.get("skew", 0.0)),
                    distortion=Distortion(*(float(data.get(k, 0.0)) for k in _DISTORTION_KEYS)))

    def _intrinsics_to_dict(self) -> dict[str, Any]:
        return {"fx": self.fx, "fy": self.fy, "skew": self.skew, "cx": self.cx, "cy": self.cy,
                **self.distortion.as_dict()}

    @classmethod
    def _intrinsics_from_meta(cls, block: dict[str, Any]) -> dict[str, Any]:
        K = np.array(block["K"], dtype=float)  # noqa: N806
        return dict(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], skew=K[0, 1],
                    distortion=Distortion(**{k: float(v) for k, v in (block.get("distortion") or {}).items()}))

    def _intrinsics_scaled(self, sx: float, sy: float) -> dict[str, Any]:
        return {**resized_affine(self.fx, self.fy, self.cx, self.cy, sx, sy), "skew": self.skew * sx}

    def focal_scaled(self, sx: float, sy: float) -> CameraModel:
        return dataclasses.replace(self, fx=self.fx * sx, fy=self.fy * sy)


@dataclass(frozen=True)
class PinholeRender:
    """An undistorted pinhole image that covers a distorted camera's whole frame."""

    width: int
    height: int
    f: float
    cx: float
    cy: float

    @property
    def K(self) -> np.ndarray:  # noqa: N802
        return np.array([[self.f, 0.0, self.cx], [0.0, self.f, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class DistortionMaps:
    """Per output pixel, where to sample the pinhole render (cv2.remap maps, float32)."""

    map_x: np.ndarray  # (H, W) render column, -1 where the camera model is invalid
    map_y: np.ndarray  # (H, W) render row, -1 where the camera model is invalid
    valid: np.ndarray  # (H, W) bool
    # (H, W) float32 factor from the sampled view's z-depth to the camera's z-depth
    # (None: the render is the camera's own view, factor 1).
    depth_scale: np.ndarray | None = None


def plan_pinhole_render(
    camera: CameraModel,
    oversample: float = 1.0,
    density_quantile: float = 0.9,
    margin_px: int = 2,
    max_size: int = 4096,
) -> tuple[PinholeRender, DistortionMaps]:
    """Choose a pinhole render that covers every valid pixel of `camera`, and its remap maps.

    The render's focal length is the `density_quantile` quantile of the distorted image's
    local pixel density (1.0: no output pixel is undersampled; the default 0.9 ignores the
    frame corners, where polynomial fits such as MiroCam's stretch beyond the calibrated
    range) times `oversample`, and never below max(fx, fy). Raises ValueError if the
    field of view is too wide for one pinhole frustum within `max_size` pixels.
    """
    xy_d = camera.pixels_to_normalized(camera.pixel_grid())
    xy, valid = undistort(xy_d, camera.distortion)
    valid &= circle_mask(camera.width, camera.height, camera.image_circle)
    if not valid.any():
        raise ValueError(f"camera {camera.name!r}: no pixel inside the distortion model's range")
    # Local magnification of the distortion (largest singular value of its Jacobian).
    jac = distortion_jacobian(xy[valid], camera.distortion)
    sigma = np.linalg.norm(jac, ord=2, axis=(-2, -1))
    density = max(camera.fx, camera.fy) * float(np.quantile(sigma, density_quantile))
    f = max(camera.fx, camera.fy, density) * oversample
    lo = xy[valid].min(axis=0)
    hi = xy[valid].max(axis=0)
    width = int(math.ceil((hi[0] - lo[0]) * f)) + 1 + 2 * margin_px
    height = int(math.ceil((hi[1] - lo[1]) * f)) + 1 + 2 * margin_px
    if max(width, height) > max_size:
        raise ValueError(
            f"camera {camera.name!r} needs a {width}x{height} pinhole render (limit {max_size}): "
            "the field of view is too wide for one pinhole frustum"
        )
    render = PinholeRender(width, height, f, margin_px - lo[0] * f, margin_px - lo[1] * f)
    map_x = np.where(valid, xy[..., 0] * f + render.cx, -1.0).astype(np.float32)
    map_y = np.where(valid, xy[..., 1] * f + render.cy, -1.0).astype(np.float32)
    return render, DistortionMaps(map_x, map_y, valid)
