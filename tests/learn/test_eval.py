"""`learn eval` and the report writers."""

import json
import shutil

import numpy as np
import pytest

import learn.train as train_mod
from learn.cli import main as learn_main
from learn.config import TrainConfig
from learn.metrics import net_rotation_errors
from learn.report import depth_panels, markdown_table, plot_trajectory


@pytest.fixture(scope="module")
def trained(small_sequence, tmp_path_factory):
    root = tmp_path_factory.mktemp("evaldata")
    for name in ("a", "b"):
        shutil.copytree(small_sequence, root / name)
    run = root / "run"
    train_mod.train(TrainConfig(data=[str(root / "a"), str(root / "b")], out=str(run), epochs=1, batch_size=2,
                                size=(64, 64), max_steps_per_epoch=1), progress=False)
    return root, run / "last.pt"


def test_eval_writes_metrics_figures_and_table(trained, tmp_path, capsys):
    root, ckpt = trained
    out = tmp_path / "eval"
    assert learn_main(["eval", "--checkpoint", str(ckpt), "--data", str(root / "a"), "--data", str(root / "b"),
                       "--out", str(out), "--max-depth", "0.2", "--no-progress"]) == 0
    mean = json.loads(capsys.readouterr().out)
    result = json.loads((out / "metrics.json").read_text())
    assert set(result["sequences"]) == {"a", "b"}
    for key in ("abs_rel", "rmse", "a1", "ate_rmse", "rpe_trans_mean", "rpe_rot_mean_deg"):
        assert np.isfinite(result["mean"][key]) and key in mean
    assert result["mean"]["abs_rel"] == pytest.approx(
        np.mean([result["sequences"][s]["abs_rel"] for s in "ab"]))
    for name in ("a_depth.png", "a_trajectory.png", "b_depth.png"):
        assert (out / "figures" / name).stat().st_size > 10_000
    report = (out / "report.md").read_text()
    assert "| a |" in report and "| **mean** |" in report
    # the best constant depth, scored on the same pixels as learn.baselines does it
    from learn.baselines import sequence_baselines

    for s in "ab":
        seq = result["sequences"][s]
        assert seq["constant_depth_rmse"] > 0 and 0 <= seq["constant_depth_a1"] <= 1
    wins = sum(result["sequences"][s]["rmse"] < result["sequences"][s]["constant_depth_rmse"] for s in "ab")
    assert f"the model's RMSE is lower on {wins} of 2 sequence(s)" in report and "| best constant depth |" in report
    full = sequence_baselines(root / "a", 0.2)["constant_depth_rmse"]  # at the frames' own size
    assert result["sequences"]["a"]["constant_depth_rmse"] == pytest.approx(full, rel=0.25)


def test_markdown_table_and_plots(tmp_path):
    table = markdown_table({"s1": {"rmse": 0.123456, "a1": 0.9}}, ["rmse", "a1", "missing"])
    assert table.splitlines()[2] == "| s1 | 0.1235 | 0.9 | - |"
    poses = np.tile(np.eye(4), (5, 1, 1))
    poses[:, 0, 3] = np.arange(5) * 0.01
    plot_trajectory(poses, poses, tmp_path / "t.png")
    gt = np.full((16, 16), 0.05, np.float32)
    depth_panels([np.zeros((16, 16, 3), np.uint8)], [gt], [gt * 2], tmp_path / "d.png")
    assert (tmp_path / "t.png").stat().st_size > 1000 and (tmp_path / "d.png").stat().st_size > 1000


@pytest.mark.parametrize("layout", ["unitycam", "simcol"])
def test_eval_on_public_layouts(trained, tmp_path, layout):
    from tests.learn.data.test_loaders import _simcol, _unity_folder

    _, ckpt = trained
    data = _unity_folder(tmp_path) if layout == "unitycam" else _simcol(tmp_path, size=64)
    extra = ["--depth-scale", "0.1"] if layout == "unitycam" else []
    out = tmp_path / "eval"
    assert learn_main(["eval", "--checkpoint", str(ckpt), "--data", str(data), "--layout", layout, "--out", str(out),
                       "--no-progress", *extra]) == 0
    result = json.loads((out / "metrics.json").read_text())
    (metrics,) = result["sequences"].values()
    assert result["layout"] == layout and np.isfinite(metrics["ate_rmse"]) and np.isfinite(metrics["abs_rel"])


def test_a_supervised_model_is_scored_in_metres(trained, tmp_path):
    """The supervised variant's lengths are SUPERVISED_UNIT_M: its predictions come out in metres
    (depth and translation scaled, rotation unchanged), and eval adds the unaligned-scale ATE."""
    from learn.data.sequence import load_sequence
    from learn.evaluate import evaluate_sequence, load_eval_sequences
    from learn.infer import load_models, predict_sequence
    from learn.objective import SUPERVISED_UNIT_M
    from synth.io.images import read_depth_exr
    from synth.io.poses import read_tum

    root, ckpt = trained
    models = load_models(ckpt)
    assert models.length_unit_m is None  # self-supervised: unknown scale
    seq = load_sequence(str(root / "a"))
    plain = list(predict_sequence(models.disp_net, models.pose_net, seq, (64, 64), progress=False))
    metric = list(predict_sequence(models.disp_net, models.pose_net, seq, (64, 64), progress=False, unit_m=0.01))
    for (_, _, d1, p1), (_, _, d2, p2) in zip(plain, metric, strict=True):
        np.testing.assert_allclose(d2, 0.01 * d1, rtol=1e-6)
        np.testing.assert_allclose(p2[:3, :3], p1[:3, :3], atol=1e-9)
        np.testing.assert_allclose(p2[:3, 3], 0.01 * p1[:3, 3], rtol=1e-9, atol=1e-15)
    assert np.abs(plain[-1][3][:3, 3]).max() > 0
    # The same model scored in metres: scales 100x, scale-free errors unchanged.
    eval_seq = load_eval_sequences([str(root / "a")])[0]
    free = evaluate_sequence(models.disp_net, models.pose_net, eval_seq, (64, 64), "cpu", None, None, False)
    in_m = evaluate_sequence(models.disp_net, models.pose_net, eval_seq, (64, 64), "cpu", None, None, False, 0.01)
    assert in_m["scale"] == pytest.approx(100 * free["scale"], rel=1e-5)
    assert in_m["ate_scale"] == pytest.approx(100 * free["ate_scale"], rel=1e-5)
    for key in ("abs_rel", "rmse", "ate_rmse", "rpe_rot_mean_deg", "dir_median_deg", "dir_aligned_median_deg"):
        assert in_m[key] == pytest.approx(free[key], rel=1e-4, abs=1e-9)
    assert 0 <= free["dir_aligned_median_deg"] <= free["dir_median_deg"] + 1e-9 <= 180 + 1e-9
    assert free["dir_pairs"] + free["dir_skipped"] == len(eval_seq.frames) - 1
    for key in ("net_rot_deg", "net_rot_gt_deg", "net_rot_err_deg"):  # the whole sequence's turn, unit-free
        assert in_m[key] == pytest.approx(free[key], abs=1e-6)
    assert free["net_rot_gt_deg"] == pytest.approx(net_rotation_errors(eval_seq.poses, eval_seq.poses)["net_rot_deg"])
    assert "ate_rmse_metric" in in_m and "ate_rmse_metric" not in free

    run = tmp_path / "sup"
    train_mod.train(TrainConfig(data=[str(root / "a"), str(root / "b")], out=str(run), epochs=1, batch_size=2,
                                size=(64, 64), max_steps_per_epoch=1, variant="supervised"), progress=False)
    sup = load_models(run / "last.pt")
    assert sup.length_unit_m == SUPERVISED_UNIT_M
    out = tmp_path / "eval"
    assert learn_main(["eval", "--checkpoint", str(run / "last.pt"), "--data", str(root / "a"), "--out", str(out),
                       "--no-progress"]) == 0
    result = json.loads((out / "metrics.json").read_text())
    assert result["metric"] is True and "ate_rmse_metric" in result["mean"]
    assert "ate_rmse_metric" in (out / "report.md").read_text()
    # learn infer writes the supervised model's depth and trajectory in metres.
    assert learn_main(["infer", "--checkpoint", str(run / "last.pt"), "--data", str(root / "a"), "--out",
                       str(tmp_path / "inf"), "--no-progress"]) == 0
    expected = list(predict_sequence(sup.disp_net, sup.pose_net, seq, (64, 64), progress=False,
                                     unit_m=SUPERVISED_UNIT_M))
    np.testing.assert_allclose(read_depth_exr(tmp_path / "inf" / "depth" / "depth_000000.exr"), expected[0][2],
                               rtol=1e-3)
    _, poses = read_tum(tmp_path / "inf" / "trajectory_tum.txt")
    np.testing.assert_allclose(poses[-1][:3, 3], expected[-1][3][:3, 3], rtol=1e-4, atol=1e-9)
