"""Procedural mucosa: pink-to-red albedo with low-frequency variation, a branching vessel
network, and a fine height field (bump-mapped in the shader) for the wet, bumpy look.

Texture axes: columns (u) run along the organ, rows (v) around it. Both wrap.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from synth.texture.families import FamilyRelief, check_family, gastric_areas, villi_relief
from synth.texture.noise import periodic_noise


@dataclass(frozen=True)
class MucosaParams:
    """Colours are sRGB in [0, 1]; sizes in texels unless stated."""

    height_px: int = 1024
    width_px: int = 2048
    # the in-vivo defaults of scenes.yaml: pale salmon-pink, faint thin vessels (docs/look.md)
    base_color: tuple[float, float, float] = (0.95, 0.68, 0.56)
    dark_color: tuple[float, float, float] = (0.88, 0.53, 0.44)
    pale_color: tuple[float, float, float] = (0.98, 0.80, 0.70)
    color_variation: float = 0.6
    vessel_color: tuple[float, float, float] = (0.62, 0.22, 0.22)
    deep_vessel_color: tuple[float, float, float] = (0.50, 0.28, 0.40)
    vessel_density: float = 0.8
    vessel_width_px: float = 3.0
    vessel_opacity: float = 0.2
    bump_height_m: float = 0.00004
    texel_size_m: float = 0.00016
    roughness: float = 0.15
    specular: float = 0.5
    # wrap-lighting share of the diffuse term, in [0, 1): light reaching a point of the
    # translucent mucosa from under its surface softens the shading (0: Lambert)
    translucency: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.translucency < 1.0:
            from synth.errors import ConfigError

            raise ConfigError(f"'texture.translucency' must be in [0, 1), got {self.translucency!r}")


@dataclass(frozen=True)
class MucosaTexture:
    """albedo: (H, W, 3) uint8 sRGB; height: (H, W) uint8 relief, metres = height / 255 *
    height_scale_m (shipped to the GPU as the alpha channel of one RGBA texture)."""

    albedo: np.ndarray
    height: np.ndarray
    height_scale_m: float
    roughness: float
    specular: float
    translucency: float = 0.0

    @property
    def rgba(self) -> np.ndarray:
        """(H, W, 4) uint8: sRGB albedo and relief in alpha."""
        return np.concatenate([self.albedo, self.height[..., None]], axis=-1)

    def normal_map(self, texel_size_m: float) -> np.ndarray:
        """(H, W, 3) float unit normals (x along u, y along v, z out) of the relief."""
        h = self.height.astype(np.float64) / 255.0 * self.height_scale_m
        dh_dv = (np.roll(h, -1, 0) - np.roll(h, 1, 0)) / (2 * texel_size_m)
        dh_du = (np.roll(h, -1, 1) - np.roll(h, 1, 1)) / (2 * texel_size_m)
        n = np.stack([-dh_du, -dh_dv, np.ones_like(h)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)


def _draw_wrapped(canvas: np.ndarray, pts: np.ndarray, width: float) -> None:
    """Draw an anti-aliased polyline (value 1) on a canvas that wraps in both axes: the
    polyline is drawn at each periodic shift whose bounding box meets the canvas."""
    h, w = canvas.shape
    thickness = max(int(round(width)), 1)
    shift = 4
    scale = 1 << shift
    offset = np.floor(pts[0] / [w, h]) * [w, h]
    local = pts - offset
    lo, hi = local.min(axis=0) - thickness, local.max(axis=0) + thickness
    for dx in (-w, 0, w):
        if hi[0] + dx < 0 or lo[0] + dx >= w:
            continue
        for dy in (-h, 0, h):
            if hi[1] + dy < 0 or lo[1] + dy >= h:
                continue
            p = np.round((local + [dx, dy]) * scale).astype(np.int32)
            cv2.polylines(canvas, [p], False, 1.0, thickness, cv2.LINE_AA, shift)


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


def make_mucosa(
    params: MucosaParams,
    rng: np.random.Generator,
    family: str = "colon",
    relief: FamilyRelief | None = None,
) -> MucosaTexture:
    """Generate the mucosa texture from `params` with the generator `rng`.

    family: "colon" (the base mucosa), "small-intestine" (adds villi) or "stomach" (adds
    areae gastricae); see synth.texture.families. The extra layers draw from `rng` after
    the base mucosa, so the colon family is exactly the base texture. `relief` sets the
    families' sizes and strengths (default FamilyRelief()); combine with
    `families.family_params` for the families' colours.
    """
    check_family(family)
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
    if family != "colon":
        layer = villi_relief if family == "small-intestine" else gastric_areas
        extra, shade = layer(rng, shape, params.texel_size_m, relief or FamilyRelief())
        height = height + extra
        albedo = albedo * shade[..., None]
    lo, hi = float(height.min()), float(height.max())
    return MucosaTexture(
        albedo=np.round(np.clip(albedo, 0, 1) * 255).astype(np.uint8),
        height=np.round((height - lo) / max(hi - lo, 1e-12) * 255).astype(np.uint8),
        height_scale_m=hi - lo,
        roughness=params.roughness,
        specular=params.specular,
        translucency=params.translucency,
    )
