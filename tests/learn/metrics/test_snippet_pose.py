"""Snippet relative-pose errors (learn.metrics.snippet_pose): known poses, scale freedom, zero motion."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from learn.metrics.snippet_pose import snippet_pose_errors
from learn.metrics.trajectory import rotation_angle


def transforms(rotvecs: np.ndarray, translations: np.ndarray) -> torch.Tensor:
    """(B, n, 3) rotation vectors (rad) and (B, n, 3) translations -> (B, n, 4, 4)."""
    b, n = rotvecs.shape[:2]
    T = np.tile(np.eye(4), (b, n, 1, 1))
    T[..., :3, :3] = Rotation.from_rotvec(rotvecs.reshape(-1, 3)).as_matrix().reshape(b, n, 3, 3)
    T[..., :3, 3] = translations
    return torch.from_numpy(T)


@pytest.fixture
def truth():
    rng = np.random.default_rng(3)
    return transforms(rng.normal(0, 0.05, (5, 2, 3)), rng.normal(0, 0.004, (5, 2, 3)))


def test_rotation_angle_of_known_rotations():
    R = Rotation.from_rotvec([[0, 0, np.deg2rad(30)], [np.deg2rad(170), 0, 0]]).as_matrix()
    assert np.degrees(rotation_angle(R)) == pytest.approx([30.0, 170.0], abs=1e-6)
    assert float(np.degrees(rotation_angle(np.eye(3)))) == 0.0


def test_exact_poses_in_any_scale_have_no_error(truth):
    for scale in (1.0, 100.0, 0.01):
        pred = truth.clone()
        pred[..., :3, 3] *= scale
        err = snippet_pose_errors(pred, truth)
        assert err["pose_rot_deg"] == pytest.approx(0.0, abs=1e-5)
        assert err["pose_trans_m"] == pytest.approx(0.0, abs=1e-12)


def test_zero_motion_scores_the_true_motion(truth):
    identity = torch.eye(4, dtype=truth.dtype).expand_as(truth).clone()
    err = snippet_pose_errors(identity, truth)
    assert err["pose_rot_deg"] == pytest.approx(err["zero_motion_rot_deg"], rel=1e-9)
    assert err["pose_trans_m"] == pytest.approx(err["zero_motion_trans_m"], rel=1e-9)
    angles = np.rad2deg(np.linalg.norm(Rotation.from_matrix(truth[..., :3, :3].reshape(-1, 3, 3).numpy()).as_rotvec(),
                                       axis=1))
    assert err["zero_motion_rot_deg"] == pytest.approx(angles.mean(), rel=1e-9)
    assert err["zero_motion_trans_m"] == pytest.approx(truth[..., :3, 3].norm(dim=-1).mean().item(), rel=1e-9)


def test_a_known_rotation_error_and_the_least_squares_scale():
    gt = transforms(np.zeros((1, 2, 3)), np.array([[[1.0, 0, 0], [0, 1.0, 0]]]))
    pred = transforms(np.array([[[0, 0, np.deg2rad(10)], [0, 0, np.deg2rad(-10)]]]),
                      np.array([[[2.0, 0, 0], [0, 0, 0]]]))
    err = snippet_pose_errors(pred, gt)
    assert err["pose_rot_deg"] == pytest.approx(10.0, abs=1e-9)
    # s = <t_pred, t_gt> / |t_pred|^2 = 2 / 4: the first pose exact, the second misses (0, 1, 0)
    assert err["pose_trans_m"] == pytest.approx(0.5, abs=1e-12)
    opposite = pred.clone()
    opposite[..., :3, 3] *= -1  # no positive scale helps: s = 0, the error of zero translation
    assert snippet_pose_errors(opposite, gt)["pose_trans_m"] == pytest.approx(1.0, abs=1e-12)


def test_bad_shapes_and_values_are_refused(truth):
    with pytest.raises(ValueError, match="B, n, 4, 4"):
        snippet_pose_errors(truth[:, 0], truth[:, 0])
    bad = truth.clone()
    bad[0, 0, 0, 3] = float("nan")
    with pytest.raises(ValueError, match="finite"):
        snippet_pose_errors(bad, truth)


def test_one_scale_for_all_snippets_counts_inconsistent_lengths(truth):
    from learn.metrics.snippet_pose import one_scale_translation_rmse, translation_sums

    pred = truth.clone()
    pred[..., :3, 3] *= 7.0  # one scale for all: exact
    assert one_scale_translation_rmse(translation_sums(pred, truth))[0] == pytest.approx(0.0, abs=1e-9)
    pred[:2, :, :3, 3] *= 0.25  # two snippets' lengths shrink: a scale per snippet still forgives it
    assert snippet_pose_errors(pred, truth)["pose_trans_m"] == pytest.approx(0.0, abs=1e-12)
    split = [translation_sums(pred[:3], truth[:3]), translation_sums(pred[3:], truth[3:])]
    summed = {k: split[0][k] + split[1][k] for k in split[0]}  # sums add over batches
    one_scale, zero = one_scale_translation_rmse(summed)
    assert one_scale == pytest.approx(one_scale_translation_rmse(translation_sums(pred, truth))[0], rel=1e-12)
    t_pred, t_gt = pred[..., :3, 3].reshape(-1, 3).numpy(), truth[..., :3, 3].reshape(-1, 3).numpy()
    s = (t_pred * t_gt).sum() / (t_pred * t_pred).sum()
    assert one_scale == pytest.approx(np.sqrt((np.linalg.norm(s * t_pred - t_gt, axis=1) ** 2).mean()), rel=1e-9)
    assert 0 < one_scale < zero == pytest.approx(np.sqrt((np.linalg.norm(t_gt, axis=1) ** 2).mean()), rel=1e-12)


def test_one_scale_known_value_zero_and_opposite_predictions():
    from learn.metrics.snippet_pose import one_scale_translation_rmse, translation_sums

    gt = transforms(np.zeros((1, 2, 3)), np.array([[[1.0, 0, 0], [0, 1.0, 0]]]))
    pred = transforms(np.zeros((1, 2, 3)), np.array([[[2.0, 0, 0], [0, 0, 0]]]))
    # s = 2 / 4: the first translation exact, the second misses by 1: RMSE sqrt(1 / 2)
    assert one_scale_translation_rmse(translation_sums(pred, gt)) == pytest.approx((np.sqrt(0.5), 1.0))
    identity = torch.eye(4, dtype=gt.dtype).expand_as(gt).clone()
    assert one_scale_translation_rmse(translation_sums(identity, gt)) == pytest.approx((1.0, 1.0))
    opposite = pred.clone()
    opposite[..., :3, 3] *= -1  # no positive scale helps: s = 0
    assert one_scale_translation_rmse(translation_sums(opposite, gt))[0] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="no poses"):
        one_scale_translation_rmse({"trans_pp": 0.0, "trans_pg": 0.0, "trans_gg": 0.0, "trans_n": 0.0})
    with pytest.raises(ValueError, match="B, n, 4, 4"):
        translation_sums(gt[:, 0], gt[:, 0])
