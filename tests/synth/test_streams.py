"""Polyps with their masks, and the PillCam two-camera rig."""

from pathlib import Path

import numpy as np
import pytest

from synth.config import config_from_dict
from synth.geometry.transforms import invert_pose
from synth.io.camera_files import camera_from_meta, read_meta_json
from synth.io.images import read_depth_exr, read_mask_png
from synth.io.poses import read_vrcaps_csv
from synth.resources import load_rig
from synth.scene import build_scene
from tests.conftest import render_small
from tests.synth.render.test_render import _ray_triangle_depth

pytestmark = pytest.mark.gl


def test_polyp_masks_mark_the_polyp_surfaces(tmp_path):
    assert render_small(tmp_path, frames=3, seed=5, extra=["--set", "polyps.count=60", "--workers", "1"]) == 0
    seq = tmp_path / "colon_mirocam_seed0005"
    meta = read_meta_json(seq / "meta.json")
    assert len(meta["polyps"]) == 60 and {p["kind"] for p in meta["polyps"]} == {"sessile", "pedunculated"}
    scene = build_scene(config_from_dict(meta["config"]))
    cam = camera_from_meta(meta)
    _, poses = read_vrcaps_csv(seq / "Poses" / "colon_position_rotation.csv")
    polyp_tris = np.concatenate([p.mesh.vertices[p.mesh.faces] for p in scene.polyps]).astype(np.float64)
    total = 0
    for i in range(3):
        mask = read_mask_png(seq / "Masks" / f"mask_{i:06d}.png")
        depth = read_depth_exr(seq / "Pixelwise Depths" / f"depth_{i:06d}.exr")
        assert mask.shape == depth.shape and not mask[depth == 0].any()
        total += mask.sum()
        if mask.sum() < 20:
            continue
        rng = np.random.default_rng(i)
        pix = np.argwhere(mask)[:, ::-1]
        uv = pix[rng.choice(len(pix), 20, replace=False)].astype(float)
        pts, _ = cam.unproject(uv, np.ones(len(uv)))
        dirs = pts @ poses[i][:3, :3].T
        t = _ray_triangle_depth(poses[i][:3, 3], dirs, polyp_tris)
        d = depth[uv[:, 1].astype(int), uv[:, 0].astype(int)]
        hit = np.isfinite(t)
        # Mask pixels see a polyp: the polyp surface along the ray is the rendered depth.
        assert hit.mean() >= 0.9 and np.median(np.abs(t[hit] - d[hit]) / d[hit]) < 0.01
    assert total > 50  # polyps were in view


def test_pillcam_rig_writes_two_synchronized_streams(tmp_path):
    assert render_small(tmp_path, frames=3, extra=["--camera", "pillcam-fisheye", "--workers", "2"]) == 0
    front = tmp_path / "colon_pillcam-fisheye_seed0003"
    back = front / "BackCamera"
    rig = load_rig("pillcam-fisheye")
    mf, mb = read_meta_json(front / "meta.json"), read_meta_json(back / "meta.json")
    assert mf["status"] == mb["status"] == "complete"
    assert mf["camera"]["preset"] == "pillcam-fisheye" and mb["camera"]["preset"] == "pillcam-fisheye-cam2"
    assert mf["rig"]["stream"] == "front" and mb["rig"]["stream"] == "back"
    tf, pf = read_vrcaps_csv(front / "Poses" / "colon_position_rotation.csv")
    tb, pb = read_vrcaps_csv(back / "Poses" / "colon_position_rotation.csv")
    np.testing.assert_allclose(tf, tb)
    # Same capsule: back pose = front pose * (capsule->front)^-1 * (capsule->back).
    np.testing.assert_allclose(pb, pf @ invert_pose(rig.front_offset) @ rig.back_offset, atol=1e-6)
    # The cameras look in opposite directions, baseline apart.
    assert np.allclose(np.sum(pf[:, :3, 2] * pb[:, :3, 2], axis=1), -1.0, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(pf[:, :3, 3] - pb[:, :3, 3], axis=1), rig.baseline_m, atol=1e-6)
    for d in (front, back):
        assert len(list(Path(d, "Frames").glob("*.png"))) == 3
        depth = read_depth_exr(d / "Pixelwise Depths" / "depth_000001.exr")
        assert (depth[camera_from_meta(read_meta_json(d / "meta.json")).valid_pixels()] > 0).mean() > 0.99


def test_effects_touch_rgb_only_and_stay_deterministic_across_workers(small_sequence, tmp_path):
    from synth.io.images import read_rgb_png

    a, b = tmp_path / "a", tmp_path / "b"
    assert render_small(a, extra=["--effects", "realistic", "--workers", "1"]) == 0
    assert render_small(b, extra=["--effects", "realistic", "--workers", "2"]) == 0
    name = small_sequence.name
    for i in range(4):
        d0 = read_depth_exr(small_sequence / "Pixelwise Depths" / f"depth_{i:06d}.exr")
        d1 = read_depth_exr(a / name / "Pixelwise Depths" / f"depth_{i:06d}.exr")
        np.testing.assert_array_equal(d0, d1)  # depth exact: effects touch RGB only
        plain = read_rgb_png(small_sequence / "Frames" / f"image_{i:06d}.png")
        rgb1 = read_rgb_png(a / name / "Frames" / f"image_{i:06d}.png")
        rgb2 = read_rgb_png(b / name / "Frames" / f"image_{i:06d}.png")
        np.testing.assert_array_equal(rgb1, rgb2)  # per-frame randomness: any worker split
        assert np.abs(rgb1.astype(int) - plain).mean() > 2.0
        assert not rgb1[d1 == 0].any()  # black outside the image circle after every effect
    meta = read_meta_json(a / name / "meta.json")
    assert meta["config"]["effects"]["noise"]["enabled"] is True
