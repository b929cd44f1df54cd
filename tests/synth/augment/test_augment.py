"""`synth augment` (synth.augment) on a small rendered sequence."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from synth.augment import (
    AugmentOps,
    BlurOp,
    add_augment_arguments,
    augment_sequence,
    parse_ops,
    resize_intrinsics,
    run_augment,
)
from synth.errors import ConfigError, UserError
from synth.io.camera_files import camera_from_meta, read_cam_txt, read_meta_json
from synth.io.images import read_depth_exr, read_depth_png16, read_rgb_png
from synth.io.poses import read_tum, read_vrcaps_csv
from synth.sequence import SequenceLayout


def _layout(root: Path) -> SequenceLayout:
    return SequenceLayout(root, read_meta_json(root / "meta.json")["organ"])


def _check_consistent(root: Path) -> dict:
    """The files of a sequence agree with its meta.json."""
    meta = read_meta_json(root / "meta.json")
    lay = _layout(root)
    assert meta["status"] == "complete"
    np.testing.assert_allclose(read_cam_txt(lay.cam_txt), meta["camera"]["K"], rtol=1e-8)
    for i in range(meta["frames"]):
        rgb = read_rgb_png(lay.rgb(i))
        exr = read_depth_exr(lay.depth_exr(i))
        png = read_depth_png16(lay.depth_png(i), meta["depth_png"]["unit_m"])
        assert rgb.shape == (meta["camera"]["height"], meta["camera"]["width"], 3) and exr.shape == rgb.shape[:2]
        assert np.abs(png - exr).max() <= meta["depth_png"]["unit_m"] / 2 + 1e-7
    assert not lay.rgb(meta["frames"]).exists()
    times, _ = read_vrcaps_csv(lay.poses_csv)
    np.testing.assert_allclose(times, np.arange(meta["frames"]) / meta["camera"]["fps"], atol=1e-6)
    assert not list(root.rglob(".tmp-*"))
    return meta


def test_parse_ops():
    ops = parse_ops(["--resize", "200", "--blur=7,20,5", "--fisheye", "0.85", "--vignette", "0.6",
                     "--dof", "0.007,0.02", "--fps", "1"])
    assert ops.resize == (200, None) and ops.blur == BlurOp(7, 20.0, 5) and ops.fisheye == 0.85
    assert ops.requested == ("fps", "fisheye", "resize", "vignette", "dof", "blur")
    assert parse_ops(["--resize", "160x120"]).resize == (160, 120)
    assert parse_ops(["--blur", "5"]).blur == BlurOp(5, 0.0, 1)
    for bad in (["--blur", "6"], ["--blur", "7,-1"], ["--resize", "0"], ["--resize", "abc"], ["--fisheye", "1.5"],
                ["--fisheye", "0"], ["--vignette", "0"], ["--dof", "0.02,0.01"], ["--dof", "0.01"], ["--fps", "-3"],
                ["--sharpen", "1"], ["--fps"], ["--fps", "1", "--fps", "1"]):
        with pytest.raises(ConfigError) as err:
            parse_ops(bad)
        assert "\n" not in str(err.value)


def test_resize_rescales_intrinsics_exactly(small_sequence, tmp_path):
    out = augment_sequence(small_sequence, tmp_path / "r", parse_ops(["--resize", "200"]), progress=False)
    src_meta, meta = read_meta_json(small_sequence / "meta.json"), _check_consistent(out)
    s = 200 / 320
    K0 = np.array(src_meta["camera"]["K"])
    np.testing.assert_allclose(meta["camera"]["K"], resize_intrinsics(K0, s, s), rtol=1e-12)
    assert meta["camera"]["K"][0][0] == pytest.approx(K0[0, 0] * s, rel=1e-12)
    assert meta["camera"]["K"][0][2] == pytest.approx((K0[0, 2] + 0.5) * s - 0.5, rel=1e-12)
    assert (meta["camera"]["width"], meta["camera"]["height"]) == (200, 200)
    src_cam, new_cam = camera_from_meta(src_meta), camera_from_meta(meta)
    rng = np.random.default_rng(0)
    points = np.column_stack([rng.uniform(-0.01, 0.01, (50, 2)), rng.uniform(0.01, 0.05, 50)])
    uv0, ok0 = src_cam.project(points)
    uv1, ok1 = new_cam.project(points)
    assert ok0.all() and ok1.all()
    np.testing.assert_allclose(uv1, (uv0 + 0.5) * s - 0.5, atol=1e-9)
    # depth values are source values at the pixel that contains each output pixel's centre
    d0 = read_depth_exr(_layout(small_sequence).depth_exr(1))
    d1 = read_depth_exr(_layout(out).depth_exr(1))
    idx = np.minimum(((np.arange(200) + 0.5) / s).astype(int), 319)
    assert np.array_equal(d1, d0[np.ix_(idx, idx)])
    assert meta["augmentation"]["ops"] == [{"op": "resize", "width": 200, "height": 200, "scale_x": s, "scale_y": s}]
    assert meta["augmentation"]["source"]["path"] == str(small_sequence.resolve())
    # anisotropic size: K per axis
    out2 = augment_sequence(small_sequence, tmp_path / "r2", parse_ops(["--resize", "160x120"]), progress=False)
    K2 = np.array(_check_consistent(out2)["camera"]["K"])
    np.testing.assert_allclose(K2, resize_intrinsics(K0, 0.5, 0.375), rtol=1e-12)
    assert K2[1, 1] == pytest.approx(K0[1, 1] * 0.375) and K2[0, 0] == pytest.approx(K0[0, 0] * 0.5)


def test_fps_keeps_poses_aligned(small_sequence, tmp_path):
    src = _layout(small_sequence)
    t0, p0 = read_vrcaps_csv(src.poses_csv)
    src_fps = read_meta_json(src.meta)["camera"]["fps"]
    assert src_fps == 3.0
    for fps, k in ((1.0, 3), (1.5, 2)):
        out = augment_sequence(small_sequence, tmp_path / f"fps{k}", parse_ops(["--fps", str(fps)]), progress=False)
        meta = _check_consistent(out)
        lay = _layout(out)
        keep = list(range(0, 4, k))
        assert meta["frames"] == len(keep) and meta["camera"]["fps"] == fps
        t1, p1 = read_vrcaps_csv(lay.poses_csv)
        tt, pt = read_tum(lay.tum)
        np.testing.assert_array_equal(p1, p0[keep])
        np.testing.assert_array_equal(pt, p0[keep])
        np.testing.assert_allclose(t1, np.arange(len(keep)) / fps, atol=1e-6)
        np.testing.assert_allclose(tt, np.arange(len(keep)) / fps, atol=1e-6)
        for i, j in enumerate(keep):  # nothing else changed: files copied byte for byte
            assert lay.rgb(i).read_bytes() == src.rgb(j).read_bytes()
            assert lay.depth_exr(i).read_bytes() == src.depth_exr(j).read_bytes()
            assert lay.depth_png(i).read_bytes() == src.depth_png(j).read_bytes()
        assert meta["augmentation"]["ops"][0]["keep_every"] == k
    with pytest.raises(ConfigError, match=r"allowed: 3, 1\.5, 1, 0\.75"):
        augment_sequence(small_sequence, tmp_path / "bad", parse_ops(["--fps", "2"]), progress=False)
    assert not (tmp_path / "bad").exists()


def test_fisheye_depth_aligned_and_model_consistent(small_sequence, tmp_path):
    out = augment_sequence(small_sequence, tmp_path / "f", parse_ops(["--fisheye", "0.85"]), progress=False)
    src_meta, meta = read_meta_json(small_sequence / "meta.json"), _check_consistent(out)
    src_cam, new_cam = camera_from_meta(src_meta), camera_from_meta(meta)
    assert new_cam.distortion.k1 < src_cam.distortion.k1 and new_cam.distortion.k2 == src_cam.distortion.k2
    op = meta["augmentation"]["ops"][0]
    assert op["op"] == "fisheye" and op["focal_scale"] > 1.2 and op["valid_fraction"] > 0.99
    assert new_cam.fx == pytest.approx(src_cam.fx * op["focal_scale"])
    assert (new_cam.cx, new_cam.cy) == (src_cam.cx, src_cam.cy)
    d0 = read_depth_exr(_layout(small_sequence).depth_exr(2))
    d1 = read_depth_exr(_layout(out).depth_exr(2))
    rgb1 = read_rgb_png(_layout(out).rgb(2))
    uv = new_cam.pixel_grid()[::7, ::7].reshape(-1, 2)
    depth = d1[::7, ::7].reshape(-1)
    sel = depth > 0
    assert sel.mean() > 0.95
    points, ok = new_cam.unproject(uv[sel], depth[sel])
    assert ok.all()
    uv_src, ok_src = src_cam.project(points)
    assert ok_src.all()
    iu, iv = np.floor(uv_src + 0.5).astype(int).T
    assert np.array_equal(d0[iv, iu], depth[sel])  # nearest source pixel, exact value
    back, ok_back = new_cam.project(points)
    assert ok_back.all()
    np.testing.assert_allclose(back, uv[sel], atol=1e-6)
    assert not rgb1[d1 == 0].any()  # no surface (outside the source's image circle): black
    with pytest.raises(ConfigError):
        augment_sequence(small_sequence, tmp_path / "f", parse_ops(["--fisheye", "0.5"]), progress=False)  # not empty
    augment_sequence(small_sequence, tmp_path / "f", parse_ops(["--fisheye", "0.5"]), overwrite=True, progress=False)
    assert read_meta_json(tmp_path / "f" / "meta.json")["augmentation"]["ops"][0]["strength"] == 0.5


def test_lens_ops_keep_depth_exact_via_cli_wrapper(small_sequence, tmp_path):
    parser = argparse.ArgumentParser()
    add_augment_arguments(parser)
    args = parser.parse_args([str(small_sequence), "--out", str(tmp_path / "lens"), "--vignette", "0.6",
                              "--dof", "0.007,0.02", "--blur", "5,1.5", "--no-progress"])
    out = run_augment(args)
    meta = _check_consistent(out)
    src, lay = _layout(small_sequence), _layout(out)
    assert meta["camera"] == read_meta_json(src.meta)["camera"]
    assert [o["op"] for o in meta["augmentation"]["ops"]] == ["vignette", "dof", "blur"]
    for i in range(4):
        assert lay.depth_exr(i).read_bytes() == src.depth_exr(i).read_bytes()
        assert lay.depth_png(i).read_bytes() == src.depth_png(i).read_bytes()
        a, b = read_rgb_png(src.rgb(i)).astype(float), read_rgb_png(lay.rgb(i)).astype(float)
        assert np.abs(a - b).mean() > 1.0
        outside = (a == 0).all(axis=-1) & (read_depth_exr(src.depth_exr(i)) == 0)
        assert outside.any() and not b[outside].any()  # black outside the image circle stays black


def test_invalid_input_writes_nothing(small_sequence, tmp_path):
    out = tmp_path / "never"
    cases = [
        (small_sequence, AugmentOps()),  # no op
        (small_sequence, AugmentOps(fps=2.0)),
        (small_sequence, AugmentOps(resize=(200, None), fps=0.7)),  # one bad op among good ones
        (tmp_path / "missing", AugmentOps(resize=(100, None))),
        (small_sequence, AugmentOps(blur=BlurOp(5), fisheye=1.0, fps=5.0)),
    ]
    for src, ops in cases:  # a bad op: ConfigError; a missing source: DataError
        with pytest.raises(UserError) as err:
            augment_sequence(src, out, ops, progress=False)
        assert "\n" not in str(err.value)
        assert not out.exists()
    with pytest.raises(ConfigError, match="lies inside the input"):
        augment_sequence(small_sequence, small_sequence / "aug", AugmentOps(resize=(100, None)), progress=False)
    assert not (small_sequence / "aug").exists()
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("keep me")
    with pytest.raises(ConfigError, match="not empty"):
        augment_sequence(small_sequence, busy, AugmentOps(vignette=0.5), progress=False)
    with pytest.raises(ConfigError, match="no meta.json"):
        augment_sequence(small_sequence, busy, AugmentOps(vignette=0.5), overwrite=True, progress=False)
    assert [p.name for p in busy.iterdir()] == ["notes.txt"]
