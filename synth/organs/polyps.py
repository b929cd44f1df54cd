"""Polyps on the organ wall: sessile domes and pedunculated (stalked) polyps.

Each polyp is a separate closed surface that sinks into the wall at its base, so it sits
flush on curved walls; the renderer labels its pixels (the polyp mask). Placement is on
vertices of a tube mesh (synth.organs.tube), away from the organ's ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from synth.errors import ConfigError
from synth.organs.tube import OrganMesh

POLYP_KINDS = ("sessile", "pedunculated")


@dataclass(frozen=True)
class PolypParams:
    """Polyp count, shapes and sizes (millimetres where the key says so)."""

    count: int = 0
    pedunculated_fraction: float = 0.3
    diameter_mm: tuple[float, float] = (4.0, 14.0)  # sessile base / pedunculated head
    height_ratio: tuple[float, float] = (0.35, 0.8)  # sessile protrusion / base diameter
    stalk_length_mm: tuple[float, float] = (4.0, 10.0)
    stalk_diameter_mm: tuple[float, float] = (2.0, 3.5)
    max_tilt_deg: float = 30.0
    lobulation: float = 0.12  # relative radial bumpiness of the surface
    end_margin_m: float = 0.08
    max_protrusion_fraction: float = 0.5  # of the local lumen radius
    tint: tuple[float, float, float] = (1.0, 0.82, 0.8)  # albedo factor (redder than the wall)


@dataclass(frozen=True)
class SurfaceMesh:
    """A renderable surface: vertices, normals (V, 3) float32, uv (V, 2) float32,
    faces (F, 3) int32."""

    vertices: np.ndarray
    normals: np.ndarray
    uv: np.ndarray
    faces: np.ndarray


@dataclass(frozen=True)
class Polyp:
    """One polyp: kind, base point on the wall and inward wall normal (metres, world frame),
    arc length of its base along the centerline, protrusion above the wall (m), mesh."""

    kind: str
    base: np.ndarray
    normal: np.ndarray
    s: float
    protrusion_m: float
    mesh: SurfaceMesh


def plane_frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (3,) spanning the plane normal to the unit vector `axis`."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def _ellipsoid(centre: np.ndarray, axis: np.ndarray, r: float, c: float, lobes: np.ndarray,
               n_lat: int = 24, n_lon: int = 32) -> SurfaceMesh:
    """A lobulated ellipsoid (equatorial radius r, polar semi-axis c along `axis`)."""
    e1, e2 = plane_frame(axis)
    lat = np.linspace(0.0, math.pi, n_lat + 1)
    lon = np.linspace(0.0, 2.0 * math.pi, n_lon + 1)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    # Low-frequency lobulation: a few random spherical-harmonic-like terms.
    bump = 1.0 + sum(a * np.sin(k * lo + p) * np.sin(la) ** 2 for a, k, p in lobes)
    x = r * np.sin(la) * np.cos(lo) * bump
    y = r * np.sin(la) * np.sin(lo) * bump
    z = c * np.cos(la) * bump
    pts = centre + x[..., None] * e1 + y[..., None] * e2 + z[..., None] * axis
    # Normals from the parametric derivatives (outward).
    d_la = np.gradient(pts, axis=0)
    d_lo = np.gradient(pts, axis=1)
    nrm = np.cross(d_la, d_lo)
    norm = np.linalg.norm(nrm, axis=-1, keepdims=True)
    radial = pts - centre
    nrm = np.where(norm > 1e-12, nrm / np.maximum(norm, 1e-12), radial / np.linalg.norm(radial, axis=-1,
                                                                                            keepdims=True))
    nrm *= np.sign(np.sum(nrm * radial, axis=-1, keepdims=True) + 1e-30)
    uv = np.stack([lo / (2.0 * math.pi), la / math.pi], axis=-1) * 0.05
    return _grid_mesh(pts, nrm, uv)


def _cylinder(p0: np.ndarray, p1: np.ndarray, r0: float, r1: float, n_len: int = 8, n_around: int = 20
              ) -> SurfaceMesh:
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    e1, e2 = plane_frame(axis)
    t = np.linspace(0.0, 1.0, n_len + 1)
    ang = np.linspace(0.0, 2.0 * math.pi, n_around + 1)
    tt, aa = np.meshgrid(t, ang, indexing="ij")
    rad = (r0 + (r1 - r0) * tt)[..., None]
    ring = np.cos(aa)[..., None] * e1 + np.sin(aa)[..., None] * e2
    pts = p0 + tt[..., None] * (p1 - p0) + rad * ring
    uv = np.stack([aa / (2.0 * math.pi), tt], axis=-1) * 0.05
    return _grid_mesh(pts, ring, uv)


def _grid_mesh(pts: np.ndarray, nrm: np.ndarray, uv: np.ndarray) -> SurfaceMesh:
    n_i, n_j = pts.shape[:2]
    idx = np.arange(n_i * n_j).reshape(n_i, n_j)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return SurfaceMesh(pts.reshape(-1, 3).astype(np.float32), nrm.reshape(-1, 3).astype(np.float32),
                       uv.reshape(-1, 2).astype(np.float32), faces.astype(np.int32))


def merge_surfaces(parts: list[SurfaceMesh]) -> SurfaceMesh:
    """One surface from several (indices offset)."""
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
    return SurfaceMesh(
        np.concatenate([p.vertices for p in parts]), np.concatenate([p.normals for p in parts]),
        np.concatenate([p.uv for p in parts]),
        np.concatenate([p.faces + o for p, o in zip(parts, offsets, strict=True)]).astype(np.int32),
    )


def sample_polyps(mesh: OrganMesh, radius: np.ndarray, params: PolypParams,
                  rng: np.random.Generator) -> list[Polyp]:
    """Place `params.count` polyps on the wall of a tube mesh built by `tube_mesh` from
    per-ring radii `radius` (N, M). Protrusion is capped at `max_protrusion_fraction` of
    the local lumen radius so the capsule can pass."""
    line = mesh.centerline
    n_rings, n_around = radius.shape
    rings = np.nonzero((line.s > params.end_margin_m) & (line.s < line.s[-1] - params.end_margin_m))[0]
    if params.count and len(rings) == 0:
        raise ConfigError(f"'polyps.end_margin_m' {params.end_margin_m:g} m leaves no room for polyps: the organ's "
                          f"centerline is {float(line.s[-1]):.3f} m long")
    polyps = []
    for _ in range(params.count):
        i = int(rng.choice(rings))
        j = int(rng.integers(n_around))
        vid = i * (n_around + 1) + j
        base = mesh.vertices[vid].astype(float)
        normal = mesh.normals[vid].astype(float)
        normal /= np.linalg.norm(normal)
        local_r = float(radius[i].min())
        cap = params.max_protrusion_fraction * local_r
        kind = "pedunculated" if rng.random() < params.pedunculated_fraction else "sessile"
        diameter = rng.uniform(*params.diameter_mm) * 1e-3
        lobes = np.stack([rng.uniform(0, params.lobulation, 3), rng.integers(2, 6, 3),
                          rng.uniform(0, 2 * math.pi, 3)], axis=1)
        if kind == "sessile":
            r = 0.5 * diameter
            h = min(rng.uniform(*params.height_ratio) * diameter, cap)
            sink = 0.4 * r
            c = h + sink
            centre = base + normal * (h - c)
            part = _ellipsoid(centre, normal, r, c, lobes)
            protrusion = h * (1.0 + params.lobulation)
        else:
            tilt = math.radians(rng.uniform(0, params.max_tilt_deg))
            e1, e2 = plane_frame(normal)
            phi = rng.uniform(0, 2 * math.pi)
            axis = math.cos(tilt) * normal + math.sin(tilt) * (math.cos(phi) * e1 + math.sin(phi) * e2)
            r_head = 0.5 * diameter
            stalk = rng.uniform(*params.stalk_length_mm) * 1e-3
            total = stalk + 2 * r_head
            if total > cap:  # shrink the whole polyp to fit the lumen
                scale = cap / total
                r_head, stalk = r_head * scale, stalk * scale
            r_stalk = min(0.5 * rng.uniform(*params.stalk_diameter_mm) * 1e-3, 0.6 * r_head)
            top = base + axis * (stalk + 0.3 * r_head)
            parts = [
                _cylinder(base - normal * 0.003, top, r_stalk * 1.4, r_stalk),
                _ellipsoid(top + axis * 0.7 * r_head, axis, r_head, 0.9 * r_head, lobes),
            ]
            part = merge_surfaces(parts)
            protrusion = (stalk + 2 * r_head) * (1.0 + params.lobulation)
        polyps.append(Polyp(kind, base, normal, float(line.s[i]), float(protrusion), part))
    return polyps


def clear_radius_with_polyps(s: np.ndarray, clear_radius: np.ndarray, radius_min: np.ndarray,
                             polyps: list[Polyp], window_m: float = 0.03) -> np.ndarray:
    """The free radius around the centerline (N,) reduced near each polyp to the lumen
    radius there minus the polyp's protrusion (within `window_m` along the centerline)."""
    out = clear_radius.copy()
    for p in polyps:
        near = np.abs(s - p.s) < window_m
        out[near] = np.minimum(out[near], np.maximum(radius_min[near] - p.protrusion_m, 0.0))
    return out
