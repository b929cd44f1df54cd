"""Tube meshes around a centerline, with UVs, inward normals, tangents and closed ends."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from synth.geometry.centerline import Centerline


@dataclass(frozen=True)
class OrganMesh:
    """A renderable organ surface. Normals point into the lumen (toward the camera).

    vertices, normals: (V, 3) float32 metres / unit; tangents: (V, 4) float32 (xyz along
    the texture's u axis, w = handedness of the bitangent along v); uv: (V, 2) float32;
    faces: (F, 3) int32, counter-clockwise seen from inside; ring: (V,) int32 index of the
    cross-section each vertex belongs to (-1 for cap centres).
    """

    vertices: np.ndarray
    normals: np.ndarray
    tangents: np.ndarray
    uv: np.ndarray
    faces: np.ndarray
    ring: np.ndarray
    centerline: Centerline

    def to_trimesh(self) -> trimesh.Trimesh:
        """The surface as a trimesh (UVs kept as texture visuals) for export or analysis."""
        visual = trimesh.visual.TextureVisuals(uv=self.uv)
        return trimesh.Trimesh(
            vertices=self.vertices,
            faces=self.faces,
            vertex_normals=self.normals,
            visual=visual,
            process=False,
        )


def tube_mesh(centerline: Centerline, radius: np.ndarray, texture_tile_m: float) -> OrganMesh:
    """Build a closed tube from per-ring, per-angle wall radii.

    radius: (N, M) metres, N = len(centerline.s) rings, M angles theta_j = 2 pi j / M
    measured from the centerline normal toward the binormal. The first and last rings
    are closed by fans to a centre vertex. u = s / texture_tile_m, v = theta / (2 pi).
    """
    n_rings, n_around = radius.shape
    if n_rings != len(centerline.s):
        raise ValueError("radius must have one row per centerline sample")
    theta = 2.0 * np.pi * np.arange(n_around) / n_around
    ring_dirs = (
        np.cos(theta)[None, :, None] * centerline.normal[:, None, :]
        + np.sin(theta)[None, :, None] * centerline.binormal[:, None, :]
    )
    grid = centerline.points[:, None, :] + radius[..., None] * ring_dirs  # (N, M, 3)

    d_theta = np.roll(grid, -1, axis=1) - np.roll(grid, 1, axis=1)
    d_s = np.gradient(grid, axis=0)
    normals = np.cross(d_theta, d_s)
    inward = -ring_dirs
    flip = np.sum(normals * inward, axis=-1, keepdims=True) < 0
    normals = np.where(flip, -normals, normals)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    tang = d_s - np.sum(d_s * normals, axis=-1, keepdims=True) * normals
    tang /= np.linalg.norm(tang, axis=-1, keepdims=True)
    handed = np.sign(np.sum(np.cross(normals, tang) * d_theta, axis=-1, keepdims=True))
    handed[handed == 0] = 1.0

    # Duplicate the theta = 0 column as theta = 2 pi so the texture seam gets v = 1.
    def seam(a: np.ndarray) -> np.ndarray:
        return np.concatenate([a, a[:, :1]], axis=1)

    grid_s, normals_s = seam(grid), seam(normals)
    tang_s = seam(np.concatenate([tang, handed], axis=-1))
    u = np.repeat((centerline.s / texture_tile_m)[:, None], n_around + 1, axis=1)
    v = np.repeat((np.arange(n_around + 1) / n_around)[None, :], n_rings, axis=0)
    width = n_around + 1
    idx = np.arange(n_rings * width).reshape(n_rings, width)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])

    verts = grid_s.reshape(-1, 3)
    norms = normals_s.reshape(-1, 3)
    tans = tang_s.reshape(-1, 4)
    uvs = np.stack([u.ravel(), v.ravel()], axis=1)
    rings = np.repeat(np.arange(n_rings), width)

    # Closing fans at both ends (the cecum is a blind pouch; the far end is closed too).
    cap_faces = []
    extra_v, extra_n, extra_t, extra_uv = [], [], [], []
    for end, sign in ((0, 1.0), (n_rings - 1, -1.0)):
        centre = len(verts) + len(extra_v)
        extra_v.append(centerline.points[end])
        extra_n.append(sign * centerline.tangent[end])
        extra_t.append(np.concatenate([centerline.normal[end], [1.0]]))
        extra_uv.append([centerline.s[end] / texture_tile_m, 0.5])
        ring_idx = idx[end]
        fan = np.stack([np.full(n_around, centre), ring_idx[:-1], ring_idx[1:]], axis=1)
        cap_faces.append(fan)
    verts = np.concatenate([verts, np.array(extra_v)])
    norms = np.concatenate([norms, np.array(extra_n)])
    tans = np.concatenate([tans, np.array(extra_t)])
    uvs = np.concatenate([uvs, np.array(extra_uv)])
    rings = np.concatenate([rings, [-1, -1]])
    faces = np.concatenate([faces, *cap_faces])
    faces = _orient_faces(faces, verts, norms)
    return OrganMesh(
        vertices=verts.astype(np.float32),
        normals=norms.astype(np.float32),
        tangents=tans.astype(np.float32),
        uv=uvs.astype(np.float32),
        faces=faces.astype(np.int32),
        ring=rings.astype(np.int32),
        centerline=centerline,
    )


def _orient_faces(faces: np.ndarray, verts: np.ndarray, norms: np.ndarray) -> np.ndarray:
    """Flip each face so its winding normal agrees with its vertices' (inward) normals."""
    p0, p1, p2 = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    face_n = np.cross(p1 - p0, p2 - p0)
    vert_n = norms[faces].sum(axis=1)
    flip = np.sum(face_n * vert_n, axis=-1) < 0
    faces = faces.copy()
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return faces
