"""One frame's path from the scene to its files: render -> distortion -> effects -> streams -> disk.

`render_frames` renders frames of a scene with one GL context; the files do not depend on which
process renders which frame, so the parallel scheduler (synth.render.parallel) calls it too.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from synth.artefacts.apply import content_circle, render_artefacts
from synth.artefacts.bubbles import bubble_shader_defines, bubble_surface
from synth.artefacts.fluid import fluid_shader_defines
from synth.artefacts.mucus import strand_surface
from synth.artefacts.residue import residue_surfaces
from synth.deform.scene_flow import wall_scene_flow
from synth.effects import EffectContext, render_effects
from synth.effects.apply import finish_effects
from synth.geometry.render_plan import view_sample_masks
from synth.geometry.transforms import invert_pose
from synth.io.atomic import atomic_write_bytes
from synth.light_pass import probe_plan
from synth.profiling import StageTimer
from synth.render.distortion import distort_layers
from synth.render.interface import Renderer
from synth.render.renderer import PyrenderEndoscopeRenderer
from synth.scene import Scene
from synth.sequence.layout import SequenceLayout
from synth.sequence.meta import stream_options
from synth.sequence.streams import FrameLayers, encode_frame
from synth.texture.sparkle import shader_defines

EFFECT_SEED_STREAM_OFFSET = 1_000_003  # effect noise of the rig's back stream
# (scene, timer, probe) -> renderer: `make_renderer`, or a stand-in (tests/fakes.py)
RendererFactory = Callable[[Scene, StageTimer | None, bool], Renderer]


def make_renderer(scene: Scene, timer: StageTimer | None = None, probe: bool = False) -> Renderer:
    """The scene's renderer; with `probe`, it also holds the coarse probe views."""
    cfg = scene.config
    coarse = probe_plan(scene) if probe else None
    return PyrenderEndoscopeRenderer(
        scene.organ.mesh, scene.texture, scene.plan.views, scene.lighting, scene.camera.leds,
        platform=cfg.gl, znear=cfg.render.znear_m, zfar=cfg.render.zfar_m,
        chunk_length_m=cfg.render.chunk_length_m, timer=timer,
        extra_surfaces=[p.mesh for p in scene.polyps], extra_tint=cfg.polyps.tint,
        bubbles=bubble_surface(list(scene.bubbles), scene.organ.mesh, cfg.artefacts.bubbles),
        residue=residue_surfaces(list(scene.flakes), scene.organ.mesh, cfg.artefacts.residue),
        residue_roughness=cfg.artefacts.residue.roughness,
        mucus=_mucus(scene),
        used_pixels=view_sample_masks(scene.plan), probe_views=coarse.views if coarse else (),
        backdrops=scene.backdrops, waves=scene.waves,
        sparkle_defines={**shader_defines(cfg.sparkle, cfg.seed), **bubble_shader_defines(cfg.artefacts.bubbles),
                         **fluid_shader_defines(list(scene.pools), cfg.artefacts.fluid)},
        # portal culling needs a closed lumen; the ex-vivo channel is open above
        occlusion_culling=cfg.domain == "in-vivo",
        probe_cell_m=cfg.light_control.probe_cell_m,
    )


def _mucus(scene: Scene):
    """The renderer's mucus argument: (strands' surface, colour, roughness), or None."""
    surface = strand_surface(list(scene.strands))
    params = scene.config.artefacts.mucus
    return None if surface is None else (surface, params.color, params.roughness)


def effect_seed(scene: Scene) -> int:
    """The seed of the scene's lens, sensor and artefact draws (the rig's back stream has its own)."""
    stream = 1 if scene.rig is not None and scene.back is None else 0
    return scene.config.seed + stream * EFFECT_SEED_STREAM_OFFSET


def effect_context(scene: Scene, i: int, depth) -> EffectContext:
    """Per-frame inputs of the lens and sensor effects (stateless: any frame alone)."""
    poses, times = scene.trajectory.poses, scene.trajectory.times
    return EffectContext(
        frame_index=i, time_s=float(times[i]), seed=effect_seed(scene),
        depth=depth, camera=scene.camera,
        T_prev_from_cur=invert_pose(poses[i - 1]) @ poses[i] if i > 0 else None,
        mask=scene.plan.maps.valid, depth_of_field_m=scene.camera.depth_of_field_m,
    )


def frame_scene_flow(scene: Scene, i: int, depth, options) -> np.ndarray | None:
    """Frame i's scene flow to frame i + 1 ((H, W, 3) float32 m, camera axes) when a
    peristaltic wall moves and a stream needs it (flow, scene_flow); None otherwise."""
    times = scene.trajectory.times
    if scene.waves is None or i + 1 >= len(times) or not (options.write_flow or options.write_scene_flow):
        return None
    return wall_scene_flow(depth, scene.camera, scene.trajectory.poses[i], float(times[i]), float(times[i + 1]),
                           scene.waves, scene.organ.mesh.centerline)


def expected_files(scene: Scene, layout: SequenceLayout, i: int) -> list[Path]:
    """The files frame `i` of `scene` has once rendered (one per enabled stream)."""
    return layout.frame_files(stream_options(scene.config, bool(scene.polyps)), i, scene.config.frames)


def effects_backend_used(backend: str, effects, gl: dict[str, str], has_gl: bool = True) -> str | None:
    """Where effects 1-9 run ('gl' or 'numpy'; None: no effect is on) for render.effects_backend
    `backend` on the GL context described by `gl` (Renderer.gl_info): NumPy for 'numpy', for
    'auto' on a software rasteriser (llvmpipe runs the GL chain slower than the NumPy chain:
    docs/rendering.md#speed), without GL (`has_gl` False: tests/fakes.py), or for effects the GL
    chain lacks (synth.render.device_chain.gl_supported)."""
    from synth.render.device_chain import gl_supported

    if not effects.enabled:
        return None
    if backend == "numpy" or not has_gl or not gl_supported(effects) or (backend == "auto" and software_gl(gl)):
        return "numpy"
    return "gl"


def device_chain(scene: Scene, renderer: Renderer):
    """The GL device chain of the scene's effects on `renderer`'s context, or None where the
    NumPy chain runs (`effects_backend_used`)."""
    if not hasattr(renderer, "device_chain"):  # no GL (tests/fakes.py)
        return None
    used = effects_backend_used(scene.config.render.effects_backend, scene.effects, renderer.gl_info())
    return renderer.device_chain(scene.effects, scene.plan.maps.valid, scene.camera) if used == "gl" else None


def software_gl(info: dict[str, str]) -> bool:
    """True for a CPU rasteriser (Mesa llvmpipe, softpipe, swrast)."""
    name = info.get("renderer", "").lower()
    return any(s in name for s in ("llvmpipe", "softpipe", "swrast", "software"))


def render_frames(
    scene: Scene,
    layout: SequenceLayout,
    indices: Iterable[int],
    timer: StageTimer,
    on_frame: Callable[[int], None] = lambda i: None,
    renderer: Renderer | None = None,
) -> None:
    """Render and write frames `indices` of `scene` into `layout` with one GL context
    (`renderer`, or a new one that is closed at the end)."""
    own = renderer is None
    renderer = renderer or make_renderer(scene, timer)
    maps = scene.plan.maps
    effects = scene.effects
    artefacts = scene.config.artefacts
    circle = content_circle(maps.valid) if artefacts.enabled else None  # the dome's deposits: once
    gains = scene.light_gains
    chain = device_chain(scene, renderer)
    options = stream_options(scene.config, bool(scene.polyps))
    labelled = scene.polyps or scene.bubbles or scene.pools or scene.flakes or scene.strands
    names = ("rgb", "depth", "labels") if labelled else ("rgb", "depth")
    try:
        for i in indices:
            gain = 1.0 if gains is None else float(gains[i])
            atlas = renderer.render(scene.trajectory.poses[i], gain, time_s=float(scene.trajectory.times[i]))
            with timer("distortion"):
                layers = distort_layers(atlas, maps, names)
            if artefacts.enabled:  # on the dome and in the scene, before the sensor (effects)
                with timer("artefacts"):
                    layers.update(render_artefacts(layers["rgb"], maps.valid, artefacts, effect_seed(scene),
                                                   circle, layers.get("labels")))
            if effects.enabled:
                with timer("effects"):
                    ctx = effect_context(scene, i, layers["depth"])
                    if chain is not None:  # effects 1-9 in GL, the JPEG round trip here
                        layers["rgb"] = finish_effects(chain.apply(layers["rgb"], ctx), ctx, effects)
                    else:
                        layers.update(render_effects(layers["rgb"], ctx, effects))
            flow3d = None
            if scene.waves is not None:
                with timer("scene_flow"):
                    flow3d = frame_scene_flow(scene, i, layers["depth"], options)
            with timer("encoding"):
                frame = FrameLayers(i, layers["rgb"], layers["depth"], layers.get("labels"), scene.camera,
                                    scene.trajectory.poses, scene.config.output.depth_png_unit_m, flow3d,
                                    layers.get("artefacts"))
                blobs = encode_frame(frame, options)
            with timer("disk"):
                for s, data in blobs:
                    atomic_write_bytes(s.path(layout.root, i), data)
            on_frame(i)
    finally:
        if own:
            renderer.close()
