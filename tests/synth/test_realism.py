"""synth.realism (content mask, pixel statistics, set distance) and benchmarks/realism.py, on small generated frames."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from synth import realism
from tests.paths import REPO

REPO = REPO
REFERENCE_DIR = REPO.parent / "shared" / "reference_frames"
HAVE_REFERENCE = all((REFERENCE_DIR / f).is_file() for fs in realism.TISSUE_REFERENCE_SETS.values() for f in fs)


def _disc_frame(size: int = 96, radius: float = 40.0, seed: int = 0, base: tuple[int, int, int] = (170, 110, 95),
                noise: float = 12.0) -> np.ndarray:
    """(size, size, 3) uint8 RGB: textured tissue-like colour inside a centred disc, black outside."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:size, 0:size]
    c = (size - 1) / 2
    shade = 0.75 + 0.25 * np.cos(xx / 7.0 + seed) * np.sin(yy / 5.0)
    img = np.asarray(base, float)[None, None, :] * shade[..., None] + rng.normal(0, noise, (size, size, 3))
    img[(xx - c) ** 2 + (yy - c) ** 2 > radius**2] = 0
    return np.clip(img, 0, 255).astype(np.uint8)


def _frames(n: int = 3, seed: int = 0, **kw) -> list[np.ndarray]:
    return [_disc_frame(seed=seed + i, **kw) for i in range(n)]


def _brighten(rgb: np.ndarray, delta: int) -> np.ndarray:
    out = np.clip(rgb.astype(int) + delta, 0, 255).astype(np.uint8)
    out[rgb.max(axis=2) == 0] = 0
    return out


def test_distance_to_itself_is_zero():
    stats = realism.set_statistics(_frames())
    d = realism.set_distance(stats, stats)
    assert d["mean"] == 0.0
    assert all(d[c] == 0.0 and d["raw"][c] == 0.0 for c in realism.CHANNELS)


def test_distance_is_symmetric_and_scaled():
    a = realism.set_statistics(_frames(seed=0))
    b = realism.set_statistics(_frames(seed=10, base=(150, 120, 110), noise=20.0))
    scale = {"L": 2.0, "a": 3.0, "b": 4.0, "log_grad": 0.5}
    ab, ba = realism.set_distance(a, b, scale), realism.set_distance(b, a, scale)
    for c in realism.CHANNELS:
        assert ab[c] == pytest.approx(ba[c], rel=1e-9, abs=1e-12)
        assert ab[c] == pytest.approx(ab["raw"][c] / scale[c])
    assert ab["mean"] == pytest.approx(np.mean([ab[c] for c in realism.CHANNELS]))
    assert ab["mean"] > 0


def test_brightened_copy_is_farther():
    frames = _frames()
    base = realism.set_statistics(frames)
    d = [realism.set_distance(base, realism.set_statistics([_brighten(f, k) for f in frames]))
         for k in (0, 10, 30)]
    assert d[0]["mean"] == 0.0
    assert 0 < d[1]["L"] < d[2]["L"]
    assert 0 < d[1]["mean"] < d[2]["mean"]


def test_content_mask_keeps_inner_dark_hole_and_drops_corners():
    size, c = 120, 59.5
    img = _disc_frame(size, radius=55.0)
    yy, xx = np.mgrid[0:size, 0:size]
    hole = (xx - 70) ** 2 + (yy - 50) ** 2 <= 12**2  # dark lumen inside the circle
    img[hole] = 0
    img[2:10, 2:10] = 255  # a label on the black background, in a corner
    mask = realism.content_mask(img)
    assert mask[hole].all()
    r = np.hypot(xx - c, yy - c)
    assert not mask[r > 55].any()  # corners and the label excluded
    assert mask[r < 55 - realism.CONTENT_ERODE_PX - 1.5].all()  # all of the disc but the eroded rim
    assert not mask[(r > 55 - realism.CONTENT_ERODE_PX + 1) & ~hole].any()


def test_content_mask_drops_a_label_on_black_inside_the_hull():
    size, c = 120, 59.5
    img = _disc_frame(size, radius=50.0)
    yy, xx = np.mgrid[0:size, 0:size]
    notch = (xx < 50) & (yy < 50) & (np.hypot(xx - c, yy - c) > 15)
    img[notch] = 0  # true black reaching into the circle: its outer part lies inside the convex hull
    img[30:38, 30:38] = 255  # a figure label there (on black, inside the hull)
    mask = realism.content_mask(img)
    assert not mask[30:38, 30:38].any()
    assert mask[55:65, 55:65].all() and mask[(xx + yy > 75) & notch].any()  # the rest of the bay stays


def test_content_mask_keeps_a_dark_bay_reaching_the_rim():
    size, c = 120, 59.5
    img = _disc_frame(size, radius=55.0)
    yy, xx = np.mgrid[0:size, 0:size]
    r = np.hypot(xx - c, yy - c)
    bay = (np.abs(xx - c) < 10) & (yy < c) & (r <= 55)  # dark wedge from the centre to the rim
    img[bay] = 4
    img[18:26, 56:64] = 250  # a highlight in the dark region (not on true black)
    mask = realism.content_mask(img)
    assert mask[(r < 45) & bay].all()
    assert mask[18:26, 56:64].all()


def test_content_mask_with_known_circle_and_black_frame():
    img = _disc_frame(64, radius=25.0)
    mask = realism.content_mask(img, (31.5, 31.5, 25.0), erode_px=0)
    yy, xx = np.mgrid[0:64, 0:64]
    assert np.array_equal(mask, np.hypot(xx - 31.5, yy - 31.5) <= 25.0)
    assert not realism.content_mask(np.zeros((32, 32, 3), np.uint8)).any()
    with pytest.raises(ValueError, match="without content"):
        realism.set_distance(realism.set_statistics([np.zeros((32, 32, 3), np.uint8)]),
                             realism.set_statistics(_frames(1)))


def test_statistics_ignore_pixels_outside_the_mask():
    img = _disc_frame(96, radius=40.0)
    mask = realism.content_mask(img)
    s = realism.frame_statistics(img, mask)
    assert all(v.shape == (mask.sum(),) for v in s.values())
    rng = np.random.default_rng(1)
    noisy = img.copy()
    outside = ~mask
    noisy[outside] = rng.integers(0, 256, (outside.sum(), 3), dtype=np.uint8)
    t = realism.frame_statistics(noisy, mask)
    for c in ("L", "a", "b"):
        assert np.array_equal(s[c], t[c])
    # the gradient at a mask pixel reads its 3x3 neighbourhood: pixels 2+ px away do not count
    far = ~cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    noisy = img.copy()
    noisy[far] = rng.integers(0, 256, (far.sum(), 3), dtype=np.uint8)
    assert np.array_equal(s["log_grad"], realism.frame_statistics(noisy, mask)["log_grad"])
    lab = cv2.cvtColor(img, cv2.COLOR_RGB2LAB)
    assert np.array_equal(s["L"], lab[..., 0][mask].astype(np.float32))


def test_log_gradient_formula():
    ramp = np.tile(np.arange(64, dtype=np.uint8)[None, :] * 2, (64, 1))
    rgb = np.repeat(ramp[..., None], 3, axis=2)
    mask = np.zeros((64, 64), bool)
    mask[20:40, 20:40] = True
    s = realism.frame_statistics(rgb, mask)
    L = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB)[..., 0].astype(float) / 255
    slope = (L[30, 31] - L[30, 29]) / 2  # central difference in full-scale L per pixel
    assert np.median(s["log_grad"]) == pytest.approx(np.log10(slope + realism.GRAD_EPS), abs=0.05)
    flat = realism.frame_statistics(np.full((16, 16, 3), 120, np.uint8), np.ones((16, 16), bool))
    assert np.allclose(flat["log_grad"], np.log10(realism.GRAD_EPS))


def test_set_statistics_subsamples_deterministically():
    frames = _frames(4)
    full = realism.set_statistics(frames)
    a = realism.set_statistics(frames, max_samples=1000)
    b = realism.set_statistics(frames, max_samples=1000)
    assert all(a[c].size == 1000 and np.array_equal(a[c], b[c]) for c in realism.CHANNELS)
    assert full["L"].size == sum(realism.content_mask(f).sum() for f in frames)
    s = realism.set_summary(full)
    assert s["pixels"] == full["L"].size and 0 <= s["highlight_fraction"] <= 1
    assert s["median_L"] <= s["p90_L"]


@pytest.mark.skipif(not HAVE_REFERENCE, reason="reference frames not found")
def test_reference_frames_scale_and_masks():
    refs = realism.load_reference_sets(REFERENCE_DIR)
    stats = {}
    for name, frames in refs.items():
        for f in frames:
            mask = realism.content_mask(f)
            assert 0.7 < mask.mean() < 0.9, name  # the image circle, not the black corners
            assert not mask[:12, :12].any()
        stats[name] = realism.set_statistics(frames)
    scale = realism.reference_scale(stats.values())
    for c in realism.CHANNELS:
        assert scale[c] == pytest.approx(realism.DEFAULT_SCALE[c], rel=0.01)


def _write_png(path: Path, rgb: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), np.ascontiguousarray(rgb[..., ::-1]))


def _run_benchmark(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, str(REPO / "benchmarks" / "realism.py"), *args], capture_output=True,
                          text=True, check=False, env=env, cwd=REPO, timeout=120)


def test_benchmark_last_line_is_json(tmp_path):
    if HAVE_REFERENCE:
        ref_dir = REFERENCE_DIR
    else:  # stand-in reference frames with the expected file names
        ref_dir = tmp_path / "ref"
        for i, files in enumerate(realism.TISSUE_REFERENCE_SETS.values()):
            for j, name in enumerate(files):
                _write_png(ref_dir / name, _disc_frame(80, 36.0, seed=10 * i + j, base=(150 + 30 * i, 120, 100)))
    folder = tmp_path / "plain"
    for i in range(5):
        _write_png(folder / f"f{i}.png", _disc_frame(64, 28.0, seed=i))
    seq = tmp_path / "seq"
    for i in range(4):
        _write_png(seq / "Frames" / f"image_{i:06d}.png", _disc_frame(64, 28.0, seed=20 + i))
    (seq / "meta.json").write_text(json.dumps({"camera": {"image_circle": {"cx": 31.5, "cy": 31.5, "radius": 28.0}}}))

    done = _run_benchmark(str(folder), str(seq), "--label", "plain", "seq", "--max-frames", "3",
                          "--reference-dir", str(ref_dir), "--meta-circle")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    refs = list(realism.TISSUE_REFERENCE_SETS)
    assert list(result["reference"]) == refs
    assert len(result["real_vs_real"]) == 3 and set(result["real_level"]) == set(refs)
    assert result["ours"]["plain"]["frames"] == 3 and result["ours"]["plain"]["frames_available"] == 5
    assert result["ours"]["seq"]["mask"] == "meta image_circle"
    for label in ("plain", "seq"):
        assert set(result["ours"][label]["vs_reference"]) == set(refs)
        for d in result["ours"][label]["vs_reference"].values():
            assert d["mean"] > 0 and set(realism.CHANNELS) <= set(d)
    for r in refs:
        level = result["real_level"][r]
        others = [p["mean"] for p in result["real_vs_real"] if r in p["sets"]]
        assert level["mean"] == pytest.approx(np.mean(others), rel=1e-3)
        assert level["max"] == pytest.approx(max(others), rel=1e-3)

    real_only = _run_benchmark("--reference-dir", str(ref_dir))
    assert real_only.returncode == 0, real_only.stderr
    assert json.loads(real_only.stdout.strip().splitlines()[-1])["ours"] == {}
    assert "ours vs real" not in real_only.stdout

    bad = _run_benchmark(str(tmp_path / "missing"), "--reference-dir", str(ref_dir))
    assert bad.returncode != 0 and len(bad.stderr.strip().splitlines()) == 1
