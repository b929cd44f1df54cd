"""Wide-angle camera models: OpenCV Kannala-Brandt fisheye and the Scaramuzza
omnidirectional polynomial (MATLAB `fisheyeIntrinsics`).

Both expose the interface of `synth.geometry.camera.CameraModel` that the renderer, the
ground-truth code and the loaders use: `pixel_grid`, `project`, `unproject` (z-depth),
`pixel_rays`, `valid_pixels`, `K`, `model`, `meta_dict`. Pixels follow OpenCV (0-based,
centres at integers). Incidence angles theta are measured from the optical axis (+z); only
theta < 90 degrees is modelled (z-depth is undefined beyond it).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from synth.errors import ConfigError
from synth.geometry.device import CameraDevice, circle_mask, resized_affine, resized_coordinate

THETA_LIMIT = math.radians(89.5)  # beyond this z-depth becomes meaningless
_KB_KEYS = ("k1", "k2", "k3", "k4")
_SCARAMUZZA_KEYS = ("a0", "a2", "a3", "a4", "cx", "cy")


def _axis_angles(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Camera-frame points (..., 3) -> (theta, cos(phi), sin(phi)) of their rays."""
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    r = np.hypot(x, y)
    theta = np.arctan2(r, z)
    safe = np.where(r > 1e-15, r, 1.0)
    return theta, np.where(r > 1e-15, x / safe, 1.0), np.where(r > 1e-15, y / safe, 0.0)


def _rays_to_points(rays: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Unit rays (..., 3) with z-depth (...) -> points (..., 3)."""
    cz = np.where(rays[..., 2] > 1e-12, rays[..., 2], 1.0)
    return rays * (depth / cz)[..., None]


@dataclass(frozen=True)
class _RayCamera(CameraDevice):
    """Methods shared by the ray-based models: everything follows from `pixel_rays`."""

    def pixel_rays(self, uv: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def unproject(self, uv: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (..., 2) with z-depth (...) metres -> camera-frame points (..., 3), valid."""
        rays, valid = self.pixel_rays(uv)
        return _rays_to_points(rays, depth), valid & (depth > 0)

    def valid_pixels(self) -> np.ndarray:
        """(H, W) bool: inside the model's range and the image circle."""
        _, valid = self.pixel_rays()
        return valid & circle_mask(self.width, self.height, self.image_circle)


@dataclass(frozen=True)
class KannalaBrandtCamera(_RayCamera):
    """OpenCV fisheye model (cv2.fisheye): theta_d = theta (1 + k1 t^2 + k2 t^4 + k3 t^6 + k4 t^8),
    u = fx theta_d cos(phi) + cx, v = fy theta_d sin(phi) + cy."""

    fx: float
    fy: float
    cx: float
    cy: float
    k1: float = 0.0
    k2: float = 0.0
    k3: float = 0.0
    k4: float = 0.0

    model: ClassVar[str] = "kannala-brandt"
    intrinsic_keys: ClassVar[tuple[str, ...]] = ("fx", "fy", "cx", "cy", *_KB_KEYS)
    required_keys: ClassVar[tuple[str, ...]] = ("fx", "fy", "cx", "cy")

    @property
    def K(self) -> np.ndarray:  # noqa: N802
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def _theta_d(self, theta: np.ndarray) -> np.ndarray:
        t2 = theta * theta
        return theta * (1.0 + t2 * (self.k1 + t2 * (self.k2 + t2 * (self.k3 + t2 * self.k4))))

    def _dtheta_d(self, theta: np.ndarray) -> np.ndarray:
        t2 = theta * theta
        return 1.0 + t2 * (3 * self.k1 + t2 * (5 * self.k2 + t2 * (7 * self.k3 + t2 * 9 * self.k4)))

    @property
    def theta_max(self) -> float:
        """Largest modelled incidence angle (radians): the polynomial's fold or THETA_LIMIT
        (computed once per camera)."""
        cached = self.__dict__.get("_theta_max_cache")
        if cached is None:
            t = np.linspace(0.0, THETA_LIMIT, 20001)
            bad = np.nonzero(self._dtheta_d(t) <= 0.0)[0]
            cached = float(t[bad[0] - 1]) if len(bad) else THETA_LIMIT
            object.__setattr__(self, "_theta_max_cache", cached)
        return cached

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Camera-frame points (..., 3) -> pixels (..., 2), valid (theta <= theta_max)."""
        theta, c, s = _axis_angles(np.asarray(points, dtype=float))
        td = self._theta_d(theta)
        uv = np.stack([self.fx * td * c + self.cx, self.fy * td * s + self.cy], axis=-1)
        return uv, theta <= self.theta_max

    def pixel_rays(self, uv: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (..., 2) (default: every pixel) -> unit rays (..., 3), valid."""
        uv = self.pixel_grid() if uv is None else np.asarray(uv, dtype=float)
        xd = (uv[..., 0] - self.cx) / self.fx
        yd = (uv[..., 1] - self.cy) / self.fy
        td = np.hypot(xd, yd)
        t_max = self.theta_max
        theta = np.minimum(td, t_max)
        for _ in range(30):
            theta = np.clip(theta - (self._theta_d(theta) - td) / self._dtheta_d(theta), 0.0, t_max)
        valid = (np.abs(self._theta_d(theta) - td) < 1e-9) & (theta < t_max)
        safe = np.where(td > 1e-15, td, 1.0)
        c, s = np.where(td > 1e-15, xd / safe, 1.0), np.where(td > 1e-15, yd / safe, 0.0)
        st = np.sin(theta)
        return np.stack([st * c, st * s, np.cos(theta)], axis=-1), valid

    def meta_dict(self) -> dict:
        return {
            "model": self.model,
            "K": self.K.tolist(),
            "kannala_brandt": {"k1": self.k1, "k2": self.k2, "k3": self.k3, "k4": self.k4},
            "distortion": None,
            "theta_max_deg": math.degrees(self.theta_max),
        }

    @classmethod
    def _intrinsics_from_dict(cls, data: dict[str, Any]) -> dict[str, Any]:
        return dict(fx=float(data["fx"]), fy=float(data["fy"]), cx=float(data["cx"]), cy=float(data["cy"]),
                    **{k: float(data.get(k, 0.0)) for k in _KB_KEYS})

    def _intrinsics_to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.intrinsic_keys}

    @classmethod
    def _intrinsics_from_meta(cls, block: dict[str, Any]) -> dict[str, Any]:
        K = np.array(block["K"], dtype=float)  # noqa: N806
        return dict(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2],
                    **{k: float(v) for k, v in block["kannala_brandt"].items()})

    def _intrinsics_scaled(self, sx: float, sy: float) -> dict[str, Any]:
        # theta_d is unchanged; the affine part (fx, fy, cx, cy) scales like a pinhole K
        return resized_affine(self.fx, self.fy, self.cx, self.cy, sx, sy)

    def focal_scaled(self, sx: float, sy: float) -> KannalaBrandtCamera:
        return dataclasses.replace(self, fx=self.fx * sx, fy=self.fy * sy)


@dataclass(frozen=True)
class ScaramuzzaCamera(_RayCamera):
    """Scaramuzza omnidirectional model as in MATLAB's fisheyeIntrinsics (stretch matrix
    identity): the pixel (u, v) sees the ray (u - cx, v - cy, a0 + a2 rho^2 + a3 rho^3 + a4 rho^4),
    rho = |(u - cx, v - cy)| in pixels."""

    a0: float
    a2: float
    a3: float
    a4: float
    cx: float
    cy: float

    model: ClassVar[str] = "scaramuzza"
    intrinsic_keys: ClassVar[tuple[str, ...]] = _SCARAMUZZA_KEYS
    required_keys: ClassVar[tuple[str, ...]] = _SCARAMUZZA_KEYS

    @property
    def K(self) -> np.ndarray:  # noqa: N802
        """Equivalent pinhole matrix at the image centre (f = a0)."""
        return np.array([[self.a0, 0.0, self.cx], [0.0, self.a0, self.cy], [0.0, 0.0, 1.0]])

    def _f(self, rho: np.ndarray) -> np.ndarray:
        return self.a0 + rho * rho * (self.a2 + rho * (self.a3 + rho * self.a4))

    def _theta(self, rho: np.ndarray) -> np.ndarray:
        return np.arctan2(rho, self._f(rho))

    def _table(self) -> tuple[np.ndarray, np.ndarray]:
        """Monotonic (theta, rho) samples up to the fold or THETA_LIMIT."""
        cached = self.__dict__.get("_table_cache")
        if cached is not None:
            return cached
        rho = np.linspace(0.0, 4.0 * max(self.width, self.height), 40001)
        theta = self._theta(rho)
        stop = np.nonzero((np.diff(theta) <= 0.0) | (theta[1:] > THETA_LIMIT))[0]
        n = stop[0] + 1 if len(stop) else len(rho)
        table = (theta[:n], rho[:n])
        object.__setattr__(self, "_table_cache", table)
        return table

    @property
    def theta_max(self) -> float:
        return float(self._table()[0][-1])

    @property
    def rho_max(self) -> float:
        return float(self._table()[1][-1])

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        theta, c, s = _axis_angles(np.asarray(points, dtype=float))
        t_tab, r_tab = self._table()
        rho = np.interp(theta, t_tab, r_tab)
        for _ in range(3):  # Newton on theta(rho) = theta
            h = 1e-4
            d = (self._theta(rho + h) - self._theta(rho - h)) / (2 * h)
            rho = np.clip(rho - (self._theta(rho) - theta) / np.where(np.abs(d) > 1e-12, d, 1e-12), 0.0,
                          self.rho_max)
        uv = np.stack([self.cx + rho * c, self.cy + rho * s], axis=-1)
        return uv, theta <= self.theta_max

    def pixel_rays(self, uv: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        uv = self.pixel_grid() if uv is None else np.asarray(uv, dtype=float)
        x, y = uv[..., 0] - self.cx, uv[..., 1] - self.cy
        rho = np.hypot(x, y)
        rays = np.stack([x, y, self._f(rho)], axis=-1)
        rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
        return rays, rho < self.rho_max

    def meta_dict(self) -> dict:
        return {
            "model": self.model,
            "K": self.K.tolist(),
            "scaramuzza": {"a0": self.a0, "a2": self.a2, "a3": self.a3, "a4": self.a4,
                           "cx": self.cx, "cy": self.cy, "stretch": [[1.0, 0.0], [0.0, 1.0]]},
            "distortion": None,
            "theta_max_deg": math.degrees(self.theta_max),
        }

    @classmethod
    def _intrinsics_from_dict(cls, data: dict[str, Any]) -> dict[str, Any]:
        return {k: float(data[k]) for k in _SCARAMUZZA_KEYS}

    def _intrinsics_to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in _SCARAMUZZA_KEYS}

    @classmethod
    def _intrinsics_from_meta(cls, block: dict[str, Any]) -> dict[str, Any]:
        return {k: float(block["scaramuzza"][k]) for k in _SCARAMUZZA_KEYS}

    def _intrinsics_scaled(self, sx: float, sy: float) -> dict[str, Any]:
        # rho -> s rho and f(rho) -> s f(rho): every pixel keeps its ray (no stretch: sx == sy)
        if abs(sx - sy) > 1e-12:
            raise ConfigError(f"camera {self.name!r}: the scaramuzza model needs sx == sy (it has no stretch), "
                              f"got ({sx!r}, {sy!r})")
        return dict(a0=self.a0 * sx, a2=self.a2 / sx, a3=self.a3 / sx**2, a4=self.a4 / sx**3,
                    cx=resized_coordinate(self.cx, sx), cy=resized_coordinate(self.cy, sy))

    def focal_scaled(self, sx: float, sy: float) -> ScaramuzzaCamera:
        # the whole polynomial scaled by s about the centre (rho -> rho s keeps its shape)
        s = float(np.sqrt(sx * sy))
        return dataclasses.replace(self, a0=self.a0 * s, a2=self.a2 / s, a3=self.a3 / s**2, a4=self.a4 / s**3)
