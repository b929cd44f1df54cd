import copy
import json
import subprocess
import sys

import numpy as np
import pytest
from evo.core import metrics as evo_metrics
from evo.core import sync as evo_sync
from evo.tools import file_interface as evo_files
from scipy.spatial.transform import Rotation

from learn.baselines import constant_velocity_baseline, trajectory_rpe_baselines, zero_motion_baseline
from learn.metrics import (
    align_trajectory,
    associate,
    ate,
    depth_metrics,
    net_rotation_errors,
    rpe,
    simcol_metrics,
    translation_direction_errors,
    umeyama_alignment,
)
from learn.metrics.cli import main as metrics_main
from synth.geometry.transforms import invert_pose, make_pose
from synth.io.poses import write_tum, write_vrcaps_csv


def random_walk(n: int, seed: int, step: float = 0.002) -> np.ndarray:
    """(n, 4, 4) camera-to-world poses: a smooth random walk in position and orientation."""
    rng = np.random.default_rng(seed)
    poses = np.tile(np.eye(4), (n, 1, 1))
    rot = Rotation.random(random_state=seed)
    pos = rng.normal(size=3) * 0.01
    vel = rng.normal(size=3) * step
    for k in range(n):
        poses[k, :3, :3] = rot.as_matrix()
        poses[k, :3, 3] = pos
        vel = 0.9 * vel + 0.1 * rng.normal(size=3) * step
        pos = pos + vel
        rot = Rotation.from_rotvec(rng.normal(size=3) * np.radians(2.0)) * rot
    return poses


def similarity(poses: np.ndarray, rotation: np.ndarray, translation: np.ndarray, scale: float) -> np.ndarray:
    out = poses.copy()
    out[:, :3, :3] = rotation @ poses[:, :3, :3]
    out[:, :3, 3] = scale * poses[:, :3, 3] @ rotation.T + translation
    return out


def noisy(poses: np.ndarray, seed: int, sigma_t: float = 0.001, sigma_deg: float = 1.0) -> np.ndarray:
    rng = np.random.default_rng(seed + 100)
    out = poses.copy()
    out[:, :3, 3] += rng.normal(size=(len(poses), 3)) * sigma_t
    out[:, :3, :3] = Rotation.from_rotvec(rng.normal(size=(len(poses), 3)) * np.radians(sigma_deg)).as_matrix() @ (
        poses[:, :3, :3]
    )
    return out


def with_per_step_error(gt: np.ndarray, error: np.ndarray) -> np.ndarray:
    """P_0 = Q_0, P_{k+1} = P_k (Q_k^-1 Q_{k+1}) error: every relative motion is off by `error`."""
    est = gt.copy()
    for k in range(len(gt) - 1):
        est[k + 1] = est[k] @ invert_pose(gt[k]) @ gt[k + 1] @ error
    return est


# --- Umeyama -----------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(8))
def test_umeyama_recovers_random_similarity(seed):
    rng = np.random.default_rng(seed)
    src = rng.normal(size=(30, 3))
    rotation = Rotation.random(random_state=seed).as_matrix()
    translation = rng.normal(size=3) * 5
    scale = float(rng.uniform(0.05, 20.0))
    dst = scale * src @ rotation.T + translation
    r, t, s = umeyama_alignment(src, dst, with_scale=True)
    np.testing.assert_allclose(r, rotation, atol=1e-10)
    np.testing.assert_allclose(t, translation, atol=1e-9)
    assert s == pytest.approx(scale, rel=1e-10)
    r, t, s = umeyama_alignment(src, src @ rotation.T + translation, with_scale=False)
    assert s == 1.0
    np.testing.assert_allclose(r, rotation, atol=1e-10)
    np.testing.assert_allclose(t, translation, atol=1e-9)


def test_umeyama_reflection_gives_proper_rotation():
    src = np.random.default_rng(0).normal(size=(20, 3))
    mirrored = src * np.array([1.0, 1.0, -1.0])
    r, _, s = umeyama_alignment(src, mirrored, with_scale=True)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert 0 < s < 1  # the sign correction shrinks the scale estimate (eq. 42 with S)


def test_umeyama_bad_input_and_degenerate_source():
    with pytest.raises(ValueError, match="N, 3"):
        umeyama_alignment(np.zeros((4, 2)), np.zeros((4, 2)), True)
    with pytest.raises(ValueError, match="equal shape"):
        umeyama_alignment(np.zeros((4, 3)), np.zeros((5, 3)), True)
    dst = np.random.default_rng(1).normal(size=(5, 3))
    r, t, s = umeyama_alignment(np.ones((5, 3)), dst, True)
    np.testing.assert_array_equal(r, np.eye(3))
    assert s == 1.0
    np.testing.assert_allclose(t + 1.0, dst.mean(axis=0))


# --- ATE ---------------------------------------------------------------------------------------


def test_ate_identical_is_zero():
    gt = random_walk(50, 0)
    result = ate(gt, gt.copy())
    for key in ("rmse", "mean", "median", "std", "min", "max"):
        assert result[key] == pytest.approx(0.0, abs=1e-12)
    assert result["scale"] == pytest.approx(1.0)


def test_ate_similarity_removed_only_with_scale():
    gt = random_walk(60, 1)
    rotation = Rotation.from_euler("xyz", [10, -20, 30], degrees=True).as_matrix()
    est = similarity(gt, rotation, np.array([0.1, -0.2, 0.3]), 2.0)
    scaled = ate(gt, est, with_scale=True)
    assert scaled["rmse"] == pytest.approx(0.0, abs=1e-12)
    assert scaled["scale"] == pytest.approx(0.5, rel=1e-12)
    rigid = ate(gt, est, with_scale=False)
    assert rigid["rmse"] > 1e-3
    assert rigid["scale"] == 1.0
    aligned = align_trajectory(est, gt, with_scale=True)
    np.testing.assert_allclose(aligned, gt, atol=1e-12)


def test_ate_constant_offset():
    gt = random_walk(40, 2)
    est = gt.copy()
    est[:, :3, 3] += np.array([0.03, 0.04, 0.0])
    raw = ate(gt, est, align=False)
    for key in ("rmse", "mean", "median", "min", "max"):
        assert raw[key] == pytest.approx(0.05, rel=1e-12)
    assert raw["std"] == pytest.approx(0.0, abs=1e-12)
    assert ate(gt, est, with_scale=False)["rmse"] == pytest.approx(0.0, abs=1e-12)
    assert ate(gt, est, with_scale=True)["rmse"] == pytest.approx(0.0, abs=1e-12)


def test_ate_rejects_mismatched_lengths():
    gt = random_walk(10, 3)
    with pytest.raises(ValueError, match="associate"):
        ate(gt, gt[:-1])
    with pytest.raises(ValueError, match=r"\(N, 4, 4\)"):
        ate(gt[:, :3], gt[:, :3])


# --- RPE ---------------------------------------------------------------------------------------


def test_rpe_identical_and_rigidly_moved_is_zero():
    gt = random_walk(50, 4)
    rotation = Rotation.from_euler("z", 40, degrees=True).as_matrix()
    for est in (gt.copy(), similarity(gt, rotation, np.array([1.0, 2.0, 3.0]), 1.0)):
        result = rpe(gt, est)
        assert all(v == pytest.approx(0.0, abs=1e-9) for v in result.values())


def test_rpe_known_rotation_error_of_one_degree_per_step():
    gt = random_walk(30, 5)
    error = make_pose(Rotation.from_euler("y", 1.0, degrees=True).as_matrix(), np.zeros(3))
    result = rpe(gt, with_per_step_error(gt, error))
    assert result["rot_mean_deg"] == pytest.approx(1.0, abs=1e-9)
    assert result["rot_rmse_deg"] == pytest.approx(1.0, abs=1e-9)
    assert result["rot_std_deg"] == pytest.approx(0.0, abs=1e-9)
    assert result["trans_mean"] == pytest.approx(0.0, abs=1e-12)
    # Simplest case: a camera that stays at the origin and turns 1 degree per frame about z.
    spin = np.stack([make_pose(Rotation.from_euler("z", k, degrees=True).as_matrix(), np.zeros(3)) for k in range(10)])
    still = np.tile(np.eye(4), (10, 1, 1))
    assert rpe(still, spin)["rot_mean_deg"] == pytest.approx(1.0, abs=1e-12)


def test_rpe_known_translation_error_per_step():
    gt = random_walk(30, 6)
    est = with_per_step_error(gt, make_pose(np.eye(3), np.array([0.0, 0.003, 0.004])))
    result = rpe(gt, est)
    assert result["trans_mean"] == pytest.approx(0.005, rel=1e-9)
    assert result["trans_rmse"] == pytest.approx(0.005, rel=1e-9)
    assert result["trans_std"] == pytest.approx(0.0, abs=1e-9)
    assert result["rot_mean_deg"] == pytest.approx(0.0, abs=1e-9)


def test_rpe_align_scale_removes_global_scale():
    gt = random_walk(40, 7)
    est = similarity(gt, np.eye(3), np.zeros(3), 3.0)
    assert rpe(gt, est)["trans_mean"] > 1e-3
    assert rpe(gt, est, align_scale=True)["trans_rmse"] == pytest.approx(0.0, abs=1e-12)


def test_net_rotation_errors_are_frame_free_and_known():
    gt = random_walk(30, 4)
    rotation = Rotation.from_euler("xyz", [10, 70, -25], degrees=True).as_matrix()
    moved = similarity(gt, rotation, np.array([1.0, 2.0, -0.5]), 3.0)
    same = net_rotation_errors(gt, moved)
    true_turn = np.degrees(Rotation.from_matrix(gt[0, :3, :3].T @ gt[-1, :3, :3]).magnitude())
    assert same["net_rot_gt_deg"] == pytest.approx(true_turn, abs=1e-9) and true_turn > 1.0
    assert same["net_rot_deg"] == pytest.approx(true_turn, abs=1e-9)
    assert same["net_rot_err_deg"] == pytest.approx(0.0, abs=1e-6)
    # A camera yawing 90 degrees in 10 steps, an estimate that yaws 3 degrees a step: 30 of 90.
    def yawing(step_deg):
        return np.stack([make_pose(Rotation.from_euler("z", step_deg * k, degrees=True).as_matrix(), np.zeros(3))
                         for k in range(11)])
    turn = net_rotation_errors(yawing(9.0), yawing(3.0))
    assert turn["net_rot_gt_deg"] == pytest.approx(90.0, abs=1e-9)
    assert turn["net_rot_deg"] == pytest.approx(30.0, abs=1e-9)
    assert turn["net_rot_err_deg"] == pytest.approx(60.0, abs=1e-9)
    still = net_rotation_errors(yawing(9.0), yawing(0.0))
    assert still["net_rot_deg"] == 0.0 and still["net_rot_err_deg"] == pytest.approx(90.0, abs=1e-9)
    with pytest.raises(ValueError, match="differ in length"):
        net_rotation_errors(gt, gt[:-1])


def test_translation_direction_errors_are_scale_free_rigid_invariant_and_known():
    gt = random_walk(40, 9)
    rotation = Rotation.from_euler("xyz", [20, -35, 50], degrees=True).as_matrix()
    for est in (gt.copy(), similarity(gt, rotation, np.array([0.3, -1.0, 2.0]), 0.01)):  # scale and frame free
        result = translation_direction_errors(gt, est)
        assert result["dir_mean_deg"] == pytest.approx(0.0, abs=1e-5) and result["dir_share_below_45"] == 1.0
        assert result["dir_pairs"] == 39 and result["dir_skipped"] == 0
    # Each step's translation turned by 30 degrees in the camera frame: 30 degrees; reversed: 180.
    turn = make_pose(np.eye(3), np.zeros(3))
    line = np.stack([make_pose(np.eye(3), np.array([0.0, 0.0, 0.002 * k])) for k in range(10)])
    turned = np.stack([make_pose(np.eye(3), 0.002 * k * np.array([0.0, np.sin(np.pi / 6), np.cos(np.pi / 6)]))
                       for k in range(10)])
    assert translation_direction_errors(line, turned)["dir_median_deg"] == pytest.approx(30.0, abs=1e-9)
    backwards = line.copy()
    backwards[:, :3, 3] *= -1
    result = translation_direction_errors(line, backwards)
    assert result["dir_mean_deg"] == pytest.approx(180.0, abs=1e-6) and result["dir_share_below_45"] == 0.0
    # A still estimate has no direction: skipped, and an estimate with none at all is an error.
    half = line.copy()
    half[5:, :3, 3] = half[5, :3, 3]
    result = translation_direction_errors(line, half)
    assert result["dir_pairs"] == 5 and result["dir_skipped"] == 4 and result["dir_mean_deg"] == pytest.approx(0.0)
    still = np.tile(turn, (10, 1, 1))
    with pytest.raises(ValueError, match="no frame pair with both translations"):
        translation_direction_errors(line, still)
    assert translation_direction_errors(line, still, none_ok=True) == {"dir_pairs": 0, "dir_skipped": 9}
    for delta in (0, 10, 1.5, True):
        with pytest.raises(ValueError, match="delta must be a whole number of frames in \\[1, 9\\]"):
            translation_direction_errors(line, line, delta=delta)
    assert translation_direction_errors(line, turned, delta=3)["dir_pairs"] == 7


def test_aligned_translation_directions_forgive_one_fixed_camera_frame_error_only():
    gt = random_walk(40, 11)
    bias = Rotation.from_euler("xyz", [70, -20, 100], degrees=True).as_matrix()
    rel = invert_pose(gt[:-1]) @ gt[1:]
    biased = rel.copy()
    biased[:, :3, 3] = rel[:, :3, 3] @ bias.T  # every step's translation turned the same way, in its camera frame
    est = [np.eye(4)]
    for step in biased:
        est.append(est[-1] @ step)
    est = np.stack(est)
    result = translation_direction_errors(gt, est)
    assert result["dir_median_deg"] > 20
    assert result["dir_aligned_median_deg"] == pytest.approx(0.0, abs=1e-5)
    assert result["dir_aligned_mean_deg"] == pytest.approx(0.0, abs=1e-5)
    rng = np.random.default_rng(3)  # directions at random: no rotation brings them back
    noisy = rel.copy()
    noisy[:, :3, 3] = rng.normal(size=(39, 3)) * 0.002
    est = [np.eye(4)]
    for step in noisy:
        est.append(est[-1] @ step)
    assert translation_direction_errors(gt, np.stack(est))["dir_aligned_median_deg"] > 30


def test_rpe_bad_delta():
    gt = random_walk(5, 8)
    for delta in (0, 5, 1.5):
        with pytest.raises(ValueError, match="delta"):
            rpe(gt, gt, delta=delta)


# --- association and baselines ------------------------------------------------------------------


def test_associate_by_nearest_timestamp():
    gt_t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    est_t = np.array([3.0005, 0.0004, 1.0, 2.0011, 3.0])  # unsorted on purpose
    gt_idx, est_idx = associate(gt_t, est_t, max_dt=1e-3)
    np.testing.assert_array_equal(gt_idx, [0, 1, 3])
    np.testing.assert_array_equal(est_idx, [1, 2, 4])
    # One to one: two gt stamps near one estimate stamp -> the closer one wins.
    gt_idx, est_idx = associate([0.0, 0.9996, 1.0002, 2.0], [0.0, 1.0, 2.0], max_dt=1e-3)
    np.testing.assert_array_equal(gt_idx, [0, 2, 3])
    np.testing.assert_array_equal(est_idx, [0, 1, 2])
    with pytest.raises(ValueError, match="only 2 timestamps matched"):
        associate([0.0, 1.0, 2.0], [0.0, 1.0, 5.0])


def test_baselines():
    gt = random_walk(20, 9)
    zero = zero_motion_baseline(gt)
    assert zero.shape == gt.shape
    np.testing.assert_array_equal(zero, np.repeat(gt[:1], 20, axis=0))
    step = make_pose(Rotation.from_euler("xz", [2, 3], degrees=True).as_matrix(), np.array([0.001, 0, 0.002]))
    straight = [gt[0]]
    for _ in range(19):
        straight.append(straight[-1] @ step)
    straight = np.stack(straight)
    cv = constant_velocity_baseline(straight)
    np.testing.assert_allclose(cv, straight, atol=1e-12)
    cv = constant_velocity_baseline(gt)
    np.testing.assert_allclose(cv[:2], gt[:2], atol=1e-12)
    assert ate(gt, cv, align=False)["max"] > 0
    # Both are usable estimates for the metrics (zero motion has no spread to align).
    assert np.isfinite(ate(gt, zero)["rmse"]) and np.isfinite(rpe(gt, zero)["trans_mean"])
    with pytest.raises(ValueError, match="at least 2"):
        constant_velocity_baseline(gt[:1])


def test_rpe_baselines_are_the_trajectorys_own_motion_and_zero_on_constant_motion():
    gt = random_walk(20, 9)
    base = trajectory_rpe_baselines(gt)
    rel = np.stack([np.linalg.inv(gt[i]) @ gt[i + 1] for i in range(19)])
    # Zero motion misses each frame's whole motion: the mean step length and the mean step angle.
    np.testing.assert_allclose(base["zero_motion_rpe_trans_mean"], np.linalg.norm(rel[:, :3, 3], axis=1).mean(),
                               rtol=1e-12)
    angles = Rotation.from_matrix(rel[:, :3, :3]).magnitude()
    np.testing.assert_allclose(base["zero_motion_rpe_rot_mean_deg"], np.degrees(angles).mean(), rtol=1e-9)
    assert base["constant_velocity_rpe_rot_mean_deg"] > 0
    step = make_pose(Rotation.from_euler("xz", [2, 3], degrees=True).as_matrix(), np.array([0.001, 0, 0.002]))
    straight = [gt[0]]
    for _ in range(19):
        straight.append(straight[-1] @ step)
    exact = trajectory_rpe_baselines(np.stack(straight))
    assert exact["constant_velocity_rpe_trans_mean"] < 1e-12 and exact["constant_velocity_rpe_rot_mean_deg"] < 1e-5
    np.testing.assert_allclose(exact["zero_motion_rpe_rot_mean_deg"],
                               np.degrees(Rotation.from_euler("xz", [2, 3], degrees=True).magnitude()), rtol=1e-9)


# --- agreement with evo -------------------------------------------------------------------------


@pytest.fixture(params=[0, 1, 2])
def tum_pair(request, tmp_path):
    """Ground truth (120 frames at 30 Hz) and a noisy similarity-transformed estimate with 10
    frames dropped and sub-millisecond timestamp jitter, as TUM files."""
    seed = request.param
    rng = np.random.default_rng(seed)
    gt = random_walk(120, seed)
    times = 10.0 + np.arange(120) / 30.0
    rotation = Rotation.random(random_state=seed + 50).as_matrix()
    est = noisy(similarity(gt, rotation, rng.normal(size=3), float(rng.uniform(0.3, 3.0))), seed)
    keep = np.sort(rng.choice(120, size=110, replace=False))
    est_times = times[keep] + rng.uniform(-4e-4, 4e-4, size=110)
    write_tum(tmp_path / "gt.txt", times, gt)
    write_tum(tmp_path / "est.txt", est_times, est[keep])
    return tmp_path / "gt.txt", tmp_path / "est.txt"


def _ours(gt_path, est_path):
    from learn.metrics.cli import read_trajectory

    gt_t, gt = read_trajectory(gt_path)
    est_t, est = read_trajectory(est_path)
    gi, ei = associate(gt_t, est_t, max_dt=1e-3)
    return gt[gi], est[ei]


def _evo(gt_path, est_path):
    ref = evo_files.read_tum_trajectory_file(str(gt_path))
    est = evo_files.read_tum_trajectory_file(str(est_path))
    return evo_sync.associate_trajectories(ref, est, max_diff=1e-3)


def _evo_stats(metric, data) -> dict[str, float]:
    metric.process_data(data)
    return {k: float(metric.get_statistic(getattr(evo_metrics.StatisticsType, k))) for k in ("rmse", "mean", "std")}


def test_ate_agrees_with_evo(tum_pair):
    gt, est = _ours(*tum_pair)
    ref, traj = _evo(*tum_pair)
    assert len(gt) == ref.num_poses == 110
    np.testing.assert_allclose(gt[:, :3, 3], ref.positions_xyz, atol=1e-12)
    for with_scale in (True, False):
        aligned = copy.deepcopy(traj)
        _, _, s = aligned.align(ref, correct_scale=with_scale)
        theirs = _evo_stats(evo_metrics.APE(evo_metrics.PoseRelation.translation_part), (ref, aligned))
        ours = ate(gt, est, with_scale=with_scale)
        assert ours["scale"] == pytest.approx(s, abs=1e-6)
        for key in ("rmse", "mean", "std"):
            assert ours[key] == pytest.approx(theirs[key], abs=1e-6), (key, with_scale)
        assert ours["rmse"] > 1e-4  # the noise is not aligned away


def test_rpe_agrees_with_evo(tum_pair):
    gt, est = _ours(*tum_pair)
    ref, traj = _evo(*tum_pair)
    scaled = copy.deepcopy(traj)
    scaled.align(ref, correct_scale=True)
    cases = [(1, False, traj, False), (1, True, scaled, False), (3, False, traj, True)]
    for delta, align_scale, evo_est, all_pairs in cases:
        ours = rpe(gt, est, delta=delta, align_scale=align_scale)
        for relation, prefix, suffix in (
            (evo_metrics.PoseRelation.translation_part, "trans_", ""),
            (evo_metrics.PoseRelation.rotation_angle_deg, "rot_", "_deg"),
        ):
            metric = evo_metrics.RPE(relation, delta=delta, delta_unit=evo_metrics.Unit.frames, all_pairs=all_pairs)
            theirs = _evo_stats(metric, (ref, evo_est))
            for key in ("rmse", "mean", "std"):
                assert ours[prefix + key + suffix] == pytest.approx(theirs[key], abs=1e-6), (key, delta, align_scale)
        assert ours["rot_mean_deg"] > 0.5  # 1 degree of orientation noise per frame


# --- depth -------------------------------------------------------------------------------------


def test_depth_exact_metrics_for_known_ratio():
    gt = np.array([[[0.02, 0.05], [0.08, 0.1]]])
    result = depth_metrics(1.1 * gt, gt, scaling="none")
    assert result["abs_rel"] == pytest.approx(0.1, rel=1e-12)
    assert result["sq_rel"] == pytest.approx(0.01 * gt.mean(), rel=1e-12)
    assert result["rmse"] == pytest.approx(0.1 * np.sqrt(np.mean(gt**2)), rel=1e-12)
    assert result["rmse_log"] == pytest.approx(np.log(1.1), rel=1e-12)
    assert (result["a1"], result["a2"], result["a3"]) == (1.0, 1.0, 1.0)
    assert result["scale"] == 1.0
    result = depth_metrics(gt[0] / 1.3, gt[0], scaling="none")  # a single (H, W) image
    assert (result["a1"], result["a2"]) == (0.0, 1.0)
    assert result["abs_rel"] == pytest.approx(1 - 1 / 1.3, rel=1e-12)


def test_depth_thresholds_and_per_image_means():
    gt = np.ones((2, 1, 4))
    pred = np.ones((2, 1, 4))
    pred[0, 0] = [1.0, 1.3, 1.3 * 1.25, 2.5]  # ratios 1, 1.3, 1.625, 2.5
    result = depth_metrics(pred, gt, scaling="none")
    # image 0: a1 = 1/4, a2 (< 1.5625) = 2/4, a3 (< 1.953) = 3/4; image 1 is perfect
    assert result["a1"] == pytest.approx((0.25 + 1) / 2)
    assert result["a2"] == pytest.approx((0.5 + 1) / 2)
    assert result["a3"] == pytest.approx((0.75 + 1) / 2)
    assert result["abs_rel"] == pytest.approx((0.3 + 0.625 + 1.5) / 4 / 2)


def test_depth_median_scaling_removes_global_scale_per_image():
    rng = np.random.default_rng(0)
    gt = rng.uniform(0.01, 0.15, size=(3, 8, 10))
    gt[:, 0, :3] = 0.0  # no surface
    pred = gt * np.array([3.7, 0.2, 11.0])[:, None, None]
    pred[:, 0, :3] = 123.0  # ignored: invalid ground truth
    result = depth_metrics(pred, gt)
    for key in ("abs_rel", "sq_rel", "rmse", "rmse_log"):
        assert result[key] == pytest.approx(0.0, abs=1e-12)
    assert result["a1"] == 1.0
    assert result["scale"] == pytest.approx(np.mean([1 / 3.7, 1 / 0.2, 1 / 11.0]))
    assert depth_metrics(pred, gt, scaling="none")["abs_rel"] > 1


def test_depth_sequence_scaling_is_least_squares():
    gt = np.array([[[1.0, 2.0]]])
    result = depth_metrics(np.ones_like(gt), gt, scaling="sequence")
    assert result["scale"] == pytest.approx(1.5)  # sum(g p) / sum(p^2) = 3 / 2
    assert result["abs_rel"] == pytest.approx((0.5 / 1 + 0.5 / 2) / 2)
    rng = np.random.default_rng(1)
    gt = rng.uniform(0.01, 0.2, size=(4, 6, 6))
    gt[:, :2] = 0.0
    pred = gt * rng.uniform(0.5, 1.5, size=gt.shape) * 7.0
    valid = gt > 0
    expected = np.sum(gt[valid] * pred[valid]) / np.sum(pred[valid] ** 2)
    result = depth_metrics(pred, gt, scaling="sequence")
    assert result["scale"] == pytest.approx(expected, rel=1e-12)
    s = expected
    assert result["rmse"] == pytest.approx(np.sqrt(np.mean((gt[valid] - s * pred[valid]) ** 2)), rel=1e-12)


def test_depth_max_depth_masks_and_clips():
    gt = np.array([[0.05, 0.1, 0.5]])
    pred = np.array([[0.05, 0.3, 0.5]])
    result = depth_metrics(pred, gt, max_depth=0.2, scaling="none")
    # 0.5 m gt is invalid; the 0.3 m prediction is clipped to 0.2 m
    assert result["abs_rel"] == pytest.approx((0.0 + 1.0) / 2)
    assert result["rmse"] == pytest.approx(np.sqrt(0.1**2 / 2))


def test_depth_bad_input():
    gt = np.ones((2, 3))
    with pytest.raises(ValueError, match="shapes differ"):
        depth_metrics(np.ones((3, 2)), gt)
    with pytest.raises(ValueError, match="scaling"):
        depth_metrics(gt, gt, scaling="mean")
    with pytest.raises(ValueError, match="no valid"):
        depth_metrics(gt, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="median prediction"):
        depth_metrics(np.zeros((2, 3)), gt)
    with pytest.raises(ValueError, match=r"\(H, W\)"):
        depth_metrics(np.ones(3), np.ones(3))


def test_simcol_metrics():
    rng = np.random.default_rng(2)
    gt = rng.uniform(0.01, 0.2, size=(3, 5, 5))
    result = simcol_metrics(gt / 2, gt)
    assert result["scale"] == pytest.approx(2.0)
    for key in ("l1_cm", "median_rel_pct", "rmse_cm"):
        assert result[key] == pytest.approx(0.0, abs=1e-9)
    # Clipped to 20 cm before the scale: [0.1, 0.3] -> [0.1, 0.2], s = 0.1 * 0.15 / 0.15^2 = 2/3,
    # scaled [6.667, 13.333] cm against 10 cm.
    result = simcol_metrics(np.array([[0.1, 0.3]]), np.array([[0.1, 0.1]]))
    assert result["scale"] == pytest.approx(2 / 3)
    assert result["l1_cm"] == pytest.approx(10 / 3)
    assert result["rmse_cm"] == pytest.approx(10 / 3)
    assert result["median_rel_pct"] == pytest.approx(100 / 3, rel=1e-4)


# --- CLI ---------------------------------------------------------------------------------------


def test_cli_end_to_end(tmp_path, capsys):
    gt = random_walk(40, 10)
    times = np.arange(40) / 20.0
    est = noisy(similarity(gt, np.eye(3), np.array([0.5, 0, 0]), 0.5), 10, sigma_t=1e-5)
    write_vrcaps_csv(tmp_path / "gt.csv", times, gt)
    write_tum(tmp_path / "est.txt", times[5:], est[5:])
    assert metrics_main(["--gt", str(tmp_path / "gt.csv"), "--est", str(tmp_path / "est.txt")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frames"] == 35
    assert out["aligned_with_scale"] is True
    assert set(out["ate"]) == {"rmse", "mean", "median", "std", "min", "max", "scale"}
    assert set(out["rpe"]) == {"trans_mean", "trans_std", "trans_rmse", "rot_mean_deg", "rot_std_deg", "rot_rmse_deg"}
    assert out["ate"]["scale"] == pytest.approx(2.0, rel=0.05)
    assert out["ate"]["rmse"] == pytest.approx(ate(gt[5:], est[5:])["rmse"], abs=1e-6)
    args = ["--gt", str(tmp_path / "gt.csv"), "--est", str(tmp_path / "est.txt"), "--no-scale", "--delta", "2"]
    assert metrics_main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["aligned_with_scale"] is False and out["ate"]["scale"] == 1.0


def test_cli_bad_files(tmp_path, capsys):
    write_tum(tmp_path / "gt.txt", np.arange(5.0), random_walk(5, 11))
    missing = tmp_path / "missing.txt"
    assert metrics_main(["--gt", str(tmp_path / "gt.txt"), "--est", str(missing)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and str(missing) in captured.err
    for name, text in (("garbage.txt", "hello world\n"), ("short.txt", "0 1 2 3 4 5 6\n" * 8), ("empty.txt", "")):
        (tmp_path / name).write_text(text)
        assert metrics_main(["--gt", str(tmp_path / name), "--est", str(tmp_path / "gt.txt")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(tmp_path / name) in err and err.startswith("learn metrics: error:")
    write_tum(tmp_path / "far.txt", np.arange(5.0) + 100, random_walk(5, 11))
    assert metrics_main(["--gt", str(tmp_path / "gt.txt"), "--est", str(tmp_path / "far.txt")]) == 2
    assert "timestamps matched" in capsys.readouterr().err


def test_cli_module_subprocess(tmp_path):
    gt = random_walk(10, 12)
    write_tum(tmp_path / "gt.txt", np.arange(10.0), gt)
    path = str(tmp_path / "gt.txt")
    cmd = [sys.executable, "-m", "learn.metrics.cli", "--gt", path, "--est", path]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["ate"]["rmse"] == pytest.approx(0.0, abs=1e-9)


def test_median_depth_prior_recovers_a_shared_shape_and_scores_it():
    from learn.baselines import median_depth_prior

    rng = np.random.default_rng(4)
    yy, xx = np.mgrid[:16, :20]
    shape = 1.0 + 2.0 * np.exp(-((yy - 8) ** 2 + (xx - 10) ** 2) / 20.0)  # far in the centre
    scales = rng.uniform(0.02, 0.08, 9)
    gt = scales[:, None, None] * shape[None] * rng.uniform(0.98, 1.02, (9, 16, 20))
    gt[:, 0, :] = 0.0  # a row without surface in every image
    prior = median_depth_prior(gt)
    assert prior.shape == (16, 20) and np.all(prior[0] == 1.0)
    want = shape[1:] / np.median(shape[1:])
    np.testing.assert_allclose(prior[1:], want, rtol=0.03)
    fixed = depth_metrics(np.broadcast_to(prior, gt.shape), gt, scaling="median")["rmse"]
    const = depth_metrics(np.ones_like(gt), gt, scaling="median")["rmse"]
    assert fixed < 0.2 * const
    with pytest.raises(ValueError, match="N, H, W"):
        median_depth_prior(gt[0])
