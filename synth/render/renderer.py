"""The endoscope renderer: pyrender scene, LED lights on the capsule, custom shader.

`Renderer` is the interface the pipeline uses; `PyrenderEndoscopeRenderer` implements it
with pyrender's off-screen renderer and our endoscope shader (installed through pyrender's
shader-program cache in place of its generic PBR shader).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from synth.geometry.camera import PinholeRender
from synth.geometry.transforms import cv_pose_to_gl
from synth.organs.tube import OrganMesh
from synth.render.gl_platform import open_context
from synth.texture.mucosa import MucosaTexture

SHADER_DIR = Path(__file__).with_name("shaders")


@dataclass(frozen=True)
class LightingParams:
    """Capsule LED lighting.

    LEDs sit on a ring of `ring_radius_m` around the lens in the lens plane and point along
    the optical axis. Each emits intensity * cos(theta)^exponent inside a cone of half angle
    `cone_half_angle_deg`, falling off as (ref_distance / d)^2 with ref_distance 1 cm.
    `intensity` is the total over all LEDs, split evenly.
    """

    ring_radius_m: float = 0.0045
    intensity: float = 2.5
    exponent: float = 1.5
    cone_half_angle_deg: float = 80.0
    cone_softness_deg: float = 10.0
    ambient: float = 0.0
    exposure: float = 2.0
    color: tuple[float, float, float] = (1.0, 0.97, 0.92)


def led_positions(n_leds: int, ring_radius_m: float) -> np.ndarray:
    """(n, 3) LED positions in the OpenCV camera frame (z = 0 plane, evenly on a ring)."""
    ang = 2.0 * np.pi * (np.arange(n_leds) + 0.5) / n_leds
    return np.stack([ring_radius_m * np.cos(ang), ring_radius_m * np.sin(ang), np.zeros(n_leds)], 1)


class Renderer(Protocol):
    """Renders undistorted pinhole frames of a fixed scene from camera poses."""

    def render(self, pose_c2w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(4, 4) OpenCV camera-to-world pose -> RGB (H, W, 3) uint8, z-depth (H, W) float32
        metres (0 where no surface)."""
        ...

    def close(self) -> None: ...


def _shader_cache(defines: dict[str, str]):
    """A pyrender ShaderProgramCache that serves the endoscope shader for lit meshes and
    pyrender's own shaders for everything else."""
    from pyrender.shader_program import ShaderProgramCache

    class EndoscopeShaderCache(ShaderProgramCache):
        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
            if (vertex_shader, fragment_shader) == ("mesh.vert", "mesh.frag"):
                # Absolute paths survive pyrender's os.path.join with its shader folder.
                vertex_shader = str(SHADER_DIR / "endoscope.vert")
                fragment_shader = str(SHADER_DIR / "endoscope.frag")
                defines = {**(defines or {}), **extra}
            return super().get_program(vertex_shader, fragment_shader, geometry_shader, defines)

    extra = dict(defines)
    return EndoscopeShaderCache()


def _offscreen_renderer(width: int, height: int, n_spot_lights: int):
    """A pyrender OffscreenRenderer whose GL renderer binds up to `n_spot_lights` spot
    lights (pyrender's default cap is 4, fewer than a capsule's LEDs)."""
    import pyrender
    from pyrender.renderer import Renderer as GLRenderer

    class EndoscopeGLRenderer(GLRenderer):
        def _compute_max_n_lights(self, flags):
            return [1, max(n_spot_lights, 1), 1]

    class EndoscopeOffscreenRenderer(pyrender.OffscreenRenderer):
        def _create(self):
            super()._create()
            self._renderer.delete()
            self._renderer = EndoscopeGLRenderer(self.viewport_width, self.viewport_height)

    return EndoscopeOffscreenRenderer(width, height)


class PyrenderEndoscopeRenderer:
    """pyrender implementation of `Renderer` for one organ mesh and texture."""

    def __init__(
        self,
        mesh: OrganMesh,
        texture: MucosaTexture,
        pinhole: PinholeRender,
        lighting: LightingParams,
        n_leds: int,
        platform: str = "egl",
        znear: float = 0.0005,
        zfar: float = 2.0,
    ) -> None:
        self.pinhole = pinhole
        self._offscreen = open_context(
            platform, lambda: _offscreen_renderer(pinhole.width, pinhole.height, n_leds)
        )
        import pyrender

        sampler = pyrender.Sampler(
            magFilter=pyrender.constants.GLTF.LINEAR,
            minFilter=pyrender.constants.GLTF.LINEAR_MIPMAP_LINEAR,
            wrapS=pyrender.constants.GLTF.REPEAT,
            wrapT=pyrender.constants.GLTF.REPEAT,
        )
        material = pyrender.MetallicRoughnessMaterial(
            baseColorTexture=pyrender.Texture(source=texture.albedo, source_channels="RGB", sampler=sampler),
            normalTexture=pyrender.Texture(source=texture.normal, source_channels="RGB", sampler=sampler),
            metallicFactor=0.0,
            roughnessFactor=texture.roughness,
            baseColorFactor=[1.0, 1.0, 1.0, 1.0],
        )
        primitive = pyrender.Primitive(
            positions=mesh.vertices,
            normals=mesh.normals,
            tangents=mesh.tangents,
            texcoord_0=mesh.uv,
            indices=mesh.faces,
            material=material,
        )
        light_cfg = lighting
        self.scene = pyrender.Scene(
            bg_color=[0.0, 0.0, 0.0, 1.0], ambient_light=[light_cfg.ambient] * 3
        )
        self.scene.add(pyrender.Mesh([primitive]))
        # pyrender's pixel grid has pixel centres at +0.5; ours (OpenCV) at integers.
        camera = pyrender.IntrinsicsCamera(
            fx=pinhole.f, fy=pinhole.f, cx=pinhole.cx + 0.5, cy=pinhole.cy + 0.5,
            znear=znear, zfar=zfar,
        )
        self._camera_node = self.scene.add(camera, pose=np.eye(4))
        outer = math.radians(light_cfg.cone_half_angle_deg)
        inner = max(outer - math.radians(light_cfg.cone_softness_deg), 0.0)
        for pos_cv in led_positions(n_leds, light_cfg.ring_radius_m):
            led = pyrender.SpotLight(
                color=list(light_cfg.color), intensity=light_cfg.intensity / n_leds,
                innerConeAngle=inner, outerConeAngle=outer,
            )
            local = np.eye(4)
            local[:3, 3] = pos_cv * np.array([1.0, -1.0, -1.0])  # OpenCV -> camera node (GL)
            self.scene.add(led, pose=local, parent_node=self._camera_node)
        defines = {
            "LED_EXPONENT": repr(float(light_cfg.exponent)),
            "LED_REF_DIST": "0.01",
            "EXPOSURE": repr(float(light_cfg.exposure)),
            "SPECULAR": repr(float(texture.specular)),
            "F0": "0.02",
        }
        self._offscreen._renderer._program_cache = _shader_cache(defines)
        self._flags = pyrender.RenderFlags.NONE

    def render(self, pose_c2w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.scene.set_pose(self._camera_node, cv_pose_to_gl(pose_c2w))
        color, depth = self._offscreen.render(self.scene, flags=self._flags)
        return np.ascontiguousarray(color), depth.astype(np.float32, copy=False)

    def close(self) -> None:
        self._offscreen.delete()
