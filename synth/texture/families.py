"""Organ-specific texture families layered on the base mucosa of `make_mucosa`.

- "colon": the base mucosa unchanged (vessels visible through a smooth, wet epithelium).
- "small-intestine": a velvety carpet of villi (dense round bumps 0.5-1 mm apart) in the
  relief and, faintly, in the albedo; brighter, yellower pink; vessels mostly hidden.
- "stomach": paler orange-pink with the areae gastricae (polygonal mucosal areas 2-5 mm
  across, separated by shallow grooves) and few visible vessels.

Sizes are physical (metres) and converted to texels with `MucosaParams.texel_size_m`, so
that parameter should match the organ's texture tile (tile length / texture width).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from synth.texture.mucosa import MucosaParams

FAMILIES = ("colon", "small-intestine", "stomach")


@functools.cache
def _shipped_organ_defaults() -> dict[str, Any]:
    from synth.resources import default_scenes_path, load_yaml, read_config_text

    path = default_scenes_path()
    return (load_yaml(read_config_text(path), str(path)) or {}).get("organ_defaults") or {}


def family_defaults(family: str) -> dict[str, Any]:
    """MucosaParams values of a texture family (colours sRGB in [0, 1]): the `texture` block of
    the organ of that name in the shipped scenes.yaml's `organ_defaults` (colon: none), the
    one place these values are kept (the file is read once per process)."""
    check_family(family)
    texture = (_shipped_organ_defaults().get(family) or {}).get("texture") or {}
    return {k: tuple(v) if isinstance(v, list) else v for k, v in texture.items()}


@dataclass(frozen=True)
class FamilyRelief:
    """Sizes (metres) and strengths of the family-specific micro-relief."""

    villi_spacing_m: float = 0.0006  # centre-to-centre distance of villi
    villi_height_m: float = 0.0001  # relief amplitude of one villus
    villi_shade: float = 0.05  # relative albedo brightening of villus tips
    area_spacing_m: float = 0.0035  # mean size of the areae gastricae (2-5 mm)
    area_groove_m: float = 0.0005  # width of the grooves between areae
    area_depth_m: float = 0.00005  # depth of those grooves
    area_shade: float = 0.04  # relative darkening in the grooves


def family_params(family: str, params: MucosaParams) -> MucosaParams:
    """`params` with the family's defaults (`family_defaults`) applied (colon: unchanged)."""
    return dataclasses.replace(params, **family_defaults(family))


def check_family(family: str) -> None:
    """Raise ValueError unless `family` is one of FAMILIES."""
    if family not in FAMILIES:
        raise ValueError(f"unknown texture family {family!r}; allowed: {', '.join(FAMILIES)}")


def worley_cells(
    rng: np.random.Generator, shape: tuple[int, int], spacing_px: float, jitter: float = 0.8
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cellular noise on a wrapping (H, W) canvas from one jittered seed per grid cell of
    about `spacing_px` texels: distances (texels) to the nearest and second-nearest seed
    (F1, F2, float32) and the nearest seed's index (int32), each (H, W)."""
    h, w = shape
    ny, nx = max(int(round(h / spacing_px)), 3), max(int(round(w / spacing_px)), 3)
    ch, cw = np.float32(h / ny), np.float32(w / nx)
    jit = (0.5 + jitter * (rng.random((2, ny, nx)) - 0.5)).astype(np.float32)
    y = np.arange(h, dtype=np.float32) + np.float32(0.5)
    x = np.arange(w, dtype=np.float32) + np.float32(0.5)
    cy, cx = (y // ch).astype(np.int64), (x // cw).astype(np.int64)
    ids = np.arange(ny * nx, dtype=np.int32).reshape(ny, nx)
    f1 = np.full(shape, np.inf, np.float32)
    f2 = np.full(shape, np.inf, np.float32)
    idx = np.zeros(shape, np.int32)
    for di in (-1, 0, 1):
        row = cy + di
        wrap_row = row % ny
        # Seed offsets of the cells in this row band, gathered row-wise first (cheap).
        jx_rows, jy_rows, id_rows = jit[0][wrap_row], jit[1][wrap_row], ids[wrap_row]  # (H, nx)
        for dj in (-1, 0, 1):
            col = cx + dj
            wrap_col = col % nx
            dx = x[None, :] - (col[None, :] + np.take(jx_rows, wrap_col, axis=1)) * cw
            dy = y[:, None] - (row[:, None] + np.take(jy_rows, wrap_col, axis=1)) * ch
            d = np.sqrt(dx * dx + dy * dy)
            closer = d < f1
            np.minimum(f2, np.maximum(f1, d), out=f2)
            np.minimum(f1, d, out=f1)
            idx = np.where(closer, np.take(id_rows, wrap_col, axis=1), idx)
    return f1, f2, idx


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def villi_relief(
    rng: np.random.Generator, shape: tuple[int, int], texel_size_m: float, relief: FamilyRelief
) -> tuple[np.ndarray, np.ndarray]:
    """Villi: relief (H, W) metres (rounded bumps, one per cell, random heights) and the
    matching albedo factor (H, W) around 1 (tips paler, gaps darker)."""
    spacing_px = max(relief.villi_spacing_m / texel_size_m, 3.0)
    f1, _, idx = worley_cells(rng, shape, spacing_px, jitter=0.7)
    amp = rng.uniform(0.6, 1.0, int(idx.max()) + 1).astype(np.float32)[idx]
    r = np.clip(f1 / np.float32(0.5 * spacing_px), 0.0, 1.0)
    bump = amp * (1.0 - r * r) ** 2  # finger tips: narrower than their cells
    height = relief.villi_height_m * bump
    shade = 1.0 + relief.villi_shade * (bump - bump.mean()) / max(float(bump.std()), 1e-6)
    return height, shade.astype(np.float32)


def gastric_areas(
    rng: np.random.Generator, shape: tuple[int, int], texel_size_m: float, relief: FamilyRelief
) -> tuple[np.ndarray, np.ndarray]:
    """Areae gastricae: relief (H, W) metres (slightly domed polygons separated by shallow
    grooves) and the albedo factor (H, W) (darker grooves, per-area brightness)."""
    spacing_px = max(relief.area_spacing_m / texel_size_m, 4.0)
    f1, f2, idx = worley_cells(rng, shape, spacing_px, jitter=0.9)
    groove_px = max(relief.area_groove_m / texel_size_m, 1.0)
    groove = 1.0 - _smoothstep((f2 - f1) / np.float32(groove_px))
    dome = 1.0 - np.clip(f1 / np.float32(0.6 * spacing_px), 0.0, 1.0) ** 2
    height = relief.area_depth_m * (0.3 * dome - groove)
    brightness = rng.uniform(-1.0, 1.0, int(idx.max()) + 1).astype(np.float32)[idx]
    shade = (1.0 - relief.area_shade * groove) * (1.0 + 0.25 * relief.area_shade * brightness)
    return height.astype(np.float32), shade.astype(np.float32)
