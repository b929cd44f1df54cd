"""Procedural mucosa: pink-to-red albedo with low-frequency variation, a branching vessel
network, and a fine height field (as a tangent-space normal map) for the wet, bumpy look.

Texture axes: columns (u) run along the organ, rows (v) around it. Both wrap.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from synth.texture.noise import periodic_noise


@dataclass(frozen=True)
class MucosaParams:
    """Colours are sRGB in [0, 1]; sizes in texels unless stated."""

    height_px: int = 1024
    width_px: int = 2048
    base_color: tuple[float, float, float] = (0.90, 0.50, 0.42)
    dark_color: tuple[float, float, float] = (0.78, 0.30, 0.26)
    pale_color: tuple[float, float, float] = (0.95, 0.68, 0.56)
    color_variation: float = 0.6
    vessel_color: tuple[float, float, float] = (0.55, 0.12, 0.14)
    deep_vessel_color: tuple[float, float, float] = (0.50, 0.28, 0.40)
    vessel_density: float = 1.0
    vessel_width_px: float = 5.0
    vessel_opacity: float = 0.5
    bump_height_m: float = 0.00004
    texel_size_m: float = 0.00016
    roughness: float = 0.15
    specular: float = 0.5


@dataclass(frozen=True)
class MucosaTexture:
    """albedo: (H, W, 3) uint8 sRGB; normal: (H, W, 3) uint8 tangent-space normal map
    (x along u, y along v, z out of the surface, encoded as 0.5 * n + 0.5)."""

    albedo: np.ndarray
    normal: np.ndarray
    roughness: float
    specular: float


def _draw_wrapped(canvas: np.ndarray, pts: np.ndarray, width: float) -> None:
    """Draw an anti-aliased polyline on a wrapping canvas (float32, values add up to 1)."""
    h, w = canvas.shape
    thickness = max(int(round(width)), 1)
    shift = 4
    scale = 1 << shift
    base = pts.copy()
    base[:, 0] %= w
    base[:, 1] %= h
    offset = pts[0] - base[0]
    local = pts - offset
    layer = np.zeros_like(canvas)
    for dx in (-w, 0, w):
        for dy in (-h, 0, h):
            p = np.round((local + [dx, dy]) * scale).astype(np.int32)
            cv2.polylines(layer, [p], False, 1.0, thickness, cv2.LINE_AA, shift)
    np.maximum(canvas, layer, out=canvas)


def vessel_network(
    rng: np.random.Generator, shape: tuple[int, int], density: float, width_px: float
) -> tuple[np.ndarray, np.ndarray]:
    """Branching vessels as two coverage maps in [0, 1] (fine superficial, coarse deep)."""
    h, w = shape
    fine = np.zeros(shape, np.float32)
    deep = np.zeros(shape, np.float32)
    n_roots = max(int(round(density * h * w / 60_000)), 1)
    step = 4.0
    for _ in range(n_roots):
        is_deep = rng.random() < 0.3
        stack = [(rng.uniform(0, w), rng.uniform(0, h), rng.uniform(0, 2 * np.pi),
                  width_px * (1.8 if is_deep else 1.0) * rng.uniform(0.7, 1.3), 0)]
        while stack:
            x, y, ang, wid, depth = stack.pop()
            pts = [(x, y)]
            length = rng.uniform(25, 90) * (1.0 + wid / width_px)
            for _ in range(int(length / step)):
                ang += rng.normal(0.0, 0.25)
                x += step * np.cos(ang)
                y += step * np.sin(ang)
                pts.append((x, y))
            _draw_wrapped(deep if is_deep else fine, np.array(pts), wid)
            if wid > 1.1 and depth < 7:
                for sign in (-1.0, 1.0):
                    if rng.random() < 0.8:
                        stack.append((x, y, ang + sign * rng.uniform(0.3, 0.9),
                                      wid * rng.uniform(0.6, 0.8), depth + 1))
    return fine, cv2.GaussianBlur(deep, (0, 0), 2.0)


def make_mucosa(params: MucosaParams, rng: np.random.Generator) -> MucosaTexture:
    """Generate the mucosa texture from `params` with the generator `rng`."""
    shape = (params.height_px, params.width_px)
    low = periodic_noise(rng, shape, beta=3.0, min_wavelength_px=40, max_wavelength_px=1024)
    mid = periodic_noise(rng, shape, beta=2.0, min_wavelength_px=6, max_wavelength_px=120)
    base = np.asarray(params.base_color, np.float32)
    dark = np.asarray(params.dark_color, np.float32)
    pale = np.asarray(params.pale_color, np.float32)
    t = np.clip(params.color_variation * (0.5 * low + 0.15 * mid), -1.0, 1.0)[..., None]
    albedo = np.where(t > 0, base + t * (dark - base), base - t * (pale - base))

    fine, deep = vessel_network(rng, shape, params.vessel_density, params.vessel_width_px)
    fine = cv2.GaussianBlur(fine, (0, 0), 0.7)  # capillaries sit under the epithelium
    fine_a = (params.vessel_opacity * fine)[..., None]
    deep_a = (0.6 * params.vessel_opacity * deep)[..., None]
    albedo = albedo * (1 - deep_a) + np.asarray(params.deep_vessel_color, np.float32) * deep_a
    albedo = albedo * (1 - fine_a) + np.asarray(params.vessel_color, np.float32) * fine_a

    # Height field (metres): mucosal micro-relief plus slightly raised superficial vessels.
    bumps = periodic_noise(rng, shape, beta=1.5, min_wavelength_px=3, max_wavelength_px=60)
    height = params.bump_height_m * (0.6 * bumps + 0.3 * mid + 1.5 * fine)
    dh_dv = (np.roll(height, -1, 0) - np.roll(height, 1, 0)) / (2 * params.texel_size_m)
    dh_du = (np.roll(height, -1, 1) - np.roll(height, 1, 1)) / (2 * params.texel_size_m)
    normal = np.stack([-dh_du, -dh_dv, np.ones_like(height)], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    return MucosaTexture(
        albedo=np.round(np.clip(albedo, 0, 1) * 255).astype(np.uint8),
        normal=np.round((normal * 0.5 + 0.5) * 255).astype(np.uint8),
        roughness=params.roughness,
        specular=params.specular,
    )
