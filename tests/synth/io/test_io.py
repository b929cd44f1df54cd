import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from synth.io.atomic import atomic_write, atomic_write_bytes
from synth.io.camera_files import read_cam_txt, write_cam_txt
from synth.io.images import (
    quantize_depth,
    read_depth_exr,
    read_depth_png16,
    read_rgb_png,
    write_depth_exr,
    write_depth_png16,
    write_rgb_png,
)
from synth.io.poses import VRCAPS_HEADER, read_tum, read_vrcaps_csv, write_tum, write_vrcaps_csv


def test_rgb_png_round_trip(tmp_path):
    rgb = np.random.default_rng(0).integers(0, 256, (20, 30, 3), dtype=np.uint8)
    write_rgb_png(tmp_path / "a.png", rgb)
    np.testing.assert_array_equal(read_rgb_png(tmp_path / "a.png"), rgb)
    with pytest.raises(ValueError):
        write_rgb_png(tmp_path / "b.png", rgb.astype(np.float32))
    assert not (tmp_path / "b.png").exists()


def test_depth_png16_quantisation_zero_and_saturation(tmp_path):
    rng = np.random.default_rng(1)
    depth = rng.uniform(0.001, 0.6, (16, 16)).astype(np.float32)
    depth[0, 0] = 0.0
    depth[0, 1] = 2.0  # beyond 65535 * unit
    write_depth_png16(tmp_path / "d.png", depth, 1e-5)
    back = read_depth_png16(tmp_path / "d.png", 1e-5)
    assert back[0, 0] == 0
    assert back[0, 1] == pytest.approx(0.65535, abs=1e-6)
    inside = (depth > 0) & (depth < 0.65)
    assert np.abs(back[inside] - depth[inside]).max() <= 0.5e-5 + 1e-7
    with pytest.raises(ValueError):
        write_depth_png16(tmp_path / "e.png", -depth, 1e-5)


@pytest.mark.parametrize("unit_m", [1e-5, 3e-5, 1e-4])
def test_quantize_depth_matches_the_definition(unit_m):
    """Round half to even in float64, saturate at 65535, a surface nearer than unit/2 is 1 (never 0)."""
    rng = np.random.default_rng(4)
    depth = rng.uniform(0, 70000 * unit_m, (40, 50)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.2] = 0.0
    depth[0, :10] = np.float32(unit_m) * np.array([0.1, 0.49, 0.5, 0.51, 1.5, 2.5, 65534.5, 65535.4, 65535.6, 1e6],
                                                  dtype=np.float32)
    expected = np.round(depth.astype(np.float64) / unit_m)
    expected = np.where((depth > 0) & (expected < 1), 1, expected)
    expected = np.clip(expected, 0, 65535).astype(np.uint16)
    got = quantize_depth(depth, unit_m)
    assert got.dtype == np.uint16
    np.testing.assert_array_equal(got, expected)
    assert np.all(got[depth > 0] >= 1) and np.all(got[depth == 0] == 0)


def test_depth_exr_exact(tmp_path):
    depth = np.random.default_rng(2).uniform(0, 1, (12, 9)).astype(np.float32)
    write_depth_exr(tmp_path / "d.exr", depth)
    np.testing.assert_array_equal(read_depth_exr(tmp_path / "d.exr"), depth)
    with pytest.raises(ValueError):
        write_depth_exr(tmp_path / "n.exr", np.full((2, 2), np.nan, np.float32))


def random_poses(n, seed=0):
    rng = np.random.default_rng(seed)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    poses[:, :3, 3] = rng.normal(0, 0.1, (n, 3))
    return np.arange(n) / 3.0, poses


def test_vrcaps_csv_round_trip_one_row_per_frame(tmp_path):
    times, poses = random_poses(25)
    write_vrcaps_csv(tmp_path / "p.csv", times, poses)
    lines = (tmp_path / "p.csv").read_text().splitlines()
    assert lines[0] == VRCAPS_HEADER and len(lines) == 26
    t2, p2 = read_vrcaps_csv(tmp_path / "p.csv")
    np.testing.assert_allclose(t2, times, atol=1e-6)
    np.testing.assert_allclose(p2, poses, atol=1e-8)
    # Rotations differ row to row (a VR-Caps complaint was identical rotations).
    assert len({line.split(",")[3] for line in lines[1:]}) > 20


def test_tum_round_trip_and_evo_layout(tmp_path):
    times, poses = random_poses(10, seed=3)
    write_tum(tmp_path / "t.txt", times, poses)
    t2, p2 = read_tum(tmp_path / "t.txt")
    np.testing.assert_allclose(p2, poses, atol=1e-8)
    first = (tmp_path / "t.txt").read_text().splitlines()[1].split()
    assert len(first) == 8 and float(first[0]) == 0.0


def test_cam_txt_round_trip(tmp_path):
    K = np.array([[156.0418, 0, 178.5604], [0, 155.7529, 181.8043], [0, 0, 1]])
    write_cam_txt(tmp_path / "cam.txt", K)
    np.testing.assert_allclose(read_cam_txt(tmp_path / "cam.txt"), K)
    assert len((tmp_path / "cam.txt").read_text().split()) == 9


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    def broken(p):
        p.write_text("partial")
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        atomic_write(tmp_path / "x.txt", broken)
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_bytes_replaces_and_cleans_up(tmp_path):
    target = tmp_path / "f.png"
    atomic_write_bytes(target, b"old")
    atomic_write_bytes(target, b"new" * 100_000)
    assert target.read_bytes() == b"new" * 100_000
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "inside").write_text("x")
    with pytest.raises(OSError):
        atomic_write_bytes(tmp_path / "d", b"data")  # cannot replace a non-empty directory
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d", "f.png"]
