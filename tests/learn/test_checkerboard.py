"""Depth on real checkerboard frames: the board geometry on a rendered board of known pose, the
real MiroCam frames' board poses, and `learn eval --layout checkerboard`."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from learn.checkerboard import PATTERN, SQUARE_M, board_ground_truth, load_board_frames
from synth.geometry.board import board_pose, find_corners, pinhole_board_depth, plane_hits
from synth.resources import load_camera
from tests.paths import REPO

REFERENCE_DIR = REPO.parent / "shared" / "reference_frames"
HAVE_FRAMES = len(list(REFERENCE_DIR.glob("mirocam_checkerboard_*.jpg"))) == 10


def _rotation(rx_deg: float, ry_deg: float) -> np.ndarray:
    return cv2.Rodrigues(np.radians([rx_deg, 0.0, 0.0]))[0] @ cv2.Rodrigues(np.radians([0.0, ry_deg, 0.0]))[0]


def _render_board(camera, R, t, samples: int = 4) -> np.ndarray:
    """8-bit gray frame of the board (black / white squares, white paper around the outer ring)
    through `camera` (its distortion included), supersampled `samples` x `samples` per pixel."""
    h, w = camera.height, camera.width
    acc = np.zeros((h, w))
    offsets = (np.arange(samples) + 0.5) / samples - 0.5
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    for dy in offsets:
        for dx in offsets:
            uv = np.stack([u + dx, v + dy], -1).reshape(-1, 2)
            rays, _ = camera.pixel_rays(uv)
            _, q, front = plane_hits(rays, R, t, SQUARE_M)
            on_board = (q[:, 0] > -1) & (q[:, 0] < PATTERN[0]) & (q[:, 1] > -1) & (q[:, 1] < PATTERN[1])
            black = ((np.floor(q[:, 0]) + np.floor(q[:, 1])) % 2 == 0) & on_board & front
            acc += np.where(black, 0.1, 0.9).reshape(h, w)
    return np.clip(acc / samples**2 * 255, 0, 255).astype(np.uint8)


def test_a_rendered_board_of_known_pose_gives_that_pose_and_its_depth():
    camera = load_camera("mirocam-dataset")
    R = _rotation(20.0, -12.0)
    centre = np.array([(PATTERN[0] - 1) / 2 * SQUARE_M, (PATTERN[1] - 1) / 2 * SQUARE_M, 0.0])
    t = np.array([0.001, -0.0015, 0.016]) - R @ centre  # board centre 16 mm ahead
    gray = _render_board(camera, R, t)
    candidates = find_corners(gray, PATTERN)
    assert candidates
    R_est, t_est, rms = min((board_pose(camera, c, PATTERN, SQUARE_M) for c in candidates), key=lambda p: p[2])
    assert rms < 0.1
    # The corner order of a 7 x 6 board is defined up to a half turn about the board's centre
    # (OpenCV may start at either end), so compare what that leaves alone: the plane's normal
    # and the centre's position.
    angle = np.degrees(np.arccos(min(1.0, abs(float(R_est[:, 2] @ R[:, 2])))))
    assert angle < 0.2 and np.abs((R_est @ centre + t_est) - (R @ centre + t)).max() < 5e-5  # 0.2 deg, 50 um
    # The board depth of the pinhole image: the centre's pixel sees z = 16 mm, and the depth
    # from the recovered pose matches the true one on the board to 0.3%.
    truth = pinhole_board_depth(camera.K, (camera.height, camera.width), R, t, PATTERN, SQUARE_M)
    est = pinhole_board_depth(camera.K, (camera.height, camera.width), R_est, t_est, PATTERN, SQUARE_M)
    c = camera.K @ (R @ centre + t)
    u, v = int(round(c[0] / c[2])), int(round(c[1] / c[2]))
    assert truth[v, u] == pytest.approx(0.016, rel=2e-3)
    both = (truth > 0) & (est > 0)
    assert both.sum() > 0.95 * (truth > 0).sum() > 5000
    assert np.abs(est[both] / truth[both] - 1).max() < 3e-3
    # The plane: depth is 1 / (a u + b v + c) for a pinhole, so 1 / depth is affine in (u, v).
    vv, uu = np.nonzero(truth)
    A = np.stack([uu, vv, np.ones_like(uu)], 1).astype(np.float64)
    coef, *_ = np.linalg.lstsq(A, 1.0 / truth[vv, uu], rcond=None)
    assert np.abs(A @ coef - 1.0 / truth[vv, uu]).max() < 1e-6


@pytest.mark.skipif(not HAVE_FRAMES, reason="reference frames not found")
def test_the_real_mirocam_frames_give_sub_pixel_board_poses():
    frames = load_board_frames(REFERENCE_DIR)
    assert [f.name for f in frames] == [f"mirocam_checkerboard_{i}" for i in range(1, 11)]
    for f in frames:
        assert f.reprojection_px < 1.0, f.name
        assert 0.008 < float(np.linalg.norm(f.t)) < 0.04  # 1-4 cm from the capsule
        gt = board_ground_truth(f, load_camera("mirocam-dataset").K, (160, 160))
        assert (gt > 0).mean() > 0.1 and 0.005 < np.median(gt[gt > 0]) < 0.04


@pytest.mark.skipif(not HAVE_FRAMES, reason="reference frames not found")
def test_learn_eval_scores_depth_on_the_real_boards(tmp_path, capsys):
    from learn.checkpoint import save_checkpoint
    from learn.cli import main as learn_main
    from learn.config import TrainConfig
    from learn.train import build_models

    cfg = TrainConfig(size=(96, 96))
    disp, pose = build_models(cfg)
    save_checkpoint(tmp_path / "m.pt", disp, pose, None, 0, cfg.to_dict(), {})
    code = learn_main(["eval", "--checkpoint", str(tmp_path / "m.pt"), "--data", str(REFERENCE_DIR), "--layout",
                       "checkerboard", "--out", str(tmp_path / "ev"), "--no-progress"])
    assert code == 0
    result = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert len(result["frames"]) == 10 and result["size"] == [96, 96]
    assert all(np.isfinite(r["abs_rel"]) and r["reprojection_px"] < 1 for r in result["frames"].values())
    assert 0 < result["mean"]["constant_abs_rel"] < 0.1  # nearly frontal boards: a flat depth is close
    assert (tmp_path / "ev" / "figures" / "checkerboard_depth.png").is_file()
    assert "does not show" in (tmp_path / "ev" / "report.md").read_text()
    assert json.loads(capsys.readouterr().out)["abs_rel"] == pytest.approx(result["mean"]["abs_rel"])
    code = learn_main(["eval", "--checkpoint", str(tmp_path / "m.pt"), "--data", str(tmp_path), "--layout",
                       "checkerboard", "--out", str(tmp_path / "none")])
    assert code == 2 and "no checkerboard frames" in capsys.readouterr().err
