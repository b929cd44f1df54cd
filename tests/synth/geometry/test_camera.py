import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from synth.geometry.camera import (
    CameraModel,
    Distortion,
    distort,
    distortion_jacobian,
    max_monotonic_radius,
    plan_pinhole_render,
    undistort,
)
from synth.resources import camera_names, load_camera

MIRO = Distortion(k1=-0.2486, k2=0.0614)
FULL = Distortion(k1=-0.2, k2=0.05, p1=0.001, p2=-0.002, k3=0.001)


@settings(max_examples=100)
@given(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2))
def test_undistort_inverts_distort(x, y):
    xy = np.array([x, y])
    for d in (MIRO, FULL):
        back, valid = undistort(distort(xy, d), d)
        assert valid
        np.testing.assert_allclose(back, xy, atol=1e-9)


def test_distort_matches_opencv():
    rng = np.random.default_rng(0)
    pts = np.concatenate([rng.uniform(-1, 1, (200, 2)), np.ones((200, 1))], axis=1)
    K = np.array([[150.0, 0, 160], [0, 151, 158], [0, 0, 1]])
    coeffs = np.array([FULL.k1, FULL.k2, FULL.p1, FULL.p2, FULL.k3])
    cv_px, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, coeffs)
    cam = CameraModel("t", 320, 320, 150.0, 151.0, 160.0, 158.0, distortion=FULL)
    ours, valid = cam.project(pts)
    assert valid.all()
    np.testing.assert_allclose(ours, cv_px[:, 0], atol=1e-9)


def test_undistort_matches_opencv():
    rng = np.random.default_rng(1)
    xy_d = rng.uniform(-0.8, 0.8, (200, 2))
    coeffs = np.array([FULL.k1, FULL.k2, FULL.p1, FULL.p2, FULL.k3])
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)
    cv_xy = cv2.undistortPoints(xy_d[:, None], np.eye(3), coeffs, R=None, P=None, criteria=crit)[:, 0]
    ours, valid = undistort(xy_d, FULL)
    assert valid.all()
    np.testing.assert_allclose(ours, cv_xy, atol=1e-7)


def test_jacobian_matches_finite_differences():
    xy = np.array([[0.3, -0.7], [1.1, 0.2]])
    eps = 1e-7
    jac = distortion_jacobian(xy, FULL)
    for k in range(2):
        step = np.zeros(2)
        step[k] = eps
        num = (distort(xy + step, FULL) - distort(xy - step, FULL)) / (2 * eps)
        np.testing.assert_allclose(jac[:, :, k], num, atol=1e-6)


@pytest.mark.parametrize("name", ["mirocam", "highcam", "lowcam", "pillcam"])
def test_project_unproject_round_trip(name):
    cam = load_camera(name)
    rng = np.random.default_rng(2)
    uv = rng.uniform([0, 0], [cam.width - 1, cam.height - 1], (500, 2))
    depth = rng.uniform(0.005, 0.2, 500)
    pts, valid = cam.unproject(uv, depth)
    back, valid2 = cam.project(pts[valid])
    assert valid2.all()
    np.testing.assert_allclose(back, uv[valid], atol=1e-6)
    np.testing.assert_allclose(pts[:, 2], depth)


def test_skew_enters_projection():
    cam = CameraModel("s", 100, 100, 100.0, 100.0, 50.0, 50.0, skew=5.0)
    uv, _ = cam.project(np.array([[0.1, 0.2, 1.0]]))
    np.testing.assert_allclose(uv[0], [100 * 0.1 + 5 * 0.2 + 50, 100 * 0.2 + 50])


def test_pillcam_pinhole_model_folds_back():
    cam = load_camera("pillcam")
    r_fold = max_monotonic_radius(cam.distortion)
    # docs/reference.md: the PillCam pinhole fit folds back at about 94 px radius.
    r_d = r_fold * (1 + cam.distortion.k1 * r_fold**2 + cam.distortion.k2 * r_fold**4)
    assert 85 < r_d * cam.fx < 100
    _, maps = plan_pinhole_render(cam)
    assert 0.2 < maps.valid.mean() < 0.8  # the corners are outside the model


@pytest.mark.parametrize("name", [n for n in camera_names() if load_camera(n).model == "opencv"])
def test_pinhole_render_covers_frame_and_maps_are_consistent(name):
    cam = load_camera(name)
    render, maps = plan_pinhole_render(cam)
    mx, my = maps.map_x[maps.valid], maps.map_y[maps.valid]
    assert mx.min() >= 0 and my.min() >= 0
    assert mx.max() <= render.width - 1 and my.max() <= render.height - 1
    # A render pixel's ray, projected with the camera model, lands on the output pixel.
    rays = np.stack([(mx - render.cx) / render.f, (my - render.cy) / render.f, np.ones_like(mx)], -1)
    uv, valid = cam.project(rays)
    assert valid.all()
    np.testing.assert_allclose(uv, cam.pixel_grid()[maps.valid], atol=1e-5)
    assert render.f >= max(cam.fx, cam.fy)


def test_mirocam_render_size_is_modest():
    render, _ = plan_pinhole_render(load_camera("mirocam"))
    assert render.width * render.height < 600 * 600
