import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from synth.geometry.transforms import (
    CV_TO_GL,
    cv_pose_to_gl,
    invert_pose,
    look_rotation,
    make_pose,
    matrix_from_quat,
    quat_from_matrix,
    rotation_angle,
)

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def random_pose(rng):
    return make_pose(Rotation.random(random_state=rng.integers(1 << 31)).as_matrix(), rng.normal(size=3))


@given(seeds)
def test_inverse_times_pose_is_identity(seed):
    pose = random_pose(np.random.default_rng(seed))
    np.testing.assert_allclose(invert_pose(pose) @ pose, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(pose @ invert_pose(pose), np.eye(4), atol=1e-12)


@given(seeds)
def test_quaternion_round_trip_and_convention(seed):
    rot = Rotation.random(random_state=seed % (1 << 31)).as_matrix()
    q = quat_from_matrix(rot)
    assert q[3] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
    np.testing.assert_allclose(matrix_from_quat(q), rot, atol=1e-12)


def test_quaternion_is_xyzw():
    # 90 degrees about z: (x, y, z, w) = (0, 0, sin 45, cos 45)
    rot = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    np.testing.assert_allclose(quat_from_matrix(rot), [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)


@settings(max_examples=50)
@given(st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_look_rotation_is_opencv_camera(v):
    fwd, down = np.array(v[:3]), np.array(v[3:])
    if np.linalg.norm(fwd) < 1e-3 or np.linalg.norm(np.cross(fwd, down)) < 1e-3:
        return
    rot = look_rotation(fwd, down)
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-9)
    assert abs(np.linalg.det(rot) - 1) < 1e-9
    np.testing.assert_allclose(rot[:, 2], fwd / np.linalg.norm(fwd), atol=1e-9)
    assert rot[:, 1] @ down > 0  # image y points along the down hint


def test_cv_to_gl_flips_y_and_z():
    pose = random_pose(np.random.default_rng(0))
    gl = cv_pose_to_gl(pose)
    np.testing.assert_allclose(gl[:3, 2], -pose[:3, 2])
    np.testing.assert_allclose(gl[:3, 1], -pose[:3, 1])
    np.testing.assert_allclose(gl[:3, 3], pose[:3, 3])
    np.testing.assert_allclose(CV_TO_GL @ CV_TO_GL, np.eye(4))


def test_rotation_angle_known():
    rot = Rotation.from_rotvec([0, 0.3, 0]).as_matrix()
    assert abs(rotation_angle(rot) - 0.3) < 1e-12
