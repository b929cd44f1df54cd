"""The GL device chain in a whole render: files independent of the worker count and of --resume.

In its own module: tests/synth/render/test_device_chain.py holds a GL context for its whole module,
and a render's renderer, when closed, ends the EGL display that context shares.
"""

from __future__ import annotations

import pytest


@pytest.mark.gl
@pytest.mark.slow
def test_gl_backend_files_do_not_depend_on_workers_or_resume(tmp_path):
    """The default look through the GL chain: 1 and 2 workers, and a resumed render, give
    byte-identical frames (the same machine and driver)."""
    import filecmp

    from synth.cli import main as synth_main
    from synth.io.camera_files import read_meta_json

    def render(out, workers: int, *extra: str) -> int:
        return synth_main(["render", "--frames", "8", "--seed", "4", "--out", str(out), "--no-progress",
                           "--set", "texture.height_px=256", "--set", "texture.width_px=512",
                           "--set", "render.effects_backend=gl", "--workers", str(workers), *extra])

    assert render(tmp_path / "one", 1) == 0 and render(tmp_path / "two", 2) == 0
    one, two = tmp_path / "one" / "colon_mirocam_seed0004", tmp_path / "two" / "colon_mirocam_seed0004"
    assert read_meta_json(one / "meta.json")["render"]["effects_backend"] == "gl"
    files = sorted(p.relative_to(one) for p in one.rglob("*") if p.is_file() and p.name != "meta.json")
    assert len([f for f in files if f.parent.name == "Frames"]) == 8
    assert all(filecmp.cmp(one / f, two / f, shallow=False) for f in files)
    for f in [f for f in files if f.parent.name == "Frames"][2:5]:  # lose three frames, then resume
        (one / f).unlink()
    assert render(tmp_path / "one", 1, "--resume") == 0
    assert all(filecmp.cmp(one / f, two / f, shallow=False) for f in files)
