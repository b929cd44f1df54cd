"""Ground-truth normals and flow against analytic scenes; normal and flow file round trips."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from synth.geometry.camera import CameraModel, Distortion
from synth.geometry.transforms import make_pose
from synth.ground_truth import forward_flow, normals_from_depth, normals_world_to_camera, point_map
from synth.io.gt_files import (
    FLOW_PNG_MAX,
    read_flo,
    read_flow,
    read_flow_png,
    read_normals_exr,
    read_normals_png,
    write_flo,
    write_flow,
    write_flow_png,
    write_normals_exr,
    write_normals_png,
)

PINHOLE = CameraModel("pin", 64, 48, fx=60.0, fy=58.0, cx=31.7, cy=23.2, skew=0.3)
# MiroCam-like distortion, small image for speed.
DISTORTED = CameraModel("dist", 80, 80, fx=39.0, fy=38.9, cx=44.6, cy=45.5,
                        distortion=Distortion(k1=-0.2486, k2=0.0614))
CAMERAS = [PINHOLE, DISTORTED]


def rays(camera: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel the ray (x, y, 1) at z = 1 (camera frame) and the lens model's validity."""
    points, valid = camera.unproject(camera.pixel_grid(), np.ones((camera.height, camera.width)))
    return points, valid


def plane_depth(camera: CameraModel, normal: np.ndarray, offset: float) -> np.ndarray:
    """z-depth of the plane {X : normal . X = offset} (camera frame, metres); 0 where missed."""
    r, valid = rays(camera)
    denom = r @ normal
    with np.errstate(divide="ignore"):
        z = offset / denom
    return np.where(valid & (z > 0) & np.isfinite(z), z, 0.0).astype(np.float32)


def sphere_depth(camera: CameraModel, centre: np.ndarray, radius: float) -> np.ndarray:
    """z-depth of the inside of a sphere that contains the camera centre."""
    r, valid = rays(camera)
    a = np.sum(r * r, axis=-1)
    b = -2.0 * (r @ centre)
    c = centre @ centre - radius**2
    assert c < 0, "camera must be inside the sphere"
    t = (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)
    return np.where(valid, t, 0.0).astype(np.float32)


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    cos = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def random_pose(rng: np.random.Generator) -> np.ndarray:
    return make_pose(Rotation.random(random_state=rng).as_matrix(), rng.uniform(-1, 1, 3))


# ------------------------------------------------------------------------------------------ normals
@pytest.mark.parametrize("camera", CAMERAS, ids=lambda c: c.name)
@settings(max_examples=15, deadline=None)
@given(tilt=st.floats(0.0, 1.2), azimuth=st.floats(0.0, 2 * np.pi), offset=st.floats(0.01, 0.2))
def test_normals_of_tilted_plane(camera, tilt, azimuth, offset):
    # Plane normal pointing away from the camera (n . X = offset > 0 on the plane).
    n = np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)])
    depth = plane_depth(camera, n, offset)
    normals, valid = normals_from_depth(depth, camera)
    assert normals.dtype == np.float32 and normals.shape == (camera.height, camera.width, 3)
    assert valid.sum() > 0.5 * (depth > 0).sum()
    err = angle_deg(normals[valid], -n)  # toward the camera
    assert err.max() < 1.0
    np.testing.assert_allclose(np.linalg.norm(normals[valid], axis=-1), 1.0, atol=1e-5)
    assert np.all(normals[~valid] == 0)


@pytest.mark.parametrize("camera", CAMERAS, ids=lambda c: c.name)
def test_normals_of_sphere_seen_from_inside(camera):
    centre, radius = np.array([0.004, -0.003, 0.01]), 0.03
    depth = sphere_depth(camera, centre, radius)
    normals, valid = normals_from_depth(depth, camera)
    points, pvalid = point_map(depth, camera)
    assert np.array_equal(valid, pvalid)  # smooth surface: every pixel with depth has a normal
    expected = centre - points  # inward normal of the sphere, toward the camera
    assert angle_deg(normals[valid], expected[valid]).max() < 1.0
    assert np.all(np.sum(normals[valid] * points[valid], axis=-1) < 0)


def test_normals_at_depth_discontinuity_and_holes():
    cam = PINHOLE
    n = np.array([0.0, 0.0, 1.0])
    depth = plane_depth(cam, n, 0.05)
    depth[:, 32:] = 0.10  # a second fronto-parallel plane behind: step edge at u = 31.5
    depth[10, 10] = 0.0  # a hole
    normals, valid = normals_from_depth(depth, cam)
    assert not valid[10, 10]
    # Neighbours of the hole and of the edge fall back to one-sided differences: still exact.
    assert valid[10, 9] and valid[10, 11] and valid[9, 10] and valid[:, 31].all() and valid[:, 32].all()
    assert angle_deg(normals[valid], -n).max() < 1e-3
    # An isolated pixel between holes has no tangent: invalid.
    depth[20, 19] = depth[20, 21] = 0.0
    assert not normals_from_depth(depth, cam)[1][20, 20]


def test_normals_world_to_camera_matches_depth_normals():
    rng = np.random.default_rng(4)
    pose = random_pose(rng)
    n_cam = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    depth = plane_depth(PINHOLE, n_cam, 0.05)
    normals, valid = normals_from_depth(depth, PINHOLE)
    points, _ = point_map(depth, PINHOLE)
    n_world = np.broadcast_to(pose[:3, :3] @ n_cam, points.shape)  # away from the camera
    back = normals_world_to_camera(n_world, pose, points)
    assert angle_deg(back[valid], normals[valid]).max() < 1e-3


def test_normals_reject_bad_input():
    with pytest.raises(ValueError, match="H, W"):
        normals_from_depth(np.zeros((3, 3), np.float32), PINHOLE)
    with pytest.raises(ValueError, match="float"):
        normals_from_depth(np.zeros((48, 64), np.int32), PINHOLE)


# --------------------------------------------------------------------------------------------- flow
def test_identity_pose_gives_zero_flow():
    rng = np.random.default_rng(0)
    pose = random_pose(rng)
    depth = plane_depth(DISTORTED, np.array([0.2, 0.1, 1.0]) / np.linalg.norm([0.2, 0.1, 1.0]), 0.03)
    flow, valid = forward_flow(depth, pose, pose, DISTORTED, depth_j=depth)
    assert flow.dtype == np.float32 and flow.shape == (80, 80, 2)
    assert np.array_equal(valid, depth > 0)
    assert np.abs(flow).max() < 1e-4


@settings(max_examples=20, deadline=None)
@given(tx=st.floats(-0.01, 0.01), z=st.floats(0.02, 0.3), seed=st.integers(0, 2**31))
def test_translation_along_x_of_fronto_parallel_plane(tx, z, seed):
    cam = CameraModel("pin", 64, 48, fx=60.0, fy=58.0, cx=31.7, cy=23.2)
    pose_i = random_pose(np.random.default_rng(seed))
    pose_j = pose_i @ make_pose(np.eye(3), [tx, 0.0, 0.0])  # camera j moved by tx along its x axis
    depth = np.full((48, 64), z, np.float32)
    flow, valid = forward_flow(depth, pose_i, pose_j, cam)
    expected_u = -cam.fx * tx / z
    np.testing.assert_allclose(flow[valid][:, 0], expected_u, atol=1e-3)
    np.testing.assert_allclose(flow[valid][:, 1], 0.0, atol=1e-3)
    # valid = the shifted pixel is still inside the image.
    u = cam.pixel_grid()[..., 0] + expected_u
    inside = (u >= -0.5) & (u < 63.5)
    margin = np.abs(u - np.round(u + 0.5) + 0.5) > 1e-3  # away from the bound's rounding
    assert np.array_equal(valid[margin], inside[margin])


@pytest.mark.parametrize("camera", CAMERAS, ids=lambda c: c.name)
def test_flow_round_trip_on_a_plane(camera):
    import cv2

    rng = np.random.default_rng(5)
    n_world = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0])
    pose_i = make_pose(np.eye(3), [0.0, 0.0, 0.0])
    rot = Rotation.from_rotvec(rng.normal(0, 0.03, 3)).as_matrix()
    pose_j = make_pose(rot, [0.002, -0.001, 0.003])
    depth_i = plane_depth(camera, n_world, 0.04)  # camera i = world
    # The same plane in camera j's frame: n_j = R^T n, offset_j = offset - n . t.
    n_j = rot.T @ n_world
    depth_j = plane_depth(camera, n_j, 0.04 - n_world @ pose_j[:3, 3])
    f_ij, v_ij = forward_flow(depth_i, pose_i, pose_j, camera, depth_j=depth_j)
    f_ji, v_ji = forward_flow(depth_j, pose_j, pose_i, camera, depth_j=depth_i)
    grid = camera.pixel_grid().astype(np.float32)
    target = grid + f_ij
    back = cv2.remap(f_ji, target[..., 0], target[..., 1], cv2.INTER_LINEAR)
    ok_back = cv2.remap(v_ji.astype(np.float32), target[..., 0], target[..., 1], cv2.INTER_LINEAR) > 0.999
    check = v_ij & ok_back
    assert check.sum() > 0.5 * v_ij.sum()
    err = np.linalg.norm(target + back - grid, axis=-1)[check]
    assert err.max() < 0.02  # pixels; bilinear sampling of a smooth flow field


def test_flow_occlusion_from_depth_j():
    cam = CameraModel("pin", 64, 48, fx=60.0, fy=58.0, cx=31.7, cy=23.2)
    pose = np.eye(4)
    depth_i = np.full((48, 64), 0.05, np.float32)
    depth_j = depth_i.copy()
    depth_j[10:20, 10:20] = 0.03  # something in front in frame j
    depth_j[30, 30] = 0.0505  # 1% off: still visible
    depth_j[40, 40] = 0.0  # no surface in frame j
    _, valid = forward_flow(depth_i, pose, pose, cam, depth_j=depth_j)
    assert not valid[10:20, 10:20].any()
    assert valid[30, 30] and not valid[40, 40]
    assert valid.sum() == 48 * 64 - 100 - 1


def test_flow_behind_camera_is_invalid():
    cam = CameraModel("pin", 64, 48, fx=60.0, fy=58.0, cx=31.7, cy=23.2)
    depth = np.full((48, 64), 0.05, np.float32)
    pose_j = make_pose(np.eye(3), [0.0, 0.0, 0.1])  # camera j beyond the plane
    _, valid = forward_flow(depth, np.eye(4), pose_j, cam)
    assert not valid.any()
    with pytest.raises(ValueError, match="4, 4"):
        forward_flow(depth, np.eye(3), pose_j, cam)


# ------------------------------------------------------------------------------------------- files
def test_normals_png_and_exr_round_trip(tmp_path):
    depth = sphere_depth(DISTORTED, np.array([0.0, 0.002, 0.005]), 0.03)
    depth[:5] = 0.0
    normals, valid = normals_from_depth(depth, DISTORTED)
    write_normals_png(tmp_path / "n.png", normals, valid)
    back, back_valid = read_normals_png(tmp_path / "n.png")
    assert np.array_equal(back_valid, valid)
    assert angle_deg(back[valid], normals[valid]).max() < 0.005  # degrees (16-bit quantisation)
    assert np.all(back[~valid] == 0)
    write_normals_exr(tmp_path / "n.exr", normals, valid)
    back, back_valid = read_normals_exr(tmp_path / "n.exr")
    assert np.array_equal(back_valid, valid) and np.array_equal(back, normals)


def test_normals_writers_validate(tmp_path):
    with pytest.raises(ValueError, match="unit"):
        write_normals_png(tmp_path / "a.png", np.full((4, 4, 3), 0.9, np.float32))
    with pytest.raises(ValueError, match="H, W, 3"):
        write_normals_png(tmp_path / "a.png", np.zeros((4, 4), np.float32))
    with pytest.raises(ValueError, match="finite"):
        write_normals_exr(tmp_path / "a.exr", np.full((4, 4, 3), np.nan, np.float32))
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("suffix", [".png", ".flo"])
def test_flow_round_trip(tmp_path, suffix):
    rng = np.random.default_rng(2)
    flow = rng.uniform(-500, 500, (30, 40, 2)).astype(np.float32)
    valid = rng.random((30, 40)) > 0.2
    path = tmp_path / f"f{suffix}"
    write_flow(path, flow, valid)
    back, back_valid = read_flow(path)
    assert back.dtype == np.float32 and np.array_equal(back_valid, valid)
    tol = 1 / 128 + 1e-6 if suffix == ".png" else 0.0
    assert np.abs(back[valid] - flow[valid]).max() <= tol
    assert np.all(back[~valid] == 0)


def test_flow_png_is_kitti_encoded(tmp_path):
    import cv2

    flow = np.zeros((2, 3, 2), np.float32)
    flow[0, 0] = (1.5, -2.0)
    valid = np.ones((2, 3), bool)
    valid[1, 2] = False
    write_flow_png(tmp_path / "k.png", flow, valid)
    raw = cv2.imread(str(tmp_path / "k.png"), cv2.IMREAD_UNCHANGED)[..., ::-1]  # RGB
    assert raw.dtype == np.uint16
    assert tuple(raw[0, 0]) == (32768 + 96, 32768 - 128, 1)
    assert tuple(raw[1, 2]) == (0, 0, 0)
    assert read_flow_png(tmp_path / "k.png")[0][0, 0].tolist() == [1.5, -2.0]


def test_flow_writers_validate(tmp_path):
    big = np.full((3, 3, 2), FLOW_PNG_MAX + 1, np.float32)
    with pytest.raises(ValueError, match="range"):
        write_flow_png(tmp_path / "a.png", big)
    write_flow_png(tmp_path / "b.png", big, np.zeros((3, 3), bool))  # invalid pixels may hold anything
    write_flo(tmp_path / "big.flo", big)  # .flo has no range limit
    assert read_flo(tmp_path / "big.flo")[0][0, 0, 0] == pytest.approx(FLOW_PNG_MAX + 1)
    with pytest.raises(ValueError, match="H, W, 2"):
        write_flo(tmp_path / "c.flo", np.zeros((3, 3), np.float32))
    with pytest.raises(ValueError, match="bool"):
        write_flow_png(tmp_path / "d.png", big, np.zeros((3, 3), np.uint8))
    with pytest.raises(ValueError, match=".png or .flo"):
        write_flow(tmp_path / "e.exr", big)
    (tmp_path / "bad.flo").write_bytes(b"0123456789abcdef")
    with pytest.raises(OSError, match="tag"):
        read_flo(tmp_path / "bad.flo")
