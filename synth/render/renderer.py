"""The endoscope renderer: pyrender scene, LED lights on the capsule, custom shader.

`PyrenderEndoscopeRenderer` implements `synth.render.interface.Renderer` with pyrender's
off-screen renderer adapted in synth.render.gl_passes and our endoscope shader (installed
through pyrender's shader-program cache in place of its generic PBR shader).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from synth.artefacts.bubbles import BubbleSurface
from synth.deform.peristalsis import MAX_WAVES, Waves, octahedral_encode, wall_coordinates
from synth.geometry.culling import frustum_planes, spheres_in_frustum
from synth.geometry.decimate import coarse_surface
from synth.geometry.render_plan import PinholeView, unused_rectangles
from synth.geometry.transforms import cv_pose_to_gl
from synth.organs.polyps import SurfaceMesh
from synth.organs.tube import OrganMesh
from synth.profiling import StageTimer
from synth.render.chunks import BACKDROP_TILE_M, chunk_faces, tile_faces
from synth.render.gl_passes import offscreen_renderer, shader_cache
from synth.render.gl_platform import open_context
from synth.render.interface import RENDER_LAYERS, Renderer
from synth.render.lighting import LightingParams, led_positions, lobe_expression
from synth.render.occlusion import OcclusionQueries, camera_chunk, guarding_portals, ring_radii, tube_portals
from synth.texture.mucosa import MucosaTexture

POLYP_LABEL_ALPHA = 32 / 255  # the surface labels in the colour buffer's alpha (gl_passes decodes them)
BUBBLE_LABEL_ALPHA = 64 / 255
RESIDUE_LABEL_ALPHA = 96 / 255
MUCUS_LABEL_ALPHA = 128 / 255
BUBBLE_TILE_M = 0.04  # the artefacts' geometry is drawn in 4 cm tiles, culled by the frustum like the organ chunks
__all__ = ["LightingParams", "PyrenderEndoscopeRenderer", "Renderer", "led_positions"]


def _wall_attributes(vertices: np.ndarray, centerline) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex peristalsis attributes: (V, 4) float32 (outward radial unit vector, arc
    length m) and (V, 2) float32 (the centerline's direction, octahedral)."""
    s, radial, tangent = wall_coordinates(vertices, centerline)
    return (np.concatenate([radial, s[:, None]], axis=1).astype(np.float32),
            octahedral_encode(tangent).astype(np.float32))


class PyrenderEndoscopeRenderer:
    """pyrender implementation of `Renderer` for one organ mesh and texture, and optional
    extra surfaces (polyps, label 1 in the label image).

    The organ is split into chunks along its length; each view of each frame draws only the
    chunks whose bounding spheres meet its frustum and, with `occlusion_culling`, whose
    portal is not hidden behind the chunks around the camera (synth.render.occlusion; the
    camera must be inside the lumen, as on every synth trajectory).
    `used_pixels` (one (h, w) bool mask per view, see render_plan.view_sample_masks) marks
    the render pixels the output reads; the others are never shaded. All of this is
    lossless: no output pixel changes. The LEDs ride on the capsule, so the views of a
    cube-map plan all see the same lighting. `chunk_stats` counts views, chunks in the
    frustum, portals queried and chunks culled.
    """

    def __init__(
        self,
        mesh: OrganMesh,
        texture: MucosaTexture,
        views: Sequence[PinholeView],
        lighting: LightingParams,
        n_leds: int,
        platform: str = "egl",
        znear: float = 0.0005,
        zfar: float = 2.0,
        chunk_length_m: float = 0.04,
        timer: StageTimer | None = None,
        extra_surfaces: Sequence[SurfaceMesh] = (),
        extra_tint: tuple[float, float, float] = (1.0, 1.0, 1.0),
        used_pixels: Sequence[np.ndarray] | None = None,
        occlusion_culling: bool = True,
        probe_views: Sequence[PinholeView] = (),
        backdrops: Sequence[tuple[SurfaceMesh, MucosaTexture]] = (),
        waves: Waves | None = None,
        sparkle_defines: dict[str, str] | None = None,
        bubbles: BubbleSurface | None = None,
        residue: Sequence[tuple[SurfaceMesh, tuple[float, float, float]]] = (),
        residue_roughness: float = 0.8,
        mucus: tuple[SurfaceMesh, tuple[float, float, float], float] | None = None,
        probe_cell_m: float = 0.0,
    ) -> None:
        self.views = tuple(views)
        self.probe_views = tuple(probe_views)
        if used_pixels is not None and [u.shape for u in used_pixels] != [(v.pinhole.height, v.pinhole.width)
                                                                           for v in self.views]:
            raise ValueError("used_pixels must hold one (height, width) mask per view")
        self.timer = timer if timer is not None else StageTimer()
        all_views = self.views + self.probe_views
        max_w = max(v.pinhole.width for v in all_views)
        max_h = max(v.pinhole.height for v in all_views)
        self._device_chains: list = []
        self._offscreen = open_context(platform, lambda: offscreen_renderer(max_w, max_h, n_leds))
        import pyrender

        sampler = pyrender.Sampler(
            magFilter=pyrender.constants.GLTF.LINEAR,
            minFilter=pyrender.constants.GLTF.LINEAR_MIPMAP_LINEAR,
            wrapS=pyrender.constants.GLTF.REPEAT,
            wrapT=pyrender.constants.GLTF.REPEAT,
        )
        albedo = pyrender.Texture(source=texture.rgba, source_channels="RGBA", sampler=sampler)
        # metallicFactor 1 marks the tissue, which carries the wet film's sparkle (the shader's
        # WET_SPARKLE block; no metal is shaded), 0 the backdrops
        material = pyrender.MetallicRoughnessMaterial(
            baseColorTexture=albedo, metallicFactor=1.0, roughnessFactor=texture.roughness,
            baseColorFactor=[1.0, 1.0, 1.0, 1.0],
        )
        light_cfg = lighting
        self.scene = pyrender.Scene(bg_color=[0.0, 0.0, 0.0, 0.0], ambient_light=[light_cfg.ambient] * 3)
        organ_chunks = chunk_faces(mesh, chunk_length_m)
        n_organ_chunks = len(organ_chunks)
        # peristalsis: each wall vertex's outward radial unit vector and arc length (as the
        # tangent attribute) and the centerline's direction there (octahedral, as texcoord_1);
        # the vertex shader moves it by the active waves (synth.deform.peristalsis)
        self._waves = waves
        self._length = float(mesh.centerline.length)
        wall = _wall_attributes(mesh.vertices, mesh.centerline) if waves is not None else None
        parts = [(mesh.vertices, mesh.normals, mesh.uv, mesh.faces[f], material, wall) for f in organ_chunks]
        if extra_surfaces:
            label_material = pyrender.MetallicRoughnessMaterial(
                baseColorTexture=albedo, metallicFactor=1.0, roughnessFactor=texture.roughness,
                baseColorFactor=[*extra_tint, 1.0], emissiveFactor=[POLYP_LABEL_ALPHA, 0.0, 0.0], doubleSided=True,
            )
            parts += [(s.vertices, s.normals, s.uv, s.faces, label_material,
                       _wall_attributes(s.vertices, mesh.centerline) if waves is not None else None)
                      for s in extra_surfaces]
        n_before_bubbles = len(parts)
        bubble_colors = None
        if bubbles is not None:  # clear films over the wall's texture: the BUBBLES shader block (emissive g)
            bubble_colors = np.concatenate([bubbles.wall_normals, np.ones((len(bubbles.wall_normals), 1))],
                                           axis=1).astype(np.float32)
            bubbles = bubbles.mesh
            bubble_material = pyrender.MetallicRoughnessMaterial(
                baseColorTexture=albedo, metallicFactor=0.0, roughnessFactor=texture.roughness,
                baseColorFactor=[1.0, 1.0, 1.0, 1.0], emissiveFactor=[BUBBLE_LABEL_ALPHA, 1.0, 0.0])
            bubble_wall = _wall_attributes(bubbles.vertices, mesh.centerline) if waves is not None else None
            parts += [(bubbles.vertices, bubbles.normals, bubbles.uv, f, bubble_material, bubble_wall)
                      for f in tile_faces(bubbles.vertices, bubbles.faces, BUBBLE_TILE_M)]
        bubble_parts = set(range(n_before_bubbles, len(parts)))
        # residue flakes (rough, dry) and mucus strands (glossy): untextured, the ordinary lighting
        plain = [(surface, rgb, residue_roughness, RESIDUE_LABEL_ALPHA) for surface, rgb in residue]
        plain += [(mucus[0], mucus[1], mucus[2], MUCUS_LABEL_ALPHA)] if mucus is not None else []
        for surface, rgb, roughness, label in plain:
            plain_material = pyrender.MetallicRoughnessMaterial(
                metallicFactor=0.0, roughnessFactor=roughness, baseColorFactor=[*rgb, 1.0],
                emissiveFactor=[label, 0.0, 0.0], doubleSided=True)
            plain_wall = _wall_attributes(surface.vertices, mesh.centerline) if waves is not None else None
            parts += [(surface.vertices, surface.normals, surface.uv, f, plain_material, plain_wall)
                      for f in tile_faces(surface.vertices, surface.faces, BUBBLE_TILE_M)]
        # the artefacts drawn as geometry: hidden from the light control's probes (clean twin)
        self._artefact_chunks = list(range(n_before_bubbles, len(parts)))
        backdrop_start = len(parts)
        backdrop_materials = []
        for surface, tex in backdrops:  # e.g. the ex-vivo foam scaffold: own texture, label 0
            # the shader scales every relief by the organ texture's height scale
            relief = np.clip(tex.height.astype(np.float64) * (tex.height_scale_m / texture.height_scale_m), 0, 255)
            rgba = np.concatenate([tex.albedo, relief.round().astype(np.uint8)[..., None]], axis=-1)
            mat = pyrender.MetallicRoughnessMaterial(
                baseColorTexture=pyrender.Texture(source=rgba, source_channels="RGBA", sampler=sampler),
                metallicFactor=0.0, roughnessFactor=tex.roughness, baseColorFactor=[1.0, 1.0, 1.0, 1.0],
                doubleSided=True)
            backdrop_materials.append(mat)
            parts += [(surface.vertices, surface.normals, surface.uv, f, mat, None)
                      for f in tile_faces(surface.vertices, surface.faces, BACKDROP_TILE_M)]
        # the probe views draw a decimated organ and backdrop (synth.geometry.decimate) in their place
        self._full_only: list[int] = []
        self._probe_only: list[int] = []
        lod_chunk: dict[int, int] = {}  # part index of a decimated organ chunk -> its organ chunk
        if self.probe_views and probe_cell_m > 0:
            self._full_only = list(range(n_organ_chunks)) + list(range(backdrop_start, len(parts)))
            lod_start = len(parts)
            v, n, uv, f, source = coarse_surface(mesh.vertices, mesh.normals, mesh.uv, mesh.faces, probe_cell_m)
            lod_wall = _wall_attributes(v, mesh.centerline) if waves is not None else None
            chunk_of_face = np.empty(len(mesh.faces), np.int64)
            for k, faces_k in enumerate(organ_chunks):
                chunk_of_face[faces_k] = k
            which = chunk_of_face[source]  # each coarse face in its source face's chunk: the portals still apply
            for k in range(n_organ_chunks):
                if np.any(which == k):
                    lod_chunk[len(parts)] = k
                    parts.append((v, n, uv, f[which == k], material, lod_wall))
            for (surface, _), mat in zip(backdrops, backdrop_materials, strict=True):
                v, n, uv, f, _ = coarse_surface(surface.vertices, surface.normals, surface.uv, surface.faces,
                                                probe_cell_m)
                parts += [(v, n, uv, ff, mat, None) for ff in tile_faces(v, f, BACKDROP_TILE_M)]
            self._probe_only = list(range(lod_start, len(parts)))
        # part index -> the organ chunk whose portal guards it (organ chunks are their own)
        self._organ_chunk_of_part = {**{k: k for k in range(n_organ_chunks)}, **lod_chunk}
        self._chunks, centres, radii = [], [], []
        for k, (verts, norms, uvs, faces, mat, wall_attr) in enumerate(parts):
            used, local_faces = np.unique(faces, return_inverse=True)
            # a bubble's vertices carry the wall's normal under it (the BUBBLES block shades the wall
            # seen through it with that normal) as colour_0
            colors = {"color_0": bubble_colors[used]} if k in bubble_parts else {}
            primitive = pyrender.Primitive(
                positions=verts[used], normals=norms[used], texcoord_0=uvs[used],
                indices=local_faces.reshape(-1, 3).astype(np.int32), material=mat,
                **({} if wall_attr is None else {"tangents": wall_attr[0][used], "texcoord_1": wall_attr[1][used]}),
                **colors,
            )
            chunk = pyrender.Mesh([primitive], name=f"chunk{k:04d}")
            self._chunks.append(self.scene.add(chunk, name=chunk.name))
            pts = verts[used].astype(np.float64)
            centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
            centres.append(centre)
            radii.append(np.linalg.norm(pts - centre, axis=1).max()
                         + (float(waves.amplitude.max(initial=0.0)) if waves is not None else 0.0))
        self._chunk_centres, self._chunk_radii = np.array(centres), np.array(radii)
        self._znear, self._zfar = znear, zfar
        self._planes, self._camera_nodes = [], []
        for view in all_views:
            pin = view.pinhole
            self._planes.append(frustum_planes(pin.width, pin.height, pin.f, pin.cx, pin.cy))
            # pyrender's pixel grid has pixel centres at +0.5; ours (OpenCV) at integers.
            camera = pyrender.IntrinsicsCamera(fx=pin.f, fy=pin.f, cx=pin.cx + 0.5, cy=pin.cy + 0.5,
                                               znear=znear, zfar=zfar)
            self._camera_nodes.append(self.scene.add(camera, pose=np.eye(4), name=f"view_{view.name}"))
        self._capsule_node = pyrender.Node(name="capsule", matrix=np.eye(4))
        self.scene.add_node(self._capsule_node)
        outer = math.radians(light_cfg.cone_half_angle_deg)
        inner = max(outer - math.radians(light_cfg.cone_softness_deg), 0.0)
        led_nodes = []
        self._led_intensity = light_cfg.intensity / n_leds
        for pos_cv in led_positions(n_leds, light_cfg.ring_radius_m):
            led = pyrender.SpotLight(
                color=list(light_cfg.color), intensity=self._led_intensity,
                innerConeAngle=inner, outerConeAngle=outer,
            )
            local = np.eye(4)
            local[:3, 3] = pos_cv * np.array([1.0, -1.0, -1.0])  # OpenCV -> GL capsule frame
            led_nodes.append(self.scene.add(led, pose=local, parent_node=self._capsule_node))
        defines = {
            "N_LEDS": str(n_leds),
            "LED_LOBE_EXPR": lobe_expression(light_cfg.exponent),
            "LED_REF_DIST": "0.01",
            "EXPOSURE": repr(float(light_cfg.exposure)),
            "BLACK_LEVEL": repr(float(light_cfg.black_level)),
            "SPECULAR": repr(float(texture.specular)),
            "HEIGHT_SCALE": repr(float(texture.height_scale_m)),
            **({"WRAP": repr(float(texture.translucency))} if texture.translucency > 0 else {}),
            "F0": "0.02",
            **({"PERISTALSIS": "1", "MAX_WAVES": str(MAX_WAVES)} if waves is not None else {}),
            **(sparkle_defines or {}),  # synth.texture.sparkle.shader_defines
        }
        gl_renderer = self._offscreen._renderer
        gl_renderer._program_cache = shader_cache(defines)
        gl_renderer.led_nodes = led_nodes
        gl_renderer.waves_now = None
        gl_renderer.timer = self.timer
        self._flags = pyrender.RenderFlags.NONE
        # Unread pixels of each view as GL scissor rectangles (origin bottom left).
        self._mask_rects = [[] for _ in self.views] if used_pixels is None else [
            [(x, v.pinhole.height - y - h, w, h) for x, y, w, h in unused_rectangles(u)]
            for v, u in zip(self.views, used_pixels, strict=True)
        ]
        self._mask_rects += [[] for _ in self.probe_views]
        self._led_nodes = led_nodes
        self.chunk_stats = {"views": 0, "in_frustum": 0, "queried": 0, "culled": 0}
        self._n_organ_chunks = n_organ_chunks
        if occlusion_culling and n_organ_chunks > 3:
            self._centerline = np.asarray(mesh.centerline.points, dtype=np.float64)
            portals, self._ring_chunk = tube_portals(mesh.vertices, mesh.ring, self._centerline,
                                                     mesh.faces, organ_chunks)
            self._ring_radii = ring_radii(mesh.vertices, mesh.ring, self._centerline)
            self._ring_spacing = float(np.median(np.diff(mesh.centerline.s)))
            self._offscreen._platform.make_current()
            gl_renderer.occlusion = OcclusionQueries(portals)
            gl_renderer.chunk_of = {id(p): k for k, node in enumerate(self._chunks[:n_organ_chunks])
                                    for p in node.mesh.primitives}
            gl_renderer.chunk_of.update({id(p): k for j, k in lod_chunk.items()
                                         for p in self._chunks[j].mesh.primitives})

    def visible_chunks(self, pose_c2w: np.ndarray, view: int = 0) -> np.ndarray:
        """Mask of the chunks that may be visible in view `view` (an index into views +
        probe_views) from `pose_c2w`."""
        return spheres_in_frustum(self._chunk_centres, self._chunk_radii,
                                  (self.views + self.probe_views)[view].pose(pose_c2w),
                                  self._planes[view], self._znear, self._zfar)

    def _render_view(self, pose_c2w: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        view = (self.views + self.probe_views)[k]
        with self.timer("scene_update"):
            self.scene.main_camera_node = self._camera_nodes[k]
            self.scene.set_pose(self._camera_nodes[k], cv_pose_to_gl(view.pose(pose_c2w)))
            visible = self.visible_chunks(pose_c2w, k)
            probe = k >= len(self.views)
            if probe:  # the light control meters the scene without its bubbles and fluid (clean twin)
                visible[self._artefact_chunks] = False
                visible[self._full_only] = False
            else:
                visible[self._probe_only] = False
            for node, vis in zip(self._chunks, visible, strict=True):
                node.mesh.is_visible = bool(vis)
            dist = np.linalg.norm(self._chunk_centres - pose_c2w[:3, 3], axis=1)
            order = np.lexsort((np.arange(len(dist)), dist))
            gl_renderer = self._offscreen._renderer
            gl_renderer.draw_order = [self._chunks[j] for j in order if visible[j]]
            gl_renderer.mask_rects = self._mask_rects[k]
            gl_renderer.medium_off = int(probe)
            if gl_renderer.occlusion is not None:
                chunk = camera_chunk(pose_c2w[:3, 3], self._centerline, self._ring_radii, self._ring_chunk,
                                     self._ring_spacing)
                guard = guarding_portals(self._n_organ_chunks, chunk)
                gl_renderer.guard = guard
                chunks = {self._organ_chunk_of_part.get(j, j) for j in np.nonzero(visible)[0].tolist()}
                gl_renderer.portals = sorted({guard[k] for k in chunks if k in guard})
            self._offscreen.viewport_width = view.pinhole.width
            self._offscreen.viewport_height = view.pinhole.height
        readback_before = self.timer.seconds["readback"]
        start = time.perf_counter()
        out = self._offscreen.render(self.scene, flags=self._flags)
        elapsed = time.perf_counter() - start
        self.timer.add("gl_draw", elapsed - (self.timer.seconds["readback"] - readback_before))
        stats = self.chunk_stats
        stats["views"] += 1
        stats["in_frustum"] += int(visible.sum())
        if gl_renderer.occlusion is not None:
            stats["queried"] += len(gl_renderer.occlusion.issued)
            stats["culled"] += len(gl_renderer.occlusion.issued) - len(gl_renderer._passed or ())
        return out

    def render(self, pose_c2w: np.ndarray, light_gain: float = 1.0, probe: bool = False,
               time_s: float = 0.0) -> dict[str, np.ndarray]:
        """The atlas of `views` (or of `probe_views` with probe=True) from `pose_c2w`, with
        the LED drive `light_gain` times the configured intensity (light control), the wall
        as it is at `time_s` (peristalsis), as layers (see RENDER_LAYERS): "rgb" (h, w, 3)
        uint8, "depth" (h, w) float32 z-depth in metres (0 = no surface), "labels" (h, w)
        uint8 (1 = polyp)."""
        if self._waves is not None:
            active = self._waves.active(float(time_s), self._length)[:MAX_WAVES]
            self._offscreen._renderer.waves_now = (self._waves.centres(float(time_s))[active],
                                                   self._waves.amplitude[active], self._waves.sigma)
        intensity = self._led_intensity * float(light_gain)
        for node in self._led_nodes:
            node.light.intensity = intensity
        self.scene.set_pose(self._capsule_node, cv_pose_to_gl(pose_c2w))
        self._offscreen._renderer.frame_id += 1  # lights are re-bound once per frame
        first = len(self.views) if probe else 0
        views = self.probe_views if probe else self.views
        if not views:
            raise ValueError("this renderer has no probe views")
        if len(views) == 1:
            return dict(zip(RENDER_LAYERS, self._render_view(pose_c2w, first), strict=True))
        width = max(v.pinhole.width for v in views)
        height = sum(v.pinhole.height for v in views)
        color = np.zeros((height, width, 3), np.uint8)
        depth = np.zeros((height, width), np.float32)
        labels = np.zeros((height, width), np.uint8)
        for k, view in enumerate(views):
            c, d, lab = self._render_view(pose_c2w, first + k)
            rows = slice(view.row_offset, view.row_offset + view.pinhole.height)
            cols = slice(0, view.pinhole.width)
            color[rows, cols], depth[rows, cols], labels[rows, cols] = c, d, lab
        return dict(zip(RENDER_LAYERS, (color, depth, labels), strict=True))

    def device_chain(self, params, valid: np.ndarray, camera):
        """The lens and sensor effects `params` as GL passes on this renderer's context
        (synth.render.device_chain.GLDeviceChain) for frames of content mask `valid` (H, W);
        closed with the renderer."""
        from synth.render.device_chain import GLDeviceChain

        chain = GLDeviceChain(self._offscreen._platform.make_current, params, valid, camera)
        self._device_chains.append(chain)
        return chain

    def gl_info(self) -> dict[str, str]:
        """The GL context's renderer and version strings (recorded in meta.json)."""
        from OpenGL.GL import GL_RENDERER, GL_VERSION, glGetString

        self._offscreen._platform.make_current()
        return {k: (glGetString(e) or b"").decode() for k, e in (("renderer", GL_RENDERER), ("version", GL_VERSION))}

    def close(self) -> None:
        if self._offscreen is not None:
            for chain in self._device_chains:
                chain.close()
            self._device_chains = []
            if self._offscreen._renderer.occlusion is not None:
                self._offscreen._platform.make_current()
                self._offscreen._renderer.occlusion.delete()
                self._offscreen._renderer.occlusion = None
            self._offscreen.delete()
            self._offscreen = None
