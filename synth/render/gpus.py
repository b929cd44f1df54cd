"""Which EGL device each render process uses on a machine with several GPUs.

pyrender's EGL platform renders on device EGL_DEVICE_ID (an index into eglQueryDevicesEXT, 0
by default), so without help every worker of a multi-GPU machine lands on the first GPU.
`gpu_devices` lists the EGL devices that are GPUs (NVIDIA's carry EGL_NV_device_cuda; Mesa's
hardware drivers EGL_EXT_device_drm; Mesa's llvmpipe, EGL_MESA_device_software, is not one);
`worker_devices` spreads the render processes over them round-robin. A user's own
EGL_DEVICE_ID, or Ray's GPU assignment (synth.cluster), takes precedence.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Sequence

GPU_EXTENSIONS = ("EGL_NV_device_cuda", "EGL_EXT_device_drm")
SOFTWARE_EXTENSION = "EGL_MESA_device_software"
EGL_EXTENSIONS = 0x3055


def is_gpu(extensions: str) -> bool:
    """Whether an EGL device with these device extensions (space-separated) is a GPU."""
    names = set(extensions.split())
    return SOFTWARE_EXTENSION not in names and any(e in names for e in GPU_EXTENSIONS)


def worker_devices(workers: int, gpus: Sequence[int], preset: str | None = None) -> list[str | None]:
    """The EGL_DEVICE_ID of each of `workers` render processes (process 0 first): None (leave
    EGL's choice) when the user set EGL_DEVICE_ID (`preset`) or there are fewer than two GPUs,
    else the GPUs' EGL indices in turn."""
    if preset is not None or len(gpus) < 2:
        return [None] * workers
    return [str(gpus[k % len(gpus)]) for k in range(workers)]


def gpu_devices() -> list[int]:
    """EGL indices of this machine's GPU devices; [] unless this process already loaded
    OpenGL for EGL (the parent's renderer did; loading it here would fix the GL platform) and
    EGL can be asked (device-query extension). Creates no context."""
    import sys

    if os.environ.get("PYOPENGL_PLATFORM") != "egl" or "OpenGL" not in sys.modules:
        return []
    try:
        from pyrender.platforms import egl

        devices = egl.query_devices()
        query = egl._eglQueryDeviceStringEXT
    except Exception:  # noqa: BLE001 - no EGL device query here: nothing to spread over
        return []
    out = []
    for index, device in enumerate(devices):
        text = b""
        with contextlib.suppress(Exception):
            text = query(device._display, EGL_EXTENSIONS) or b""
        if is_gpu(text.decode(errors="replace")):
            out.append(index)
    return out


@contextlib.contextmanager
def environment_variable(name: str, value: str | None) -> Iterator[None]:
    """Within this block the environment variable `name` is `value` (unchanged for None), then
    as it was: a process started inside it inherits the value."""
    if value is None:
        yield
        return
    saved = os.environ.get(name)
    os.environ[name] = value
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = saved


def egl_device(device: str | None) -> contextlib.AbstractContextManager[None]:
    """Within this block EGL_DEVICE_ID is `device` (unchanged for None)."""
    return environment_variable("EGL_DEVICE_ID", device)
