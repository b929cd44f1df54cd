"""`synth augment` carries the streams by the stream list: normals and masks nearest-remapped
under a geometric op and copied byte for byte otherwise, flow dropped (and listed)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from synth.augment import augment_sequence, parse_ops
from synth.augment.plan import fisheye_camera, fisheye_remap
from synth.config import load_config
from synth.errors import DataError
from synth.io.camera_files import camera_from_meta, read_meta_json
from synth.pipeline import render_sequence
from synth.sequence import STREAMS, open_sequence
from tests.fakes import fake_renderer


@pytest.fixture(scope="module")
def gt_sequence(tmp_path_factory) -> Path:
    """4 frames with every optional stream: EXR depth, normals, flow, scene flow, polyp masks,
    artefact classes."""
    out = tmp_path_factory.mktemp("render_gt")
    cfg = load_config(None, [{"texture": {"height_px": 64, "width_px": 128, "texel_size_m": 0.00256},
                              "output": {"write_normals": True, "write_flow": True, "write_scene_flow": True},
                              "polyps": {"count": 2}, "artefacts": {"lens_fouling": {"enabled": True}},
                              "frames": 4, "seed": 3, "out": str(out)}])
    # the stand-in renderer (no GL): augment's stream handling needs files, not real pixels
    seq = render_sequence(cfg, progress=False, workers=1, renderer_factory=fake_renderer)
    assert set(open_sequence(seq).streams) == {s.name for s in STREAMS}
    return seq


def _raw(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert img is not None, path
    return img


def _check_dropped_flow(out: Path) -> dict:
    meta = read_meta_json(out / "meta.json")
    aug = meta["augmentation"]
    assert "flow" in aug["dropped_files"] and "normals" not in aug["dropped_files"]
    assert "flow" not in meta["files"] and "normals" in meta["files"] and "mask" in meta["files"]
    assert meta["flow_png"] is None and meta["normals_png"] is not None
    assert not (out / "Flow").exists()
    assert open_sequence(out).streams == ("rgb", "depth_png", "depth_exr", "mask", "artefacts", "normals")
    return meta


def test_resize_resamples_normals_and_masks_nearest(gt_sequence, tmp_path):
    out = augment_sequence(gt_sequence, tmp_path / "r", parse_ops(["--resize", "200x160"]), progress=False)
    _check_dropped_flow(out)
    src, new = open_sequence(gt_sequence), open_sequence(out)
    ix = np.minimum(((np.arange(200) + 0.5) * 320 / 200).astype(int), 319)
    iy = np.minimum(((np.arange(160) + 0.5) * 320 / 160).astype(int), 319)
    for i in range(4):
        for name in ("normals", "mask", "artefacts", "depth_png"):
            a, b = _raw(src.path(name, i)), _raw(new.path(name, i))
            assert b.dtype == a.dtype and b.shape[:2] == (160, 200)
            assert np.array_equal(b, a[np.ix_(iy, ix)]), (name, i)  # every value a source value
    normals, valid = new.read("normals", 1)
    assert valid.mean() > 0.5 and np.allclose(np.linalg.norm(normals[valid], axis=-1), 1.0, atol=1e-3)


def test_fisheye_picks_normals_with_the_depth_map(gt_sequence, tmp_path):
    out = augment_sequence(gt_sequence, tmp_path / "f", parse_ops(["--fisheye", "0.7"]), progress=False)
    _check_dropped_flow(out)
    src, new = open_sequence(gt_sequence), open_sequence(out)
    remap = fisheye_remap(src.camera, fisheye_camera(src.camera, 0.7)[0])
    assert camera_from_meta(new.meta).K.tolist() == new.camera.K.tolist()
    for name in ("normals", "mask", "artefacts", "depth_png"):
        a, b = _raw(src.path(name, 2)), _raw(new.path(name, 2))
        valid = remap.valid if a.ndim == 2 else remap.valid[..., None]
        assert np.array_equal(b, np.where(valid, a[remap.index_y, remap.index_x], 0)), name


def test_lens_ops_copy_normals_and_masks_byte_for_byte(gt_sequence, tmp_path):
    out = augment_sequence(gt_sequence, tmp_path / "v", parse_ops(["--vignette", "0.7", "--fps", "1.5"]),
                           progress=False)
    _check_dropped_flow(out)
    src, new = open_sequence(gt_sequence), open_sequence(out)
    assert new.indices == [0, 1]
    for i, j in ((0, 0), (1, 2)):
        for name in ("normals", "mask", "depth_png", "depth_exr"):
            assert new.path(name, i).read_bytes() == src.path(name, j).read_bytes(), (name, i)
        assert new.path("rgb", i).read_bytes() != src.path("rgb", j).read_bytes()


def test_a_missing_normals_file_is_reported_before_writing(gt_sequence, tmp_path):
    import shutil

    seq = tmp_path / gt_sequence.name
    shutil.copytree(gt_sequence, seq)
    (seq / "Normals" / "normal_000003.png").unlink()
    with pytest.raises(DataError, match=r"incomplete: 1 files missing, e\.g\. .*normal_000003\.png") as err:
        augment_sequence(seq, tmp_path / "never", parse_ops(["--resize", "100"]), progress=False)
    assert "\n" not in str(err.value)
    assert not (tmp_path / "never").exists()
