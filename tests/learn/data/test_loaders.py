"""Dataset loaders (EndoSLAM ex-vivo, UnityCam / VR-Caps, SimCol3D) on tiny generated fixtures."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from learn.data.endoslam import ENDOSLAM_CAMERAS, list_endoslam, load_endoslam, read_pose_file
from learn.data.sequence import DataError
from learn.data.simcol import SIMCOL_K, load_simcol
from learn.data.unitycam import load_unitycam, unity_to_opencv_poses
from synth.geometry.transforms import make_pose, matrix_from_quat

S45 = math.sin(math.pi / 4)

# Unity rotation of +90 deg about Unity's y (up) axis: q = (0, sin45, 0, cos45). In Unity
# the camera's forward (+z) turns to world +x, its right (+x) to world -z, its up stays +y.
# In our world (Unity y flipped): right (0,0,-1), down = -up = Unity (0,-1,0) -> ours (0,1,0),
# forward (1,0,0). Columns of the OpenCV camera-to-world rotation are right, down, forward.
Q_YAW90 = (0.0, S45, 0.0, S45)
R_YAW90 = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
# +90 deg about Unity's x axis: q = (sin45, 0, 0, cos45), the camera pitches down. Unity:
# forward -> (0,-1,0), up -> (0,0,1), right stays (1,0,0). Ours: right (1,0,0),
# down = -up -> Unity (0,0,-1) -> ours (0,0,-1), forward -> Unity (0,-1,0) -> ours (0,1,0).
Q_PITCH90 = (S45, 0.0, 0.0, S45)
R_PITCH90 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def _png(path: Path, w: int = 32, h: int = 32, value: int = 0) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), np.full((h, w, 3), value, np.uint8))
    return path


# ---------------------------------------------------------------- Unity conversion


def test_unity_conversion_known_rotations():
    poses = unity_to_opencv_poses(np.array([[1.0, 2.0, 3.0]] * 3), np.array([Q_YAW90, Q_PITCH90, (0, 0, 0, 1)]))
    np.testing.assert_allclose(poses[0][:3, :3], R_YAW90, atol=1e-12)
    np.testing.assert_allclose(poses[1][:3, :3], R_PITCH90, atol=1e-12)
    np.testing.assert_allclose(poses[2][:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(poses[:, :3, 3], [[1.0, -2.0, 3.0]] * 3)
    np.testing.assert_allclose(np.linalg.det(poses[:, :3, :3]), 1.0)
    np.testing.assert_allclose(poses[:, 3], [[0, 0, 0, 1]] * 3)


def test_unity_conversion_maps_points_consistently():
    # A point seen by a Unity camera, expressed in Unity world, must land at the flipped
    # world point when seen by the converted camera in OpenCV axes.
    rng = np.random.default_rng(0)
    q = rng.normal(size=(5, 4))
    p = rng.normal(size=(5, 3))
    poses = unity_to_opencv_poses(p, q)
    flip = np.array([1.0, -1.0, 1.0])
    for i in range(5):
        c_unity = rng.normal(size=3)
        w_unity = matrix_from_quat(q[i]) @ c_unity + p[i]
        c_cv = c_unity * flip
        np.testing.assert_allclose(poses[i][:3, :3] @ c_cv + poses[i][:3, 3], w_unity * flip, atol=1e-12)


# ---------------------------------------------------------------- EndoSLAM

POSES = {  # frame number -> (t in metres, q (x, y, z, w))
    3: ((0.01, 0.02, 0.03), (0.0, 0.0, 0.0, 1.0)),
    7: ((0.04, 0.05, 0.06), (0.0, 0.0, S45, S45)),
    5: ((0.07, 0.08, 0.09), (S45, 0.0, 0.0, S45)),
    11: ((0.10, 0.11, 0.12), (0.0, 0.0, 0.0, 1.0)),  # no image with this number
}


def _trajectory(root: Path, cam: str = "HighCam", organ: str = "Colon-IV", traj: str = "TumorfreeTrajectory_1",
                names: tuple[str, ...] = ("image_0003.png", "image_0005.png", "image_0007.png", "image_0009.png"),
                ) -> Path:
    c = ENDOSLAM_CAMERAS[cam]
    folder = root / "Cameras" / cam / organ / traj
    for name in names:
        _png(folder / "Frames" / name, int(c["width"]), int(c["height"]))
    (folder / "Poses").mkdir(parents=True, exist_ok=True)
    (root / "Cameras" / cam / "Calibration").mkdir(exist_ok=True)
    return folder


def _write_header_csv(path: Path) -> None:
    lines = ["ImageFrame,Pose_Index,trans_x,trans_y,trans_z,quot_x,quot_y,quot_z,quot_w"]
    for i, (f, (t, q)) in enumerate(POSES.items()):
        lines.append(",".join(map(str, [f, i, *t, *q])))
    path.write_text("\n".join(lines) + "\n")


def _check_endoslam(seq, cam: str = "HighCam", hand_eye: np.ndarray | None = None) -> None:
    assert [p.name for p in seq.frames] == ["image_0003.png", "image_0005.png", "image_0007.png"]
    he = np.eye(4) if hand_eye is None else hand_eye
    for pose, f in zip(seq.poses, (3, 5, 7), strict=True):
        t, q = POSES[f]
        np.testing.assert_allclose(pose, make_pose(matrix_from_quat(np.array(q)), np.array(t)) @ he, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(seq.poses[:, :3, :3]), 1.0)
    np.testing.assert_allclose(seq.times, np.array([3, 5, 7]) / ENDOSLAM_CAMERAS[cam]["fps"])


def test_endoslam_csv_with_header(tmp_path):
    folder = _trajectory(tmp_path)
    _write_header_csv(folder / "Poses" / "poses.csv")
    seq = load_endoslam(tmp_path, "HighCam", "Colon-IV", "TumorfreeTrajectory_1")
    _check_endoslam(seq)
    assert seq.depths is None and len(seq) == 3
    assert list_endoslam(tmp_path) == [("HighCam", "Colon-IV", "TumorfreeTrajectory_1")]
    assert list_endoslam(tmp_path / "Cameras") == list_endoslam(tmp_path)


def test_endoslam_header_aliases_case_insensitive(tmp_path):
    folder = _trajectory(tmp_path)
    lines = ["FRAME QX QY QZ QW TX TY TZ"]  # quaternion first, other column order
    for f, (t, q) in POSES.items():
        lines.append(" ".join(map(str, [f, *q, *t])))
    (folder / "Poses" / "p.txt").write_text("\n".join(lines) + "\n")
    _check_endoslam(load_endoslam(tmp_path, "HighCam", "Colon-IV", "TumorfreeTrajectory_1"))


@pytest.mark.parametrize("sep", [" ", ",", "\t"])
def test_endoslam_headerless_txt(tmp_path, sep):
    folder = _trajectory(tmp_path)
    lines = [sep.join(map(str, [f, *t, *q])) for f, (t, q) in POSES.items()]
    (folder / "Poses" / "poses.txt").write_text("\n".join(lines) + "\n")
    _check_endoslam(load_endoslam(tmp_path, "HighCam", "Colon-IV", "TumorfreeTrajectory_1"))


def test_endoslam_xlsx(tmp_path):
    openpyxl = pytest.importorskip("openpyxl")
    folder = _trajectory(tmp_path)
    book = openpyxl.Workbook()
    sheet = book.active
    sheet.append(["ImageFrame", "Pose_Index", "trans_x", "trans_y", "trans_z", "quot_x", "quot_y", "quot_z",
                  "quot_w"])
    for i, (f, (t, q)) in enumerate(POSES.items()):
        sheet.append([f, i, *t, *q])
    book.save(folder / "Poses" / "poses.xlsx")
    _check_endoslam(load_endoslam(tmp_path, "HighCam", "Colon-IV", "TumorfreeTrajectory_1"))


def test_endoslam_xlsx_without_openpyxl(tmp_path, monkeypatch):
    path = tmp_path / "poses.xlsx"
    path.write_bytes(b"PK")
    monkeypatch.setitem(sys.modules, "openpyxl", None)  # makes `import openpyxl` fail
    with pytest.raises(DataError, match=r"poses\.xlsx.*install openpyxl to read \.xlsx pose files"):
        read_pose_file(path)


@pytest.mark.parametrize("cam", list(ENDOSLAM_CAMERAS))
def test_endoslam_intrinsics_from_paper_table(tmp_path, cam):
    table = {  # EndoSLAM paper appendix: fx, fy, skew, cx, cy, k1, k2 (PillCam: Cam1 row)
        "HighCam": (957.4119, 959.3861, 5.6242, 282.1921, 170.7316, 0.2533, -0.2085),
        "LowCam": (816.8598, 814.8223, 0.2072, 308.2864, 158.3971, 0.2345, -0.7908),
        "MiroCam": (156.0418, 155.7529, 0.0, 178.5604, 181.8043, -0.2486, 0.0614),
        "PillCam": (74.2002, 74.4184, 0.0, 129.9724, 129.1209, 0.1994, -0.1279),
    }
    fx, fy, skew, cx, cy, k1, k2 = table[cam]
    folder = _trajectory(tmp_path, cam=cam, organ="Stomach-I")
    _write_header_csv(folder / "Poses" / "poses.csv")
    seq = load_endoslam(tmp_path, cam, "Stomach-I", "TumorfreeTrajectory_1")
    np.testing.assert_allclose(seq.camera.K, [[fx, skew, cx], [0, fy, cy], [0, 0, 1]])
    assert (seq.camera.distortion.k1, seq.camera.distortion.k2) == (k1, k2)
    assert (seq.camera.width, seq.camera.height) == (ENDOSLAM_CAMERAS[cam]["width"], ENDOSLAM_CAMERAS[cam]["height"])
    _check_endoslam(seq, cam)
    assert seq.times[0] == 3 / {"HighCam": 20, "LowCam": 20, "MiroCam": 3, "PillCam": 4}[cam]


def test_endoslam_hand_eye(tmp_path):
    folder = _trajectory(tmp_path)
    _write_header_csv(folder / "Poses" / "poses.csv")
    he = make_pose(matrix_from_quat(np.array([0.1, -0.2, 0.3, 0.9])), np.array([0.005, -0.01, 0.02]))
    seq = load_endoslam(tmp_path, "HighCam", "Colon-IV", "TumorfreeTrajectory_1", hand_eye=he)
    _check_endoslam(seq, hand_eye=he)
    # Frame 3 has identity robot rotation at t3: the camera sits at t3 + hand-eye offset.
    np.testing.assert_allclose(seq.poses[0][:3, 3], np.array(POSES[3][0]) + he[:3, 3])
    with pytest.raises(ValueError, match="hand_eye"):
        load_endoslam(tmp_path, "HighCam", "Colon-IV", "TumorfreeTrajectory_1", hand_eye=np.diag([1, 1, -1, 1.0]))


def test_endoslam_frame_name_styles(tmp_path):
    folder = _trajectory(tmp_path, cam="MiroCam", names=("3.png", "frame5.jpg", "image_007.png"))
    (folder / "Frames" / "notes.txt").write_text("not an image")
    _write_header_csv(folder / "Poses" / "poses.csv")
    seq = load_endoslam(tmp_path, "MiroCam", "Colon-IV", "TumorfreeTrajectory_1")
    assert [p.name for p in seq.frames] == ["3.png", "frame5.jpg", "image_007.png"]


def test_endoslam_frame_size_warning(tmp_path):
    folder = tmp_path / "Cameras" / "PillCam" / "Colon" / "T1"
    for n in (3, 5):
        _png(folder / "Frames" / f"image_{n:04d}.png")  # 32x32, not 256x256
    (folder / "Poses").mkdir()
    _write_header_csv(folder / "Poses" / "poses.csv")
    with pytest.warns(UserWarning, match="32x32"):
        seq = load_endoslam(tmp_path, "PillCam", "Colon", "T1")
    assert (seq.camera.width, seq.camera.height) == (32, 32)


def test_endoslam_errors(tmp_path):
    with pytest.raises(DataError, match=r"HighCam/Colon-IV/T9/Frames: missing"):
        load_endoslam(tmp_path, "HighCam", "Colon-IV", "T9")
    folder = _trajectory(tmp_path, names=("image_0100.png", "image_0101.png", "image_0102.png"))
    pose_file = folder / "Poses" / "poses.csv"
    _write_header_csv(pose_file)
    with pytest.raises(DataError, match=r"poses\.csv: no frame number matches"):
        load_endoslam(tmp_path, "HighCam", "Colon-IV", "TumorfreeTrajectory_1")
    pose_file.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(DataError, match=r"poses\.csv: header .* lacks columns"):
        load_endoslam(tmp_path, "HighCam", "Colon-IV", "TumorfreeTrajectory_1")
    pose_file.write_text("1 2 3 4 5 6 7\n")
    with pytest.raises(DataError, match=r"poses\.csv: headerless rows"):
        load_endoslam(tmp_path, "HighCam", "Colon-IV", "TumorfreeTrajectory_1")
    pose_file.unlink()
    with pytest.raises(DataError, match=r"Poses: no \.csv"):
        load_endoslam(tmp_path, "HighCam", "Colon-IV", "TumorfreeTrajectory_1")
    with pytest.raises(DataError, match="unknown EndoSLAM camera"):
        load_endoslam(tmp_path, "UnityCam", "Colon-IV", "TumorfreeTrajectory_1")


# ---------------------------------------------------------------- UnityCam / VR-Caps


def _unity_folder(root: Path, n_frames: int = 4, rows: list[str] | None = None, depth: bool = True) -> Path:
    folder = root / "Colon"
    for i in range(n_frames):
        _png(folder / "Frames" / f"image_{i:04d}.png")
        if depth:
            d = folder / "Pixelwise Depths" / f"aov_image_{i:04d}.png"
            d.parent.mkdir(parents=True, exist_ok=True)
            assert cv2.imwrite(str(d), np.full((32, 32), 51 * i, np.uint8))
    (folder / "cam.txt").write_text("156.0 0 16.0\n0 155.0 15.5\n0 0 1\n")
    if rows is None:  # 10 ticks: position x = row index, y = 0.5 * row, rotation yaw 90
        rows = [f"{i},{0.5 * i},{2 * i},0,{S45},0,{S45},{0.01 * i}" for i in range(10)] + ["9.5,1.0,0.3"]
    (folder / "Poses").mkdir(parents=True, exist_ok=True)
    (folder / "Poses" / "colon_position_rotation.csv").write_text("tX,tY,tZ,rX,rY,rZ,rW,time(s)\n"
                                                                  + "\n".join(rows) + "\n")
    return folder


def test_unitycam_more_rows_than_frames_and_truncated_row(tmp_path):
    folder = _unity_folder(tmp_path)
    seq = load_unitycam(folder)
    assert [p.name for p in seq.frames] == [f"image_{i:04d}.png" for i in range(4)]
    rows = [round(i * 9 / 3) for i in range(4)]  # 10 complete rows, truncated 11th dropped
    assert rows == [0, 3, 6, 9]
    np.testing.assert_allclose(seq.poses[:, :3, 3], [[r, -0.5 * r, 2 * r] for r in rows])
    np.testing.assert_allclose(seq.times, [0.01 * r for r in rows])
    for pose in seq.poses:
        np.testing.assert_allclose(pose[:3, :3], R_YAW90, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(seq.poses[:, :3, :3]), 1.0)
    np.testing.assert_allclose(seq.camera.K, [[156.0, 0, 16.0], [0, 155.0, 15.5], [0, 0, 1]])
    assert (seq.camera.width, seq.camera.height) == (32, 32)


def test_unitycam_equal_rows_and_pitch(tmp_path):
    rows = [f"0,{i},0,{S45},0,0,{S45},{i / 30}" for i in range(4)]
    seq = load_unitycam(_unity_folder(tmp_path, rows=rows))
    np.testing.assert_allclose(seq.poses[:, :3, 3], [[0, -i, 0] for i in range(4)])
    np.testing.assert_allclose(seq.poses[2][:3, :3], R_PITCH90, atol=1e-12)


def test_unitycam_depth(tmp_path):
    folder = _unity_folder(tmp_path)
    seq = load_unitycam(folder, depth_scale_m=0.1)
    assert [p.name for p in seq.depths] == [f"aov_image_{i:04d}.png" for i in range(4)]
    d = seq.read_depth(seq.depths[2])
    assert d.dtype == np.float32 and d.shape == (32, 32)
    np.testing.assert_allclose(d, 102 / 255 * 0.1, rtol=1e-6)
    unscaled = load_unitycam(folder)
    with pytest.raises(DataError, match=r"aov_image_0001\.png: UnityCam depth has no known unit; pass depth_scale_m"):
        unscaled.read_depth(unscaled.depths[1])
    assert load_unitycam(_unity_folder(tmp_path / "b", depth=False)).depths is None


def test_unitycam_errors(tmp_path):
    with pytest.raises(DataError, match=r"Frames: missing"):
        load_unitycam(tmp_path / "nowhere")
    folder = _unity_folder(tmp_path, rows=["0,0,0,0,0,0,1,0", "1,0,0,0,0,0,1,0.1", "1,0,0"])
    with pytest.raises(DataError, match=r"colon_position_rotation\.csv: 2 pose rows for 4 frames"):
        load_unitycam(folder)
    folder = _unity_folder(tmp_path / "c", rows=["0,0,0,0,0,0,1,0", "bad", "1,0,0,0,0,0,1,0.1"] * 2)
    with pytest.raises(DataError, match=r"colon_position_rotation\.csv: line 3"):
        load_unitycam(folder)
    folder = _unity_folder(tmp_path / "d")
    (folder / "cam.txt").unlink()
    with pytest.raises(DataError, match=r"cam\.txt: missing"):
        load_unitycam(folder)
    assert load_unitycam(folder, K=np.eye(3)).camera.fx == 1.0
    (folder / "meta.json").write_text("{}")
    with pytest.raises(DataError, match=r"meta\.json: a synth sequence"):
        load_unitycam(folder)


# ---------------------------------------------------------------- SimCol3D


def _simcol(root: Path, n: int = 4, size: int = 475) -> Path:
    colon = root / "SyntheticColon_I"
    frames = colon / "Frames_S1"
    for i in range(n):
        _png(frames / f"FrameBuffer_{i:04d}.png", size, size)
        assert cv2.imwrite(str(frames / f"Depth_{i:04d}.png"), np.full((size, size), 16320 * i, np.uint16))
    # cm; yaw 90 about Unity y for every frame but the first
    (colon / "SavedPosition_S1.txt").write_text("".join(f"{i} {2 * i} {-3 * i}\n" for i in range(n)))
    quats = ["0 0 0 1"] + [f"0 {S45} 0 {S45}"] * (n - 1)
    (colon / "SavedRotationQuaternion_S1.txt").write_text("\n".join(quats) + "\n")
    (colon / "cam.txt").write_text("227.60416 227.60416 237.5 237.5\n")
    return frames


def test_simcol(tmp_path):
    seq = load_simcol(_simcol(tmp_path))
    assert [p.name for p in seq.frames] == [f"FrameBuffer_{i:04d}.png" for i in range(4)]
    np.testing.assert_allclose(seq.camera.K, [[227.60416, 0, 237.5], [0, 227.60416, 237.5], [0, 0, 1]])
    np.testing.assert_allclose(seq.camera.K, SIMCOL_K)
    assert (seq.camera.width, seq.camera.height) == (475, 475)
    np.testing.assert_allclose(seq.poses[:, :3, 3], [[0.01 * i, -0.02 * i, -0.03 * i] for i in range(4)])
    np.testing.assert_allclose(seq.poses[0][:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(seq.poses[3][:3, :3], R_YAW90, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(seq.poses[:, :3, :3]), 1.0)
    np.testing.assert_allclose(seq.times, np.arange(4) / 30)
    depths = [seq.read_depth(p) for p in seq.depths]
    assert depths[0].dtype == np.float32
    # Official SimCol3D rule: value / (255 * 256) * 20 cm; 16320 * i -> 0.05 * i m.
    for i, d in enumerate(depths):
        np.testing.assert_allclose(d, 0.05 * i, rtol=1e-6)


def test_simcol_k_override_and_size_warning(tmp_path):
    frames = _simcol(tmp_path, size=32)
    K = np.array([[20.0, 0, 15.5], [0, 21.0, 15.5], [0, 0, 1]])
    seq = load_simcol(frames, K=K)
    np.testing.assert_allclose(seq.camera.K, K)
    assert (seq.camera.width, seq.camera.height) == (32, 32)
    with pytest.warns(UserWarning, match="475x475"):
        load_simcol(frames)


def test_simcol_errors(tmp_path):
    with pytest.raises(DataError, match=r"Frames_S9: missing"):
        load_simcol(tmp_path / "SyntheticColon_I" / "Frames_S9")
    frames = _simcol(tmp_path)
    pos = frames.parent / "SavedPosition_S1.txt"
    pos.write_text("0 0 0\n1 1 1\n")
    with pytest.raises(DataError, match=r"SavedRotationQuaternion_S1\.txt: 4 rows but SavedPosition_S1\.txt has 2"):
        load_simcol(frames)
    pos.write_text("0 0\n")
    with pytest.raises(DataError, match=r"SavedPosition_S1\.txt: line 1"):
        load_simcol(frames)
    pos.unlink()
    with pytest.raises(DataError, match=r"SavedPosition_S1\.txt: missing"):
        load_simcol(frames)
    (frames.parent / "SavedRotationQuaternion_S1.txt").unlink()
    assert load_simcol(frames).poses is None
    cv2.imwrite(str(frames / "Depth_0002.png"), np.zeros((4, 4), np.uint8))
    seq = load_simcol(frames)
    with pytest.raises(DataError, match=r"Depth_0002\.png: expected a 16-bit"):
        seq.read_depth(seq.depths[2])
