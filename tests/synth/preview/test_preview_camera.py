"""synth preview uses the camera stored in meta.json, not the preset named in its config block:
the output of `synth augment --resize` previews, and a randomized (jittered) camera is
previewed with its own intrinsics (normals from depth and frustums alike)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

import synth.preview.run as preview_run
import synth.preview.sheet as preview_sheet
from synth.augment import augment_sequence, parse_ops
from synth.cli import main as synth_main
from synth.ground_truth import normals_from_depth
from synth.io.camera_files import camera_from_meta, read_meta_json
from synth.preview import colorize_normals, preview_sequence
from synth.preview.sheet import fit
from synth.resources import load_camera
from synth.sequence import open_sequence
from tests.conftest import render_small

pytest.importorskip("pyvista")


@pytest.fixture
def cameras_used(monkeypatch) -> dict[str, list]:
    """Record the camera of every normals-from-depth call of the contact sheet and of the 3-D view."""
    used: dict[str, list] = {"normals": [], "view3d": []}

    def normals(depth, camera):
        used["normals"].append(camera)
        return normals_from_depth(depth, camera)

    real_render_3d = preview_run.render_3d

    def render_3d(mesh, poses, frame_indices, camera, size, max_faces=150_000):
        used["view3d"].append(camera)
        return real_render_3d(mesh, poses, frame_indices, camera, size, max_faces)

    monkeypatch.setattr(preview_sheet, "normals_from_depth", normals)
    monkeypatch.setattr(preview_run, "render_3d", render_3d)
    return used


def _same_camera(a, b) -> bool:
    return (a.model, a.width, a.height) == (b.model, b.width, b.height) and np.array_equal(a.K, b.K)


def _small_mesh(seq: Path) -> trimesh.Trimesh:
    """A sphere around the camera path (instead of rebuilding the organ)."""
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    sphere.apply_translation(open_sequence(seq).poses[:, :3, 3].mean(axis=0))
    return sphere


def test_preview_of_a_resized_augmented_sequence(small_sequence, tmp_path, cameras_used, capsys):
    aug = augment_sequence(small_sequence, tmp_path / "aug", parse_ops(["--resize", "200"]), progress=False)
    png = tmp_path / "aug.png"
    # The reported failure: "depth must be (H, W) = (320, 320) like the camera, got (200, 200)".
    assert synth_main(["preview", str(aug), "--out", str(png), "--frames", "2", "--tile", "64"]) == 0
    assert capsys.readouterr().out.split() == [str(png)]
    stored = camera_from_meta(read_meta_json(aug / "meta.json"))
    assert (stored.width, stored.height) == (200, 200)
    assert len(cameras_used["normals"]) == 2 and len(cameras_used["view3d"]) == 1
    assert all(_same_camera(c, stored) for c in cameras_used["normals"] + cameras_used["view3d"])
    # The normals panel shows the normals from the depth through the resized camera (tile 64 px:
    # header 26 + label 20 px down, third column at 14 + 6 + 2 x (64 + 6) px).
    seq = open_sequence(aug)
    sheet = preview_sheet.contact_sheet(seq, [0], tile=64)
    normals_tile = sheet[26 + 20:26 + 20 + 64, 14 + 6 + 2 * 70:14 + 6 + 2 * 70 + 64]
    expected = fit(colorize_normals(*normals_from_depth(seq.depth(0), stored)), 64)
    assert normals_tile.std() > 10 and np.array_equal(normals_tile, expected)


@pytest.mark.gl
def test_preview_of_a_randomized_camera_uses_the_stored_intrinsics(tmp_path, cameras_used):
    assert render_small(tmp_path, frames=2, extra=["--set", "randomize.enabled=true", "--workers", "1"]) == 0
    seq = next(p for p in tmp_path.iterdir() if p.is_dir())
    meta = read_meta_json(seq / "meta.json")
    stored, preset = camera_from_meta(meta), load_camera(meta["config"]["camera"])
    assert not np.allclose(stored.K, preset.K)  # the jitter moved the intrinsics
    out = preview_sequence(seq, tmp_path / "p.png", mesh=_small_mesh(seq), frames=2, tile=64)
    assert out.is_file()
    assert cameras_used["normals"] and cameras_used["view3d"]
    assert all(_same_camera(c, stored) for c in cameras_used["normals"] + cameras_used["view3d"])
