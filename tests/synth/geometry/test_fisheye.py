"""Wide-angle camera models and the cube-face render plan."""

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from synth.geometry.fisheye import KannalaBrandtCamera, ScaramuzzaCamera
from synth.geometry.render_plan import plan_render
from synth.io.camera_files import camera_from_meta
from synth.resources import camera_names, load_camera

FISHEYES = ["mirocam-fisheye", "mirocam-omni", "pillcam-fisheye", "pillcam-fisheye-cam2"]


def _rays(n, max_theta, rng):
    theta = rng.uniform(0, max_theta, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], 1)


def test_kannala_brandt_matches_cv2_fisheye():
    cam = load_camera("mirocam-fisheye")
    assert isinstance(cam, KannalaBrandtCamera)
    pts = _rays(500, math.radians(80), np.random.default_rng(0)) * 0.03
    uv, ok = cam.project(pts)
    ref, _ = cv2.fisheye.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K,
                                       np.array([cam.k1, cam.k2, cam.k3, cam.k4]))
    assert ok.all()
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-6)


@pytest.mark.parametrize("name", FISHEYES)
@settings(max_examples=30, deadline=None)
@given(u=st.floats(0, 1), v=st.floats(0, 1), z=st.floats(0.002, 0.2))
def test_unproject_project_round_trip(name, u, v, z):
    cam = load_camera(name)
    uv = np.array([[u * (cam.width - 1), v * (cam.height - 1)]])
    pts, valid = cam.unproject(uv, np.array([z]))
    if not valid[0]:
        return
    assert pts[0, 2] == pytest.approx(z, rel=1e-9)
    back, ok = cam.project(pts)
    assert ok[0]
    np.testing.assert_allclose(back, uv, atol=1e-6)


def test_the_two_mirocam_fisheye_calibrations_agree():
    """The OpenCV Kannala-Brandt re-fit and the dataset's MATLAB Scaramuzza model describe
    the same lens. They are separate fits (centre focal 142.3 vs 136.0 px) and drift apart
    toward the rim; inside 120 px of the centre rays differ by about 2 deg (measured: median
    2.1, max 2.9), which catches any gross model error (sign, order, axes) in either."""
    kb, omni = load_camera("mirocam-fisheye"), load_camera("mirocam-omni")
    uv = kb.pixel_grid()
    inner = np.hypot(uv[..., 0] - kb.cx, uv[..., 1] - kb.cy) < 120
    uv = uv[inner & kb.valid_pixels() & omni.valid_pixels()]
    r1, _ = kb.pixel_rays(uv)
    r2, _ = omni.pixel_rays(uv)
    angle = np.degrees(np.arccos(np.clip(np.sum(r1 * r2, -1), -1, 1)))
    assert np.median(angle) < 2.5 and angle.max() < 3.5, (np.median(angle), angle.max())


def test_fisheye_presets_cover_the_wide_field():
    fov = {}
    for name in FISHEYES:
        cam = load_camera(name)
        rays, _ = cam.pixel_rays()
        theta = np.degrees(np.arccos(rays[..., 2][cam.valid_pixels()]))
        fov[name] = 2 * theta.max()
    assert 120 < fov["mirocam-fisheye"] < 180  # docs/reference.md: about 111-127 across, more on the circle
    assert 150 < fov["pillcam-fisheye"] <= 180  # PillCam: the image circle reaches ~90 degrees
    assert isinstance(load_camera("pillcam-fisheye"), ScaramuzzaCamera)


@pytest.mark.parametrize("name", camera_names())
def test_render_plan_maps_every_valid_pixel_into_its_view(name):
    cam = load_camera(name)
    plan = plan_render(cam)
    maps = plan.maps
    w, h = plan.atlas_size
    mx, my = maps.map_x[maps.valid], maps.map_y[maps.valid]
    assert maps.valid.any() and (mx >= 0).all() and (mx <= w - 1).all() and (my >= 0).all() and (my <= h - 1).all()
    if cam.model == "opencv":
        assert len(plan.views) == 1 and maps.depth_scale is None
    else:
        assert len(plan.views) == 5  # forward + four side faces (no back face below 90 degrees)
        # Every pixel samples inside its own face, 1 px from its edge (bilinear stays inside).
        for v in plan.views:
            sel = maps.valid & (maps.map_y >= v.row_offset) & (maps.map_y < v.row_offset + v.pinhole.height)
            assert (maps.map_x[sel] <= v.pinhole.width - 2).all()
            assert (maps.map_y[sel] >= v.row_offset + 1).all()
            assert (maps.map_y[sel] <= v.row_offset + v.pinhole.height - 2).all()
        scale = maps.depth_scale[maps.valid]
        assert (scale > 0).all() and (scale <= 1.0 + 1e-6).all()


def test_cube_face_depth_conversion_is_exact_for_a_known_point():
    """A point seen in a side face: face z-depth * depth_scale = the camera's z-depth."""
    cam = load_camera("pillcam-fisheye")
    plan = plan_render(cam)
    maps = plan.maps
    rows, cols = np.nonzero(maps.valid & (maps.depth_scale < 0.5))
    r, c = rows[0], cols[0]
    ray, _ = cam.pixel_rays(np.array([[c, r]], float))
    point = ray[0] * 0.05
    view = next(v for v in plan.views if v.row_offset <= maps.map_y[r, c] < v.row_offset + v.pinhole.height)
    z_face = (point @ view.rotation)[2]
    assert z_face * maps.depth_scale[r, c] == pytest.approx(point[2], rel=1e-5)


@pytest.mark.parametrize("name", FISHEYES + ["mirocam"])
def test_camera_round_trips_through_meta_json(name):
    cam = load_camera(name)
    meta = {"camera": {"preset": cam.name, **cam.meta_dict(), "width": cam.width, "height": cam.height,
                       "fps": cam.fps, "leds": cam.leds,
                       "image_circle": None if cam.image_circle is None else vars(cam.image_circle)}}
    back = camera_from_meta(meta)
    uv = cam.pixel_grid()[::37, ::41].reshape(-1, 2)
    np.testing.assert_allclose(back.pixel_rays(uv)[0], cam.pixel_rays(uv)[0], atol=1e-12)
    assert back.image_circle == cam.image_circle
