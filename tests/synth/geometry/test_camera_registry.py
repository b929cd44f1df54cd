"""The camera model registry and the shared device base: preset and meta.json dict forms,
resizing (`scaled`), and the errors."""

import dataclasses
import json

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from learn.data.snippets import scale_intrinsics
from synth.augment import resize_intrinsics
from synth.errors import ConfigError
from synth.geometry.camera import CameraModel, Distortion
from synth.geometry.camera_registry import CAMERA_CLASSES, CAMERA_MODELS, camera_from_dict, camera_from_meta_block
from synth.geometry.device import PRESET_ONLY_KEYS, CameraDevice, ImageCircle, resized_coordinate
from synth.geometry.fisheye import KannalaBrandtCamera, ScaramuzzaCamera
from synth.io.camera_files import camera_from_meta
from synth.resources import camera_dir, camera_names, load_camera

PRESETS = camera_names()
# one instance per model with every device field set, and one with the optional ones empty
SYNTHETIC = [
    CameraModel("pin", 64, 48, 60.0, 58.0, 31.7, 23.2, skew=0.3, distortion=Distortion(-0.2, 0.05, 1e-3, -2e-3, 0.01),
                fps=5.0, leds=4, description="d", fov_deg_spec=120.0, depth_of_field_m=(0.005, 0.03), source="s",
                image_circle=ImageCircle(31.5, 23.5, 40.0)),
    CameraModel("bare", 10, 8, 9.0, 9.0, 4.5, 3.5),
    KannalaBrandtCamera("kb", 80, 80, 40.0, 39.5, 40.2, 39.8, k1=0.09, k2=-0.017, k3=0.001, k4=-1e-4, leds=8,
                        image_circle=ImageCircle(40.0, 40.0, 45.0)),
    ScaramuzzaCamera("omni", 64, 64, 18.0, 0.03, -1e-3, 1e-5, 32.1, 31.7, fps=4.0, depth_of_field_m=(0.01, 0.02)),
]
CAMERAS = [load_camera(n) for n in PRESETS] + SYNTHETIC
IDS = PRESETS + [c.name for c in SYNTHETIC]


def test_registry_holds_every_model_once():
    assert CAMERA_MODELS == ("opencv", "kannala-brandt", "scaramuzza")
    for model, cls in CAMERA_CLASSES.items():
        assert cls.model == model and issubclass(cls, CameraDevice)
    assert {load_camera(n).model for n in PRESETS} == set(CAMERA_MODELS)


@pytest.mark.parametrize("cam", CAMERAS, ids=IDS)
def test_preset_dict_round_trips(cam):
    data = cam.to_dict()
    assert type(cam).from_dict(data) == cam
    assert camera_from_dict(data) == cam
    assert camera_from_dict(yaml.safe_load(yaml.safe_dump(data))) == cam


@pytest.mark.parametrize("name", PRESETS)
def test_to_dict_is_the_preset_file(name):
    """Every key of assets/cameras/<name>.yaml (but rig, render_defaults) has its value in
    to_dict(); to_dict adds only keys whose file default they hold."""
    data = yaml.safe_load((camera_dir() / f"{name}.yaml").read_text())
    out = load_camera(name).to_dict()
    for key, value in data.items():
        if key not in PRESET_ONLY_KEYS:
            assert out[key] == value, key
    defaults = {"model": "opencv", "skew": 0.0, "k1": 0.0, "k2": 0.0, "k3": 0.0, "k4": 0.0, "p1": 0.0, "p2": 0.0,
                "description": "", "source": "", "fov_deg_spec": None, "depth_of_field_m": None, "image_circle": None}
    for key in set(out) - set(data):
        assert out[key] == defaults[key], key


@pytest.mark.parametrize("cam", CAMERAS, ids=IDS)
def test_meta_block_round_trips(cam):
    """meta.json keeps everything but the datasheet FOV, through JSON too."""
    block = cam.meta_block()
    assert list(block)[:3] == ["preset", "description", "model"]
    assert block == {"preset": cam.name, "description": cam.description, **cam.meta_dict(), "width": cam.width,
                     "height": cam.height, "fps": cam.fps, "leds": cam.leds,
                     "image_circle": None if cam.image_circle is None else vars(cam.image_circle),
                     "depth_of_field_m": list(cam.depth_of_field_m) if cam.depth_of_field_m else None,
                     "source": cam.source}
    expected = dataclasses.replace(cam, fov_deg_spec=None)
    assert camera_from_meta_block(block) == expected
    assert camera_from_meta({"camera": json.loads(json.dumps(block))}) == expected
    assert camera_from_meta_block(block).meta_block() == block


@pytest.mark.parametrize("cam", CAMERAS, ids=IDS)
def test_scaled_by_one_is_the_identity(cam):
    assert cam.scaled(1.0, 1.0) == cam


def _scales(cam, sx, sy):
    return (sx, sx) if cam.model == "scaramuzza" else (sx, sy)


@pytest.mark.parametrize("cam", CAMERAS, ids=IDS)
def test_scaled_intrinsics_are_those_of_the_resize_code(cam):
    sx, sy = _scales(cam, 0.5, 0.375)
    new = cam.scaled(sx, sy)
    np.testing.assert_allclose(new.K, resize_intrinsics(cam.K, sx, sy), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(new.K, scale_intrinsics(cam.K, sx, sy), rtol=1e-12, atol=1e-12)
    assert (new.width, new.height) == (round(cam.width * sx), round(cam.height * sy))
    if cam.image_circle is not None and sx == sy:
        c = cam.image_circle
        assert new.image_circle == ImageCircle(resized_coordinate(c.cx, sx), resized_coordinate(c.cy, sy),
                                               c.radius * sx)
    elif sx != sy:
        assert new.image_circle is None


@settings(max_examples=40, deadline=None)
@given(idx=st.integers(0, len(CAMERAS) - 1), sx=st.floats(0.25, 4.0), sy=st.floats(0.25, 4.0),
       theta=st.floats(0.0, 1.2), phi=st.floats(0.0, 2 * np.pi), z=st.floats(0.005, 0.1))
def test_scaled_then_projected_is_projected_then_resized(idx, sx, sy, theta, phi, z):
    """The pixel of a point in the resized camera is its pixel resized: (u + 0.5) s - 0.5."""
    cam = CAMERAS[idx]
    sx, sy = _scales(cam, sx, sy)
    point = np.array([[np.tan(theta) * np.cos(phi) * z, np.tan(theta) * np.sin(phi) * z, z]])
    uv, ok = cam.project(point)
    uv_s, ok_s = cam.scaled(sx, sy).project(point)
    assert ok_s[0] == ok[0]
    if ok[0]:
        expected = np.stack([resized_coordinate(uv[:, 0], sx), resized_coordinate(uv[:, 1], sy)], axis=-1)
        np.testing.assert_allclose(uv_s, expected, rtol=1e-9, atol=1e-6 * max(sx, sy))


def test_errors_name_the_problem_and_the_allowed_values():
    data = load_camera("mirocam").to_dict()
    with pytest.raises(ConfigError, match=r"unknown camera model 'pinhole'; allowed: opencv, kannala-brandt, scar"):
        camera_from_dict({**data, "model": "pinhole"})
    with pytest.raises(ConfigError, match=r"unknown keys \['a0'\] for model 'opencv'; allowed: name, "):
        camera_from_dict({**data, "a0": 1.0})
    with pytest.raises(ConfigError, match=r"missing keys \['fx'\] for model 'opencv'; required: "):
        camera_from_dict({k: v for k, v in data.items() if k != "fx"})
    with pytest.raises(ConfigError, match=r"model 'opencv' given to the 'scaramuzza' model"):
        ScaramuzzaCamera.from_dict(data)
    with pytest.raises(ConfigError, match=r"unknown camera model 'x'"):
        camera_from_meta({"camera": {**load_camera("mirocam").meta_block(), "model": "x"}})
    with pytest.raises(ConfigError, match="sx == sy"):
        load_camera("pillcam-fisheye").scaled(0.5, 0.25)
    with pytest.raises(ConfigError, match="positive"):
        load_camera("mirocam").scaled(0.0, 1.0)
