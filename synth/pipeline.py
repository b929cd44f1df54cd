"""Rendering a sequence end to end (orchestration only).

config -> scene (synth.scene) -> renderer (synth.render) -> per-frame layers, effects and
streams (synth.render.frames) -> files in the sequence folder (synth.sequence); several
processes through synth.render.parallel. See docs/ARCHITECTURE.md.
"""

from __future__ import annotations

import os
from pathlib import Path

from synth.config import ConfigError, RenderConfig
from synth.io.camera_files import write_cam_txt, write_meta_json
from synth.io.frame_table import write_frame_table
from synth.io.poses import write_tum, write_vrcaps_csv
from synth.light_pass import probe_plan, stored_light_control, with_light_control
from synth.profiling import StageTimer
from synth.progress import progress_bar
from synth.render.frames import RendererFactory, expected_files, make_renderer, render_frames
from synth.render.interface import Renderer
from synth.render.parallel import llvmpipe_threads, render_parallel
from synth.scene import (
    MESH_FORMATS,
    Scene,
    build_scene,
    check_scene,
    export_organ_mesh,
    min_wall_distance_m,
    motion,
)
from synth.sequence.dirs import check_writable, prepare_render_dir, sequence_state, start_dir
from synth.sequence.layout import BACK_STREAM_DIR, SequenceLayout
from synth.sequence.meta import build_meta, stream_options
from synth.sequence.streams import enabled_streams

__all__ = ["default_workers", "prepare_render_dir", "render_sequence", "sequence_state"]


def default_workers() -> int:
    """One render process per CPU core (see benchmarks/render.py for the measurement)."""
    return max(1, os.cpu_count() or 1)


def render_sequence(
    cfg: RenderConfig,
    overwrite: bool = False,
    resume: bool = False,
    export_mesh: str | None = None,
    progress: bool = True,
    workers: int | None = None,
    timer: StageTimer | None = None,
    renderer_factory: RendererFactory = make_renderer,
) -> Path:
    """Render `cfg` into <out>/<sequence name>; returns the sequence folder.

    workers: processes rendering the frames in parallel, this one and workers - 1 spawned
    ones, each with its own GL context and share of llvmpipe threads, claiming chunks of
    frames as they go (default: one per CPU core); the files are identical for any count.
    renderer_factory: makes each process's renderer (a module-level function; tests pass a
    stand-in that needs no GL).
    """
    workers = workers or default_workers()
    if workers < 1:
        raise ConfigError(f"--workers must be a positive integer, got {workers}")
    if export_mesh is not None:
        if Path(export_mesh).suffix.lower() not in MESH_FORMATS:
            raise ConfigError(f"--export-mesh must end in one of {', '.join(MESH_FORMATS)}, got {export_mesh!r}")
        check_writable(Path(export_mesh).parent)
    layout = prepare_render_dir(cfg, overwrite, resume)
    timer = timer if timer is not None else StageTimer()
    with timer("setup"):
        scene = build_scene(cfg)
        check_scene(scene)
        # Starting GL here checks the platform before anything is written.
        with llvmpipe_threads(workers):
            renderer = renderer_factory(scene, timer, True)
        gl = renderer.gl_info()
    try:
        start_dir(layout.root, overwrite)
        if export_mesh is not None:
            export_organ_mesh(scene, export_mesh)
        _write_stream(scene, layout, gl, workers, progress, timer, renderer, renderer_factory)
        if scene.back is not None:
            renderer.close()  # one EGL context at a time: closing a second one would end the display of both
            with llvmpipe_threads(workers):
                renderer = renderer_factory(scene.back, timer, True)
            _write_stream(scene.back, layout.back(), gl, workers, progress, timer, renderer, renderer_factory)
    finally:
        renderer.close()
    return layout.root


def _write_stream(scene: Scene, layout: SequenceLayout, gl: dict, workers: int, progress: bool, timer: StageTimer,
                  renderer: Renderer, factory: RendererFactory = make_renderer) -> None:
    """Render one camera stream of `scene` (the front one, or a rig's back one) into `layout`."""
    cfg = scene.config
    wall = min_wall_distance_m(scene)
    if wall < 0.5 * cfg.trajectory.clearance_m:
        raise RuntimeError(f"trajectory comes {wall:.4f} m from the wall")
    todo = [i for i in range(cfg.frames) if not all(p.is_file() for p in expected_files(scene, layout, i))]
    parallel = workers > 1 and len(todo) >= 2
    scene = stored_light_control(scene, layout) or scene
    if scene.light_gains is None and (probe_plan(scene) is None or not parallel):
        with timer("light_control"):
            scene = with_light_control(scene, renderer, layout)
    streams = enabled_streams(stream_options(cfg, bool(scene.polyps)))
    for d in dict.fromkeys([layout.root / s.folder for s in streams] + [layout.poses_dir]):
        d.mkdir(parents=True, exist_ok=True)
    write_cam_txt(layout.cam_txt, scene.camera.K)
    write_vrcaps_csv(layout.poses_csv, scene.trajectory.times, scene.trajectory.poses)
    write_tum(layout.tum, scene.trajectory.times, scene.trajectory.poses)
    meta: dict = {}

    def on_gains(lit: Scene) -> None:
        """frames.csv and meta.json, before any frame is rendered with these gains."""
        write_frame_table(layout.frames_csv, lit.trajectory.times, lit.light_gains, lit.light_luminance)
        meta.update(build_meta(lit, layout, "rendering", gl, wall, motion(lit)))
        write_meta_json(layout.meta, meta)

    if scene.light_gains is not None:
        on_gains(scene)
    desc = cfg.sequence_name + ("/" + BACK_STREAM_DIR if scene.back is None and scene.rig else "")
    bar = progress_bar(total=cfg.frames, initial=cfg.frames - len(todo), unit="frame", desc=desc, enabled=progress)
    with bar:
        if not parallel:
            render_frames(scene, layout, todo, timer, lambda i: bar.update(1), renderer)
        else:
            render_parallel(scene, layout, todo, min(workers, len(todo)), bar, timer, renderer, on_gains, factory)
    meta["status"] = "complete"
    write_meta_json(layout.meta, meta)
