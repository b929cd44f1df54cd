"""Lossless occlusion culling of organ chunks through the lumen's cross-sections (portals).

Looking along a bending lumen, about half of the chunks inside the view frustum are hidden
behind nearer walls (measured on the default colon with 4 cm chunks: 13.8 chunks in the
frustum per frame, 6.4 of them with any visible pixel), yet each costs vertex processing, triangle setup and
depth tests of its many tiny far triangles.

The organ is a tube swept along its centerline and split into chunks at rings; the ring
shared by chunks k and k + 1 spans a planar, star-shaped polygon, the portal between them.
The tube's interior minus a portal falls apart into the two sides, so every line of sight
from a camera inside the lumen to a wall point of chunk j crosses the portal on the
camera's side of chunk j before it reaches the wall. After the chunks around the camera
are drawn, each farther chunk's portal is drawn depth-tested, without colour or depth
writes, inside an occlusion query; a chunk is drawn only if some portal fragment passed:
if none did, every ray into the chunk is blocked by nearer geometry. Chunks within one
chunk of the camera's are always drawn. The camera's chunk is that of the nearest ring;
where rings of distant chunks are about as near (loops side by side) nothing is culled.
The argument needs the camera inside the lumen, as every synth trajectory is.

Measured alternatives that did not pay on llvmpipe (single-thread GL time of the default
colon, interleaved runs): each chunk's convex hull as the query proxy, with conditional
rendering (one rasterizer flush per chunk) +15%, with one batched wait +13%; the hulls
cover much of the screen. Portals cover only the lumen's opening: -5% on their own.

The maths (portal polygons, which portal guards which chunk) are pure functions;
`OcclusionQueries` is the GL part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

QUERY_VERTEX_SHADER = """#version 330 core
layout(location = 0) in vec3 position;
uniform mat4 VP;
void main() { gl_Position = VP * vec4(position, 1.0); }
"""
QUERY_FRAGMENT_SHADER = """#version 330 core
void main() {}
"""


@dataclass(frozen=True)
class Portal:
    """A triangle fan over a ring: vertices (M + 1, 3) float32 (the ring's centerline point
    first), triangles (M, 3) uint32."""

    vertices: np.ndarray
    faces: np.ndarray


def tube_portals(vertices: np.ndarray, ring: np.ndarray, centre_points: np.ndarray,
                 faces: np.ndarray, chunks: list[np.ndarray]) -> tuple[list[Portal], np.ndarray]:
    """Portals between consecutive chunks of a tube mesh and the chunk of each ring.

    vertices (V, 3), ring (V,) ring index per vertex (-1: cap centre), centre_points (N, 3)
    the centerline point of each ring, faces (F, 3), chunks: face indices per chunk, in
    order along the tube. Returns portal k between chunks k and k + 1 (K - 1 portals; the
    ring shared by both: the last ring of chunk k) and ring_chunk (N,) int (a shared ring
    counts for the later chunk).
    """
    n_rings = len(centre_points)
    ring_chunk = np.zeros(n_rings, dtype=np.int64)
    last_rings = []
    for k, f in enumerate(chunks):
        rings = ring[faces[f]]
        rings = rings[rings >= 0]
        ring_chunk[rings.min():rings.max() + 1] = k
        last_rings.append(int(rings.max()))
    portals = []
    for k in range(len(chunks) - 1):
        r = last_rings[k]
        ids = np.nonzero(ring == r)[0]  # in order around the ring (the seam vertex repeats the first)
        pts = np.concatenate([centre_points[r][None], vertices[ids]]).astype(np.float32)
        m = len(ids)
        fan = np.stack([np.zeros(m, np.uint32), np.arange(1, m + 1, dtype=np.uint32),
                        np.r_[np.arange(2, m + 1), 1].astype(np.uint32)], axis=1)
        portals.append(Portal(pts, fan))
    return portals, ring_chunk


def ring_radii(vertices: np.ndarray, ring: np.ndarray, centre_points: np.ndarray) -> np.ndarray:
    """(N,) largest distance of each ring's vertices from its centerline point (metres)."""
    out = np.zeros(len(centre_points))
    valid = ring >= 0
    d = np.linalg.norm(vertices[valid] - centre_points[ring[valid]], axis=1)
    np.maximum.at(out, ring[valid], d)
    return out


def camera_chunk(point: np.ndarray, centre_points: np.ndarray, radii: np.ndarray, ring_chunk: np.ndarray,
                 ring_spacing_m: float) -> int | None:
    """The chunk the camera at `point` (3,) is in, or None where that is ambiguous.

    The chunk of the nearest ring centre, unless some ring of a chunk more than one chunk
    away also has the camera within its radius (plus one ring spacing), as where two loops
    of a meandering tube lie side by side: then nothing is culled.
    """
    d = np.linalg.norm(centre_points - np.asarray(point, dtype=np.float64), axis=1)
    c = int(ring_chunk[int(np.argmin(d))])
    near = ring_chunk[d < radii + ring_spacing_m]
    if near.size and np.abs(near - c).max() > 1:
        return None
    return c


def guarding_portals(n_chunks: int, camera_chunk: int | None) -> dict[int, int]:
    """For each chunk at least two chunks from `camera_chunk`, the portal on the camera's side
    of it: chunk j > c + 1 -> portal j - 1 (between j - 1 and j); j < c - 1 -> portal j.
    None (the camera's chunk is ambiguous): no chunk is guarded, all are drawn."""
    guard: dict[int, int] = {}
    if camera_chunk is None:
        return guard
    for j in range(n_chunks):
        if j > camera_chunk + 1:
            guard[j] = j - 1
        elif j < camera_chunk - 1:
            guard[j] = j
    return guard


class OcclusionQueries:
    """GL resources of the portals: one query program, a vertex array and an occlusion
    query object per portal. Create with a current GL context."""

    def __init__(self, portals: list[Portal]) -> None:
        from OpenGL import GL
        from OpenGL.GL import shaders

        self._gl = GL
        self.program = shaders.compileProgram(
            shaders.compileShader(QUERY_VERTEX_SHADER, GL.GL_VERTEX_SHADER),
            shaders.compileShader(QUERY_FRAGMENT_SHADER, GL.GL_FRAGMENT_SHADER),
            validate=False,
        )
        self._vp_location = GL.glGetUniformLocation(self.program, "VP")
        self._vaos, self._buffers, self._counts = [], [], []
        for portal in portals:
            vao = GL.glGenVertexArrays(1)
            vbo, ebo = GL.glGenBuffers(2)
            GL.glBindVertexArray(vao)
            GL.glBindBuffer(GL.GL_ARRAY_BUFFER, vbo)
            GL.glBufferData(GL.GL_ARRAY_BUFFER, portal.vertices.nbytes, np.ascontiguousarray(portal.vertices),
                            GL.GL_STATIC_DRAW)
            GL.glEnableVertexAttribArray(0)
            GL.glVertexAttribPointer(0, 3, GL.GL_FLOAT, GL.GL_FALSE, 0, None)
            GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, ebo)
            GL.glBufferData(GL.GL_ELEMENT_ARRAY_BUFFER, portal.faces.nbytes, np.ascontiguousarray(portal.faces),
                            GL.GL_STATIC_DRAW)
            GL.glBindVertexArray(0)
            self._vaos.append(vao)
            self._buffers += [vbo, ebo]
            self._counts.append(int(portal.faces.size))
        queries = GL.glGenQueries(len(portals))
        self._queries = [int(q) for q in np.atleast_1d(queries)]
        self.issued: list[int] = []  # portals queried since `reset`

    def reset(self) -> None:
        self.issued = []

    def query(self, k: int, view_projection: np.ndarray) -> None:
        """Draw portal `k` depth-tested without writes inside its occlusion query. Leaves no
        program or vertex array bound."""
        GL = self._gl
        GL.glUseProgram(self.program)
        GL.glUniformMatrix4fv(self._vp_location, 1, GL.GL_TRUE, np.ascontiguousarray(view_projection, np.float32))
        GL.glColorMask(GL.GL_FALSE, GL.GL_FALSE, GL.GL_FALSE, GL.GL_FALSE)
        GL.glDepthMask(GL.GL_FALSE)
        GL.glDisable(GL.GL_CULL_FACE)  # the camera may look at either side
        GL.glBindVertexArray(self._vaos[k])
        GL.glBeginQuery(GL.GL_ANY_SAMPLES_PASSED, self._queries[k])
        GL.glDrawElements(GL.GL_TRIANGLES, self._counts[k], GL.GL_UNSIGNED_INT, None)
        GL.glEndQuery(GL.GL_ANY_SAMPLES_PASSED)
        GL.glBindVertexArray(0)
        GL.glColorMask(GL.GL_TRUE, GL.GL_TRUE, GL.GL_TRUE, GL.GL_TRUE)
        GL.glDepthMask(GL.GL_TRUE)
        self.issued.append(k)

    def culled(self) -> list[int]:
        """Portals queried since `reset` with no fragment passed (waits for the results)."""
        GL = self._gl
        return [k for k in self.issued if not GL.glGetQueryObjectuiv(self._queries[k], GL.GL_QUERY_RESULT)]

    def delete(self) -> None:
        GL = self._gl
        GL.glDeleteQueries(len(self._queries), self._queries)
        GL.glDeleteBuffers(len(self._buffers), self._buffers)
        GL.glDeleteVertexArrays(len(self._vaos), self._vaos)
        GL.glDeleteProgram(self.program)
