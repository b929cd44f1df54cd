"""Shared fixtures: one small rendered sequence per test session (CPU, Mesa EGL).

Markers: `gl` (needs an OpenGL context: renders with pyrender, or VTK for the 3-D preview),
`slow` (takes more than about 10 s). `pytest -m "not gl"` runs the pure tests in seconds;
with SYNTH_TESTS_NO_GL=1 any GL context a test opens is an error, which checks the marking.
Tests that use a rendered-sequence fixture are marked `gl` automatically.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from synth.cli import main as synth_main
from synth.errors import GLPlatformError

GL_FIXTURES = {"small_sequence", "small_fisheye_sequence", "small_intestine_sequence", "small_stomach_sequence",
               "experiment_renders"}


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        if GL_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.gl)


if os.environ.get("SYNTH_TESTS_NO_GL"):
    import synth.render.renderer as _renderer_module

    def _no_gl(platform: str, make):
        raise GLPlatformError("SYNTH_TESTS_NO_GL is set: this test needs GL; mark it with @pytest.mark.gl")

    _renderer_module.open_context = _no_gl

# Small but real: default colon and camera, reduced texture and frame count, clean frames (no
# device response: the geometry tests compare pixels; tests/test_light_control.py renders the
# default response and checks it stays deterministic).
SMALL = [
    "--set", "texture.height_px=256", "--set", "texture.width_px=512",
    "--set", "texture.texel_size_m=0.00064",
    "--effects", "none", "--no-progress",
    # the views these tests were built on (the spline model); the motion models have their own
    # tests (tests/synth/test_motion.py) and a capsule-motion case of the warp test
    "--set", "trajectory.model=spline", "--set", "peristalsis.enabled=false",
]


def render_small(out: Path, frames: int = 4, seed: int = 3, extra: list[str] | None = None) -> int:
    args = ["render", "--frames", str(frames), "--seed", str(seed), "--out", str(out), *SMALL]
    return synth_main(args + (extra or []))


@pytest.fixture(scope="session")
def small_sequence(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("render")
    assert render_small(out, extra=["--workers", "2"]) == 0
    return out / "colon_mirocam_seed0003"


@pytest.fixture(scope="session")
def small_fisheye_sequence(tmp_path_factory) -> Path:
    """The same scene seen through the MiroCam fisheye (Kannala-Brandt, cube-face plan)."""
    out = tmp_path_factory.mktemp("render_fisheye")
    assert render_small(out, extra=["--camera", "mirocam-fisheye", "--workers", "1"]) == 0
    return out / "colon_mirocam-fisheye_seed0003"


def _organ_fixture(organ: str, extra: tuple[str, ...] = ()):
    @pytest.fixture(scope="session")
    def fixture(tmp_path_factory) -> Path:
        out = tmp_path_factory.mktemp(f"render_{organ}")
        assert render_small(out, extra=["--organ", organ, "--workers", "1", *extra]) == 0
        return out / f"{organ}_mirocam_seed0003"
    return fixture


small_intestine_sequence = _organ_fixture("small-intestine")
# the stomach's texture as before issue 36's paler in-vivo look: the warp test's photometric check
# needs its contrast (warped / unwarped error 0.87 with the paler default, bound 0.85)
small_stomach_sequence = _organ_fixture("stomach", (
    "--set", "texture.base_color=[0.94, 0.56, 0.44]", "--set", "texture.dark_color=[0.86, 0.38, 0.32]",
    "--set", "texture.pale_color=[0.97, 0.71, 0.6]", "--set", "texture.vessel_color=[0.55, 0.12, 0.14]",
    "--set", "texture.vessel_width_px=5", "--set", "texture.vessel_opacity=0.15",
    "--set", "texture.vessel_density=0.4"))


@pytest.fixture(scope="session")
def small_capsule_sequence(tmp_path_factory) -> Path:
    """The default in-vivo motion (the capsule model) with a burst under way, at PillCam's
    adaptive frame rate, and a peristaltic wall (waves of 1.5 mm for a visible effect) with its
    scene flow: exact ground truth while the capsule and the wall move and frames are unevenly timed."""
    out = tmp_path_factory.mktemp("render_capsule")
    extra = ["--camera", "pillcam", "--workers", "1", "--set", "trajectory.model=capsule",
             "--set", "trajectory.capsule.burst_rate_hz=1.0", "--set", "trajectory.capsule.contraction_rate_hz=0",
             "--set", "trajectory.capsule.burst_speed_mm_s=8", "--set", "peristalsis.enabled=true",
             "--set", "peristalsis.amplitude_mm=1.5", "--set", "peristalsis.rate_hz=0.5",
             "--set", "output.write_scene_flow=true"]
    assert render_small(out, extra=extra) == 0
    return out / "colon_pillcam_seed0003"
