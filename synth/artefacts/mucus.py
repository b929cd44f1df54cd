"""Mucus strands: thin strings of mucus stretched between two points of the wall, arching into the
lumen (across a fold, between folds), real geometry in the depth.

Each strand runs from a wall vertex A to a wall vertex B about `span_m` away (the nearest wall
vertex to A + span x a random direction of A's tangent plane) along
p(t) = A + t (B - A) + n x lift x 4 t (1 - t), t in [0, 1], with n the mean wall normal of A and B
(into the lumen) and lift from `lift_m`: a tube of radius `radius_m` x (0.6 + 0.4 |2t - 1|)
(thinner in the middle, as a stretched string), 24 rings of 8 vertices. Shaded by the endoscope
shader's ordinary lighting as a pale, glossy, untextured surface (`color`, `roughness`; the
organ's translucency wraps its diffuse light). Poisson(`strands_per_cm2` x the wall's area)
strands, from np.random.default_rng([seed, MUCUS_STREAM]), away from the organ's ends; strands
that come nearer the camera path than `clearance_m` are dropped. Their pixels carry the surface
label SURFACE_MUCUS: the Artefacts/ stream's class `mucus`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.artefacts.placement import far_from_path, unit_normals, vertex_areas, wall_candidates
from synth.errors import ConfigError
from synth.organs.polyps import SurfaceMesh, plane_frame
from synth.organs.tube import OrganMesh

MUCUS_STREAM = 7_000_006  # np.random.default_rng([seed, MUCUS_STREAM]) places the strands
RINGS, AROUND = 24, 8  # a strand's tube: rings along it, vertices around each


@dataclass(frozen=True)
class MucusParams:
    """Config section `artefacts.mucus` (metres where the key says so; colour linear RGB)."""

    enabled: bool = False
    strands_per_cm2: float = 0.02
    span_m: tuple[float, float] = (0.004, 0.02)
    radius_m: tuple[float, float] = (0.0002, 0.0008)
    lift_m: tuple[float, float] = (0.001, 0.005)
    color: tuple[float, float, float] = (0.8, 0.62, 0.35)
    roughness: float = 0.2
    clearance_m: float = 0.003
    end_margin_m: float = 0.02

    def __post_init__(self) -> None:
        for key in ("span_m", "radius_m", "lift_m"):
            lo, hi = getattr(self, key)
            if not 0 <= lo <= hi or (key != "lift_m" and lo == 0):
                raise ConfigError(f"'artefacts.mucus.{key}' must be 0 < low <= high, got {getattr(self, key)!r}")


@dataclass(frozen=True)
class Strand:
    """One strand: its centre curve (RINGS, 3) m and radius m."""

    curve: np.ndarray
    radius: float


def sample_strands(mesh: OrganMesh, params: MucusParams, rng: np.random.Generator) -> list[Strand]:
    """The strands of `params` on the wall of `mesh` (normals into the lumen); [] when off."""
    if not params.enabled:
        return []
    from scipy.spatial import cKDTree

    candidates = wall_candidates(mesh, params.end_margin_m)
    if not len(candidates):
        return []
    area = vertex_areas(mesh)[candidates]
    normals = unit_normals(mesh)
    tree = cKDTree(mesh.vertices)
    t = np.linspace(0.0, 1.0, RINGS)[:, None]
    strands = []
    for _ in range(int(rng.poisson(params.strands_per_cm2 * 1e4 * float(area.sum())))):
        a = int(rng.choice(candidates, p=area / area.sum()))
        e1, e2 = plane_frame(normals[a])
        phi = rng.uniform(0, 2 * np.pi)
        span = rng.uniform(*params.span_m)
        _, b = tree.query(mesh.vertices[a] + span * (np.cos(phi) * e1 + np.sin(phi) * e2))
        if b == a:
            continue
        n = normals[a] + normals[b]
        n /= max(np.linalg.norm(n), 1e-12)
        pa, pb = mesh.vertices[a].astype(float), mesh.vertices[int(b)].astype(float)
        curve = pa + t * (pb - pa) + n * rng.uniform(*params.lift_m) * 4.0 * t * (1.0 - t)
        strands.append(Strand(curve, float(np.exp(rng.uniform(*np.log(params.radius_m))))))
    return strands


def strands_clear_of_path(strands: list[Strand], path: np.ndarray, clearance_m: float) -> list[Strand]:
    """The strands whose every curve point is farther than `clearance_m` + radius from `path`."""
    keep = far_from_path(np.array([s.curve for s in strands]), np.array([s.radius for s in strands]), path,
                         clearance_m)
    return [s for s, k in zip(strands, keep, strict=True) if k]


def strand_surface(strands: list[Strand]) -> SurfaceMesh | None:
    """One surface of every strand (closed at the ends by the wall they sink into), or None."""
    if not strands:
        return None
    t = np.linspace(0.0, 1.0, RINGS)
    taper = 0.6 + 0.4 * np.abs(2.0 * t - 1.0)
    angle = np.linspace(0.0, 2 * np.pi, AROUND, endpoint=False)
    verts, norms, faces = [], [], []
    ring = np.arange(AROUND)
    quad = np.concatenate([np.stack([ring, (ring + 1) % AROUND, ring + AROUND], 1),
                           np.stack([(ring + 1) % AROUND, (ring + 1) % AROUND + AROUND, ring + AROUND], 1)])
    for k, strand in enumerate(strands):
        tangent = np.gradient(strand.curve, axis=0)
        tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
        # a frame along the curve: the first ring's, carried by projection (no twist to speak of)
        e1, _ = plane_frame(tangent[0])
        out = np.empty((RINGS, AROUND, 3))
        for i in range(RINGS):
            e1 = e1 - np.dot(e1, tangent[i]) * tangent[i]
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(tangent[i], e1)
            out[i] = np.cos(angle)[:, None] * e1 + np.sin(angle)[:, None] * e2
        verts.append(strand.curve[:, None, :] + strand.radius * taper[:, None, None] * out)
        norms.append(out)
        base = k * RINGS * AROUND
        faces.append(np.concatenate([quad + base + i * AROUND for i in range(RINGS - 1)]))
    v = np.concatenate([x.reshape(-1, 3) for x in verts]).astype(np.float32)
    return SurfaceMesh(v, np.concatenate([x.reshape(-1, 3) for x in norms]).astype(np.float32),
                       np.zeros((len(v), 2), np.float32), np.concatenate(faces).astype(np.int32))
