"""Rendering a sequence end to end (orchestration only).

config -> scene (synth.scene) -> renderer (synth.render) -> per-frame layers, effects and
streams (synth.render.frames) -> files in the sequence folder (synth.sequence); several
processes through synth.render.parallel. See docs/ARCHITECTURE.md.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from synth.config import ConfigError, RenderConfig
from synth.errors import UserError
from synth.interrupts import Terminated, sigterm_as_interrupt
from synth.io.camera_files import write_cam_txt, write_meta_json
from synth.io.frame_table import write_frame_table
from synth.io.poses import write_tum, write_vrcaps_csv
from synth.io.waves_table import write_frame_waves_csv, write_waves_csv
from synth.light_pass import probe_plan, stored_light_control, with_light_control
from synth.profiling import StageTimer
from synth.progress import progress_bar
from synth.render.frames import RendererFactory, effects_backend_used, expected_files, make_renderer, render_frames
from synth.render.interface import Renderer
from synth.render.parallel import DISK_FULL_ERRNOS, llvmpipe_threads, render_parallel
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
from synth.sequence.lock import SequenceLock
from synth.sequence.meta import build_meta, stream_options
from synth.sequence.streams import enabled_streams
from synth.sequence.verify import describe_resume, scan_frames

__all__ = ["DiskFullError", "Terminated", "default_workers", "prepare_render_dir", "render_sequence",
           "sequence_state"]


class DiskFullError(UserError):
    """The disk (or the user's quota) filled up during a render; the folder stays resumable."""


DEFORMATION_DIR = "Deformation"  # waves.csv, frames.csv (peristalsis only)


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
    with sigterm_as_interrupt():
        with timer("setup"):
            scene = build_scene(cfg)
            walls = check_scene(scene)  # also the wall distance of each stream (ConfigError when too near)
            # Starting GL here checks the platform before anything is written.
            with llvmpipe_threads(workers):
                renderer = renderer_factory(scene, timer, True)
            gl = renderer.gl_info()
        lock = SequenceLock(layout.root)
        try:
            lock.acquire()
            start_dir(layout.root, overwrite)
            if export_mesh is not None:
                export_organ_mesh(scene, export_mesh)
            meta = _write_stream(scene, layout, gl, workers, progress, timer, renderer, renderer_factory,
                                 wall=walls[0], complete=scene.back is None)
            if scene.back is not None:
                renderer.close()  # one EGL context at a time: closing a second one would end the display of both
                with llvmpipe_threads(workers):
                    renderer = renderer_factory(scene.back, timer, True)
                _write_stream(scene.back, layout.back(), gl, workers, progress, timer, renderer, renderer_factory,
                              wall=walls[1])
                meta["status"] = "complete"  # the front's meta.json last: complete once both streams are
                write_meta_json(layout.meta, meta)
        except OSError as exc:
            if exc.errno in DISK_FULL_ERRNOS:
                raise DiskFullError(disk_full_message(scene, layout)) from None
            raise
        finally:
            renderer.close()
            lock.release()
    return layout.root


def frames_on_disk(scene: Scene, layout: SequenceLayout) -> int:
    """Frames of `scene` (and of a rig's back stream) with every file in place."""
    n = sum(all(p.is_file() for p in expected_files(scene, layout, i)) for i in range(scene.config.frames))
    if scene.back is not None:
        n += frames_on_disk(scene.back, layout.back())
    return n


def disk_full_message(scene: Scene, layout: SequenceLayout) -> str:
    """The one line for a full disk: where, how much was written, what to do."""
    total = scene.config.frames * (2 if scene.back is not None else 1)
    return (f"disk full (no space left on the device of {str(layout.root)!r}): {frames_on_disk(scene, layout)} of "
            f"{total} frames written; free some space, then rerun with --resume to finish")


def _write_stream(scene: Scene, layout: SequenceLayout, gl: dict, workers: int, progress: bool, timer: StageTimer,
                  renderer: Renderer, factory: RendererFactory = make_renderer, wall: float | None = None,
                  complete: bool = True) -> dict:
    """Render one camera stream of `scene` (the front one, or a rig's back one) into `layout`;
    returns its meta.json (status 'complete' with `complete`, else still 'rendering').

    meta.json (status 'rendering') is the first file written, so that a folder this tool
    started is always one --resume and --overwrite accept. Frames already there are kept
    once checked to be whole (synth.sequence.verify); damaged ones are rendered again."""
    cfg = scene.config
    wall = min_wall_distance_m(scene) if wall is None else wall
    if wall < 0.5 * cfg.trajectory.clearance_m:
        raise RuntimeError(f"trajectory comes {wall:.4f} m from the wall")
    moves = motion(scene)
    backend = effects_backend_used(cfg.render.effects_backend, scene.effects, gl, hasattr(renderer, "device_chain"))
    meta: dict = build_meta(scene, layout, "rendering", gl, wall, moves, backend)
    layout.root.mkdir(parents=True, exist_ok=True)
    write_meta_json(layout.meta, meta)
    options = stream_options(cfg, bool(scene.polyps))
    desc = cfg.sequence_name + ("/" + BACK_STREAM_DIR if scene.back is None and scene.rig else "")
    scan = scan_frames(layout, options, cfg.frames, scene.plan.maps.valid.shape, cfg.output.depth_png_unit_m)
    if scan.kept or scan.damaged:
        print(f"synth: {desc}: {describe_resume(scan, cfg.frames)}", file=sys.stderr)
    for i in scan.damaged:  # gone until rendered again: an interrupted resume finds them missing
        for p in expected_files(scene, layout, i):
            p.unlink(missing_ok=True)
    todo = scan.todo
    parallel = workers > 1 and len(todo) >= 2
    scene = stored_light_control(scene, layout) or scene
    if scene.light_gains is None and (probe_plan(scene) is None or not parallel):
        with timer("light_control"):
            scene = with_light_control(scene, renderer, layout)
    streams = enabled_streams(options)
    for d in dict.fromkeys([layout.root / s.folder for s in streams] + [layout.poses_dir]):
        d.mkdir(parents=True, exist_ok=True)
    write_cam_txt(layout.cam_txt, scene.camera.K)
    write_vrcaps_csv(layout.poses_csv, scene.trajectory.times, scene.trajectory.poses)
    write_tum(layout.tum, scene.trajectory.times, scene.trajectory.poses)
    if scene.waves is not None:
        (layout.root / DEFORMATION_DIR).mkdir(exist_ok=True)
        write_waves_csv(layout.root / DEFORMATION_DIR / "waves.csv", scene.waves)
        write_frame_waves_csv(layout.root / DEFORMATION_DIR / "frames.csv", scene.waves, scene.trajectory.times,
                              scene.organ.mesh.centerline.length)

    def on_gains(lit: Scene) -> None:
        """frames.csv and meta.json, before any frame is rendered with these gains."""
        write_frame_table(layout.frames_csv, lit.trajectory.times, lit.light_gains, lit.light_luminance)
        meta.clear()
        meta.update(build_meta(lit, layout, "rendering", gl, wall, moves, backend))
        write_meta_json(layout.meta, meta)

    if scene.light_gains is not None:
        on_gains(scene)
    bar = progress_bar(total=cfg.frames, initial=cfg.frames - len(todo), unit="frame", desc=desc, enabled=progress)
    with bar:
        if not parallel:
            render_frames(scene, layout, todo, timer, lambda i: bar.update(1), renderer)
        else:
            render_parallel(scene, layout, todo, min(workers, len(todo)), bar, timer, renderer, on_gains, factory)
    if complete:
        meta["status"] = "complete"
        write_meta_json(layout.meta, meta)
    return meta
