"""Render workers spread over a machine's GPUs (EGL device per worker)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import synth.render.parallel as parallel
from synth.config import load_config
from synth.pipeline import render_sequence
from synth.render.gpus import egl_device, gpu_devices, is_gpu, worker_devices
from tests.fakes import fake_renderer

NVIDIA = ("EGL_NV_device_cuda EGL_EXT_device_drm EGL_EXT_device_drm_render_node EGL_EXT_device_query_name "
          "EGL_EXT_device_persistent_id")
LLVMPIPE = "EGL_MESA_device_software EGL_EXT_device_drm_render_node"  # this machine's only EGL device


def test_which_egl_devices_are_gpus():
    assert is_gpu(NVIDIA) and is_gpu("EGL_EXT_device_drm")
    assert not is_gpu(LLVMPIPE) and not is_gpu("") and not is_gpu("EGL_EXT_device_drm_render_node")


def test_workers_take_the_gpus_in_turn_unless_the_user_chose_one():
    assert worker_devices(5, [0, 1]) == ["0", "1", "0", "1", "0"]
    assert worker_devices(3, [1, 2, 3]) == ["1", "2", "3"]
    assert worker_devices(3, [0]) == [None, None, None]  # one GPU: EGL's default
    assert worker_devices(3, []) == [None, None, None]
    assert worker_devices(4, [0, 1], preset="1") == [None] * 4  # EGL_DEVICE_ID set: left alone


def test_egl_device_sets_and_restores_the_variable(monkeypatch):
    monkeypatch.setenv("EGL_DEVICE_ID", "7")
    with egl_device("2"):
        assert os.environ["EGL_DEVICE_ID"] == "2"
    assert os.environ["EGL_DEVICE_ID"] == "7"
    monkeypatch.delenv("EGL_DEVICE_ID")
    with egl_device("1"):
        assert os.environ["EGL_DEVICE_ID"] == "1"
    assert "EGL_DEVICE_ID" not in os.environ
    with egl_device(None):
        assert "EGL_DEVICE_ID" not in os.environ


def test_no_gpus_without_egl_loaded(monkeypatch):
    monkeypatch.setenv("PYOPENGL_PLATFORM", "osmesa")
    assert gpu_devices() == []


def recording_renderer(scene, timer=None, probe: bool = False):
    """fake_renderer that notes its process's EGL_DEVICE_ID in $SYNTH_TEST_EGL_LOG/<pid>."""
    log = Path(os.environ["SYNTH_TEST_EGL_LOG"])
    (log / str(os.getpid())).write_text(os.environ.get("EGL_DEVICE_ID", "unset"))
    return fake_renderer(scene, timer, probe)


def test_local_workers_are_spread_over_the_gpus(tmp_path, monkeypatch):
    """With two GPUs reported, the parent keeps EGL's default and workers 1, 2, 3 get GPUs 1, 0, 1."""
    monkeypatch.setattr(parallel, "gpu_devices", lambda: [0, 1])
    monkeypatch.delenv("EGL_DEVICE_ID", raising=False)
    monkeypatch.setenv("SYNTH_TEST_EGL_LOG", str(tmp_path))
    cfg = load_config(None, [{"frames": 8, "seed": 1, "out": str(tmp_path / "out"), "texture": {
        "height_px": 64, "width_px": 128}}])
    render_sequence(cfg, progress=False, workers=4, renderer_factory=recording_renderer)
    seen = sorted((tmp_path / name).read_text() for name in os.listdir(tmp_path) if name.isdigit())
    assert seen == ["0", "1", "1", "unset"]
    assert "EGL_DEVICE_ID" not in os.environ


@pytest.mark.gl
def test_this_machine_has_no_gpu_egl_device():
    """Mesa llvmpipe only: nothing to spread over (EGL loaded as a render would)."""
    from synth.render.gl_platform import select_platform

    select_platform("egl")
    import pyrender  # noqa: F401 - loads OpenGL for EGL

    assert gpu_devices() == []
