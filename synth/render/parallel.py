"""Rendering one sequence's frames in several processes, each with its own GL context.

The parent (with its open renderer, so it starts at once) and workers - 1 spawned workers claim
chunks of frames from a shared counter as they go; the files do not depend on who renders which
frame (tested byte-identical for 1 and 2 workers). The light control's probe pass is shared the
same way before the first frame.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import multiprocessing as mp
import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from queue import Empty

import numpy as np
from tqdm import tqdm

from synth.errors import UserError
from synth.light_pass import controlled_scene, probe_frame, probe_plan
from synth.profiling import StageTimer
from synth.render.frames import RendererFactory, make_renderer, render_frames
from synth.render.gpus import egl_device, environment_variable, gpu_devices, worker_devices
from synth.render.interface import Renderer
from synth.scene import Scene
from synth.sequence.layout import SequenceLayout


def _lp_threads(workers: int) -> str:
    return str(max(1, (os.cpu_count() or 1) // workers))


@contextlib.contextmanager
def llvmpipe_threads(workers: int):
    """Give GL contexts created inside the block llvmpipe's share of cores for `workers`
    rendering processes (Mesa reads LP_NUM_THREADS when the context's screen is created)."""
    with environment_variable("LP_NUM_THREADS", _lp_threads(workers)):
        yield


# Frames are handed out in chunks of up to this many on demand, so that a process that
# started later or renders slower frames takes fewer of them (the files do not depend on who
# renders which frame).
FRAME_CHUNK = 8


def frame_chunk(n_frames: int, workers: int) -> int:
    """Chunk size for `n_frames` shared by `workers` processes: FRAME_CHUNK, less for short
    renders so that every process can get at least two chunks."""
    return max(1, min(FRAME_CHUNK, n_frames // (2 * workers)))


def claimed_frames(todo: list[int], next_chunk, chunk: int) -> Iterator[int]:
    """Frames of `todo`, `chunk` at a time, as claimed from the shared counter `next_chunk`
    (a multiprocessing Value holding the next unclaimed position in `todo`)."""
    while True:
        with next_chunk.get_lock():
            start = next_chunk.value
            next_chunk.value = start + chunk
        if start >= len(todo):
            return
        yield from todo[start:start + chunk]


WORKER_POLL_S = 1.0  # how often the waiting parent checks whether a worker has died
PARENT_POLL_S = 0.2  # how often a worker checks that its parent is still alive
PR_SET_PDEATHSIG = 1  # linux/prctl.h


def watch_parent(parent_pid: int, poll_s: float = PARENT_POLL_S) -> None:
    """End this (worker) process as soon as the process `parent_pid` that started it is gone:
    a killed parent (kill -9, out of memory) must not leave workers rendering into its folder.
    On Linux the kernel sends SIGKILL when the parent dies (prctl PR_SET_PDEATHSIG); everywhere
    a daemon thread also polls the parent's pid (a dead parent's children are re-parented)."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        os._exit(1)

    if os.getppid() != parent_pid:  # died before the signal was armed
        os._exit(1)
    threading.Thread(target=watch, name="synth-parent-watchdog", daemon=True).start()


DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})


def _error_report(exc: BaseException) -> dict:
    """What a worker sends the parent about its failure: the message, the errno of an
    OSError (so that a full disk is reported as such), and the exception itself where it is a
    user error that survives pickling (the parent raises it again: one line)."""
    report = {"message": f"{type(exc).__name__}: {exc}", "errno": getattr(exc, "errno", None),
              "strerror": getattr(exc, "strerror", None), "filename": getattr(exc, "filename", None),
              "user_error": None}
    if isinstance(exc, UserError):
        with contextlib.suppress(Exception):
            report["user_error"] = pickle.dumps(exc)
            pickle.loads(report["user_error"])
    return report


def _raise_worker_error(report: dict) -> None:
    """Raise in the parent what `_error_report` sent."""
    exc = None
    if report.get("user_error") is not None:
        with contextlib.suppress(Exception):
            exc = pickle.loads(report["user_error"])
    if isinstance(exc, UserError):
        raise exc
    if report.get("errno") in DISK_FULL_ERRNOS:
        raise OSError(report["errno"], report.get("strerror") or os.strerror(report["errno"]), report.get("filename"))
    raise RuntimeError(f"render worker failed: {report['message']}")


def _worker(scenes, gains_queue, root: str, todo: list[int], next_chunk, chunk: int, workers: int, queue, next_probe,
            factory: RendererFactory, parent_pid: int | None = None) -> None:
    """Worker process: the parent's scene (pickled, from the queue `scenes`), its own GL
    context. If the scene has no light-control gains yet, it first probes the chunks of
    frames it claims from `next_probe` and reports them, then takes the gains from `gains_queue`
    (a queue of its own: a fast worker must not take a slower one's scene for its gains);
    then it renders the chunks of `todo` it claims and reports frames and its stage timer.
    It ends with its parent (`watch_parent`) and leaves Ctrl-C to the parent, which stops it."""
    if parent_pid is not None:
        watch_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        scene = scenes.get()
        timer = StageTimer()
        layout = SequenceLayout(Path(root), scene.config.organ)
        with llvmpipe_threads(workers):
            renderer = factory(scene, timer, probe=scene.light_gains is None)
        try:
            if scene.light_gains is None:
                coarse = probe_plan(scene)
                n = len(scene.trajectory.poses)
                for i in claimed_frames(list(range(n)), next_probe, frame_chunk(n, workers)):
                    queue.put(("probe", (i, probe_frame(scene, renderer, coarse, i))))
                gains, luminance = gains_queue.get()
                scene = dataclasses.replace(scene, light_gains=gains, light_luminance=luminance)
            render_frames(scene, layout, claimed_frames(todo, next_chunk, chunk), timer,
                          lambda i: queue.put(("frame", i)), renderer)
        finally:
            renderer.close()
        queue.put(("done", dict(timer.seconds)))
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which raises
        queue.put(("error", _error_report(exc)))


def render_parallel(scene: Scene, layout: SequenceLayout, todo: list[int], workers: int,
                     bar: tqdm, timer: StageTimer, renderer: Renderer,
                     on_gains: Callable[[Scene], None] = lambda scene: None,
                     factory: RendererFactory = make_renderer) -> None:
    """Render `todo` with `workers` processes: the parent (with its open `renderer`, so it
    starts at once) and workers - 1 spawned workers, all claiming chunks of frames.

    A scene without light-control gains is first probed by all of them (every frame's coarse
    render, chunks claimed the same way); the parent runs the controller over the probes in
    frame order, calls `on_gains` with the scene that has them (it writes frames.csv and
    meta.json before any frame), and hands the gains to the workers. `factory` makes each
    worker's renderer (a module-level function: it is pickled by name)."""
    ctx = mp.get_context("spawn")  # fresh interpreters: GL contexts are not fork-safe
    queue, scenes, gains_queue = ctx.Queue(), ctx.Queue(), ctx.Queue()
    next_chunk, chunk = ctx.Value("q", 0), frame_chunk(len(todo), workers)
    next_probe = ctx.Value("q", 0)
    procs = [ctx.Process(target=_worker, args=(scenes, gains_queue, str(layout.root), todo, next_chunk, chunk,
                                               workers, queue, next_probe, factory, os.getpid()), daemon=True)
             for _ in range(workers - 1)]
    # Several GPUs: worker k renders on GPU k mod n (the parent keeps EGL's default device).
    devices = worker_devices(workers, gpu_devices(), os.environ.get("EGL_DEVICE_ID"))
    for p, device in zip(procs, devices[1:], strict=True):
        with egl_device(device):
            p.start()
        # Through a queue, whose feeder thread writes the ~20 MB while this process renders
        # (as a Process argument it would block start() until the child has imported synth).
        scenes.put(scene)
    remaining = len(procs)
    n = len(scene.trajectory.poses)
    probes: list[np.ndarray | None] = [None] * n
    missing = n if scene.light_gains is None else 0

    def handle(block: bool, until=lambda: not remaining) -> None:
        nonlocal remaining, missing
        while not until():
            try:
                kind, payload = queue.get(timeout=WORKER_POLL_S) if block else queue.get(block=False)
            except Empty:
                # A worker that crashed (killed, out of memory, a fault in the GL driver) never
                # reports; the frames it had claimed are missing, so stop rather than wait.
                if dead := [p.exitcode for p in procs if p.exitcode not in (None, 0)]:
                    raise RuntimeError(f"render worker died with exit code {dead[0]} before finishing its frames"
                                       ) from None
                if block:
                    continue
                return
            if kind == "frame":
                bar.update(1)
            elif kind == "probe":
                probes[payload[0]] = payload[1]
                missing -= 1
            elif kind == "done":
                remaining -= 1
                for stage, sec in payload.items():
                    timer.add(stage, sec)
            else:
                _raise_worker_error(payload)

    def on_frame(i: int) -> None:
        bar.update(1)
        handle(block=False)

    try:
        if missing:
            with timer("light_control"):
                coarse = probe_plan(scene)
                for i in claimed_frames(list(range(n)), next_probe, frame_chunk(n, workers)):
                    probes[i] = probe_frame(scene, renderer, coarse, i)
                    missing -= 1
                    handle(block=False, until=lambda: False)
                handle(block=True, until=lambda: not missing)
                scene = controlled_scene(scene, probes)
            on_gains(scene)
            for _ in procs:
                gains_queue.put((scene.light_gains, scene.light_luminance))
        render_frames(scene, layout, claimed_frames(todo, next_chunk, chunk), timer, on_frame, renderer)
        handle(block=True)
    finally:
        for p in procs:
            if p.is_alive() and remaining:
                p.terminate()
        for p in procs:
            p.join()
        # Data a stopped worker never read (its scene, its gains) must not keep this process
        # waiting at exit for the queues' feeder threads to write it into a pipe nobody reads.
        for q in (queue, scenes, gains_queue):
            q.cancel_join_thread()
            q.close()
