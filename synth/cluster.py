"""Rendering many sequences on a Ray cluster: one Ray task per sequence, each with its own GL
context (and, where Ray hands the task a GPU, EGL on that GPU).

The files are the same bytes as a local render of the same configs (every sequence is rendered
by `synth.pipeline.render_sequence`, whose output does not depend on who renders it). A finished
sequence is skipped, an interrupted one resumed; a task whose worker dies (killed, out of
memory) is retried by Ray and resumes the frames already written. Ray is the optional `cluster`
extra: `pip install 'endosynth[cluster]'`.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from synth.config import RenderConfig, config_from_dict
from synth.errors import ConfigError
from synth.progress import progress_bar
from synth.sequence.dirs import prepare_render_dir, sequence_state

RAY_INSTALL = "pip install 'endosynth[cluster]'"
TASK_RETRIES = 3  # a task whose worker process dies is retried this many times (then the job fails)
MODES = ("fresh", "resume", "overwrite", "skip")


def _ray():
    try:
        import ray
    except ImportError:
        raise ConfigError(f"--ray needs Ray, which is not installed: {RAY_INSTALL}") from None
    return ray


CONNECT_TIMEOUT_S = 5.0  # Ray itself waits minutes for an address that does not answer


def check_reachable(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """ConfigError within `timeout_s` unless something listens at `address` ([ray://]host:port;
    "auto" is left to Ray, which fails at once without a local cluster)."""
    import socket

    if address == "auto":
        return
    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ConfigError(f"--ray address must be auto, host:port or ray://host:port, got {address!r}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ConfigError(f"cannot reach the Ray cluster at {address!r}: {reason} (within {timeout_s:g} s)") from None


def connect(address: str | None = None, num_cpus: int | None = None) -> Any:
    """Connect to the Ray cluster at `address` ("auto": the one this machine belongs to), or
    start a local one with `num_cpus` CPUs for None / "local". Returns the ray module; a
    cluster that cannot be reached is a one-line ConfigError."""
    ray = _ray()
    if ray.is_initialized():
        return ray
    local = address in (None, "", "local")
    if not local:
        check_reachable(address)
    try:
        ray.init(address=None if local else address, num_cpus=num_cpus if local else None,
                 include_dashboard=False, log_to_driver=False, logging_level="ERROR", configure_logging=True)
    except (ConnectionError, RuntimeError, ValueError, TimeoutError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:200]
        raise ConfigError(f"cannot reach the Ray cluster at {address!r}: {first}") from None
    return ray


def plan_modes(cfgs: Sequence[RenderConfig], overwrite: bool, resume: bool) -> list[str]:
    """How each sequence is rendered (MODES): checked for every sequence before any task runs,
    as the local path does (prepare_render_dir raises ConfigError for a folder it may not use).
    Without --overwrite, a finished sequence is skipped and an interrupted one resumed."""
    modes = []
    for cfg in cfgs:
        state = sequence_state(cfg)
        if overwrite:
            prepare_render_dir(cfg, overwrite=True, resume=False)
            modes.append("overwrite")
        elif state == "complete":
            modes.append("skip")
        elif state == "partial":
            prepare_render_dir(cfg, overwrite=False, resume=True)
            modes.append("resume")
        else:
            prepare_render_dir(cfg, overwrite=False, resume=resume)
            modes.append("resume" if resume and state != "absent" else "fresh")
    return modes


def use_assigned_gpu(gpu_ids: Sequence[Any]) -> str | None:
    """Point EGL (pyrender reads EGL_DEVICE_ID) at the first GPU Ray assigned to this task;
    returns the device id set, or None without a GPU (then EGL's default device, e.g. llvmpipe)."""
    if not gpu_ids:
        return None
    device = str(int(float(gpu_ids[0])))
    os.environ["EGL_DEVICE_ID"] = device
    return device


def render_task(cfg_dict: dict, mode: str, factory: Callable | None, gpu_ids: Sequence[Any] = ()) -> str:
    """Render one sequence inside a Ray worker (also callable directly). A retried task finds
    the frames its dead predecessor wrote and resumes them (mode "fresh" / "resume"); mode
    "overwrite" starts over. Returns the sequence folder."""
    from synth.pipeline import render_sequence
    from synth.render.frames import make_renderer

    use_assigned_gpu(gpu_ids)
    cfg = config_from_dict(cfg_dict)
    state = sequence_state(cfg)
    if state == "complete" and mode != "overwrite":
        return str(Path(cfg.out) / cfg.sequence_name)
    resume = mode != "overwrite" and state == "partial"
    root = render_sequence(cfg, overwrite=mode == "overwrite", resume=resume, progress=False, workers=1,
                           renderer_factory=factory or make_renderer)
    return str(root)


def render_on_ray(cfgs: Sequence[RenderConfig], address: str | None = None, overwrite: bool = False,
                  resume: bool = False, progress: bool = True, cpus_per_task: float = 1.0,
                  gpus_per_task: float = 0.0, num_cpus: int | None = None,
                  renderer_factory: Callable | None = None) -> list[Path]:
    """Render `cfgs` as Ray tasks (one per sequence) on the cluster at `address` (None: a
    local Ray with `num_cpus` CPUs); returns the sequence folders in the order of `cfgs`.

    Every target folder is checked before any task starts. gpus_per_task > 0 asks Ray for a GPU
    per task and renders with EGL on it. One progress bar counts the frames of finished
    sequences. renderer_factory: a module-level function (tests pass a stand-in)."""
    if cpus_per_task <= 0 or gpus_per_task < 0:
        raise ConfigError(f"Ray resources must be positive: cpus_per_task {cpus_per_task}, gpus {gpus_per_task}")
    modes = plan_modes(cfgs, overwrite, resume)
    ray = connect(address, num_cpus)

    @ray.remote(num_cpus=cpus_per_task, num_gpus=gpus_per_task, max_retries=TASK_RETRIES, retry_exceptions=False)
    def task(cfg_dict: dict, mode: str, factory: Callable | None) -> str:
        return render_task(cfg_dict, mode, factory, ray.get_gpu_ids())

    roots = [Path(c.out) / c.sequence_name for c in cfgs]
    jobs = list(enumerate(zip(cfgs, modes, strict=True)))
    pending = {task.remote(c.to_dict(), m, renderer_factory): k for k, (c, m) in jobs if m != "skip"}
    total = sum(c.frames for c in cfgs)
    done = sum(c.frames for c, m in zip(cfgs, modes, strict=True) if m == "skip")
    with progress_bar(total=total, initial=done, unit="frame", desc=f"{len(cfgs)} sequences on Ray",
                      enabled=progress) as bar:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            k = pending.pop(ready[0])
            try:
                roots[k] = Path(ray.get(ready[0]))
            except ray.exceptions.RayTaskError as exc:
                cause = exc.cause if getattr(exc, "cause", None) is not None else exc
                for ref in pending:
                    ray.cancel(ref, force=True)
                if isinstance(cause, ConfigError):
                    raise ConfigError(str(cause)) from None
                raise RuntimeError(f"Ray task for {cfgs[k].sequence_name} failed: {type(cause).__name__}: "
                                   f"{str(cause).strip().splitlines()[0] if str(cause).strip() else ''}") from None
            except ray.exceptions.WorkerCrashedError:
                for ref in pending:
                    ray.cancel(ref, force=True)
                raise RuntimeError(f"the Ray worker rendering {cfgs[k].sequence_name} died {TASK_RETRIES + 1} "
                                   "times; rerun to resume") from None
            bar.update(cfgs[k].frames)
    return roots


def run_tasks(fn: Callable, calls: Sequence[tuple], address: str | None = None, cpus_per_task: float = 1.0,
              gpus_per_task: float = 0.0, env: dict[str, str] | None = None) -> list:
    """fn(*args) for every args tuple in `calls`, each as a Ray task (retried when its worker
    dies, TASK_RETRIES times), results in the order of `calls`. `fn` must be importable by the
    workers (a module-level function); `env`: environment variables set in the task first
    (e.g. OMP_NUM_THREADS). A task's UserError comes back as itself (one line)."""
    from synth.errors import UserError

    ray = connect(address)

    @ray.remote(num_cpus=cpus_per_task, num_gpus=gpus_per_task, max_retries=TASK_RETRIES, retry_exceptions=False)
    def task(args: tuple) -> Any:
        os.environ.update(env or {})
        use_assigned_gpu(ray.get_gpu_ids())
        return fn(*args)

    refs = [task.remote(a) for a in calls]
    try:
        return ray.get(refs)
    except ray.exceptions.RayTaskError as exc:
        cause = getattr(exc, "cause", None)
        for ref in refs:
            ray.cancel(ref, force=True)
        if isinstance(cause, UserError):
            raise cause from None
        raise RuntimeError(f"a Ray task of {getattr(fn, '__name__', fn)} failed: "
                           f"{type(cause or exc).__name__}: {cause or exc}") from None
