"""Short CPU training runs: checkpoints, exact resume, NaN guard, inference, CLI errors."""

import dataclasses
import json
import shutil

import numpy as np
import pytest
import torch
from torch import nn

import learn.train as train_mod
from learn.checkpoint import load_checkpoint
from learn.cli import main as learn_main
from learn.config import VARIANTS, TrainConfig
from learn.models import DispNet, PoseNet
from synth.io.poses import read_tum


def cfg(data, out, **kw):
    base = dict(data=[str(data)], out=str(out), epochs=2, batch_size=2, size=(64, 64), max_steps_per_epoch=1)
    return TrainConfig(**{**base, **kw})


def test_train_writes_checkpoints_logs_and_resumes_exactly(two_sequences, tmp_path):
    full = cfg(two_sequences, tmp_path / "full")
    train_mod.train(full, progress=False)
    for name in ("last.pt", "best.pt", "config.json", "metrics.jsonl"):
        assert (tmp_path / "full" / name).is_file()
    assert any((tmp_path / "full" / "tensorboard").iterdir())
    lines = (tmp_path / "full" / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(line)["epoch"] for line in lines] == [0, 1]
    last = json.loads(lines[-1])
    assert "val/depth_rmse" in last
    assert last["val/zero_motion_rot_deg"] > 0 and last["val/zero_motion_trans_m"] > 0  # the sequences have poses
    assert np.isfinite(last["val/pose_rot_deg"]) and np.isfinite(last["val/pose_trans_m"])
    # scale 0 is allowed, so one scale for all can never be worse than zero motion
    assert 0 <= last["val/pose_trans_one_scale_rmse_m"] <= last["val/zero_motion_trans_rmse_m"] * (1 + 1e-9)
    assert last["val/zero_motion_trans_rmse_m"] > 0

    part = cfg(two_sequences, tmp_path / "part", epochs=1)
    train_mod.train(part, progress=False)
    with pytest.raises(FileExistsError):
        train_mod.train(part, progress=False)
    # Same run, continued to 2 epochs: the config must match, so rewrite epochs in last.pt.
    ckpt = torch.load(tmp_path / "part" / "last.pt", weights_only=True)
    ckpt["config"]["epochs"] = 2
    torch.save(ckpt, tmp_path / "part" / "last.pt")
    train_mod.train(cfg(two_sequences, tmp_path / "part"), resume=True, progress=False)
    a = torch.load(tmp_path / "full" / "last.pt", weights_only=True)
    b = torch.load(tmp_path / "part" / "last.pt", weights_only=True)
    assert a["epoch"] == b["epoch"] == 1
    for key in a["disp_net"]:
        torch.testing.assert_close(a["disp_net"][key], b["disp_net"][key], atol=1e-6, rtol=1e-5)
    for key in a["pose_net"]:
        torch.testing.assert_close(a["pose_net"][key], b["pose_net"][key], atol=1e-6, rtol=1e-5)


def test_checkpoint_keys_are_strict(two_sequences, tmp_path):
    train_mod.train(cfg(two_sequences, tmp_path / "r", epochs=1), progress=False)
    with pytest.raises(RuntimeError, match="Missing key|Unexpected key"):
        load_checkpoint(tmp_path / "r" / "last.pt", DispNet(), PoseNet(attention=None))
    load_checkpoint(tmp_path / "r" / "last.pt", DispNet(), PoseNet(attention="paper"))


def test_non_finite_loss_stops_and_keeps_last_good_checkpoint(two_sequences, tmp_path, monkeypatch, capsys):
    real = train_mod.snippet_losses
    calls = {"n": 0}

    def flaky(*args, **kwargs):
        out = real(*args, **kwargs)
        calls["n"] += 1
        if calls["n"] > 2:  # epoch 0: one train + one val batch; then NaN
            out["total"] = out["total"] * float("nan")
        return out

    import learn.validation as validation_mod

    monkeypatch.setattr(train_mod, "snippet_losses", flaky)
    monkeypatch.setattr(validation_mod, "snippet_losses", flaky)  # the validation batches count too
    code = learn_main(["train", "--data", str(two_sequences), "--out", str(tmp_path / "n"), "--epochs", "3",
                       "--batch-size", "2", "--size", "64", "64", "--steps-per-epoch", "1", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "non-finite loss at epoch 1" in err and "last.pt" in err
    assert torch.load(tmp_path / "n" / "last.pt", weights_only=True)["epoch"] == 0


def test_infer_writes_depth_and_trajectory(two_sequences, tmp_path):
    train_mod.train(cfg(two_sequences, tmp_path / "r", epochs=1, variant="sc-sfmlearner"), progress=False)
    code = learn_main(["infer", "--checkpoint", str(tmp_path / "r" / "last.pt"), "--data",
                       str(two_sequences / "a"), "--out", str(tmp_path / "inf"), "--no-progress"])
    assert code == 0
    assert len(list((tmp_path / "inf" / "depth").glob("*.exr"))) == 4
    assert len(list((tmp_path / "inf" / "depth").glob("*.png"))) == 4
    times, poses = read_tum(tmp_path / "inf" / "trajectory_tum.txt")
    assert poses.shape == (4, 4, 4)
    torch.testing.assert_close(torch.from_numpy(poses[0]), torch.eye(4, dtype=torch.float64))


def test_cli_bad_data_is_a_one_line_error(tmp_path, capsys):
    code = learn_main(["train", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "nope" in err
    code = learn_main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "o"), "--size", "100", "100"])
    assert code == 2 and "multiples of 32" in capsys.readouterr().err
    for flag, value, words in (("--warmup-steps", "-1", "--warmup-steps must be >= 0"),
                               ("--collapse-restarts", "-2", "--collapse-restarts must be >= 0")):
        code = learn_main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "o"), flag, value])
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1 and words in err
    assert not (tmp_path / "o").exists()


def test_learn_metrics_subcommand(small_sequence, capsys):
    tum = small_sequence / "Poses" / "trajectory_tum.txt"
    csv = small_sequence / "Poses" / "colon_position_rotation.csv"
    assert learn_main(["metrics", "--gt", str(tum), "--est", str(csv)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["ate"]["rmse"] < 1e-9 and result["frames"] == 4


@pytest.mark.gl
@pytest.mark.parametrize("which", ["small_fisheye_sequence", "small_stomach_sequence"])
def test_train_and_eval_on_fisheye_and_other_organs(which, request, tmp_path):
    """Fisheye frames are resampled to the pinhole with the camera's K (image circle masked);
    every organ's sequences train and evaluate."""
    from learn.data.sequence import load_sequence
    from learn.data.snippets import Undistorter
    from learn.evaluate import evaluate

    seq = request.getfixturevalue(which)
    info = load_sequence(seq)
    und = Undistorter.needed_for(info.camera)
    assert und is not None and 0.3 < und.mask.mean() <= 1.0
    data = tmp_path / "data"
    for name in ("a", "b"):
        shutil.copytree(seq, data / name)
    train_mod.train(cfg(data, tmp_path / "r", epochs=1, variant="sc-sfmlearner"), progress=False)
    ev = evaluate(str(tmp_path / "r" / "last.pt"), [str(seq)], str(tmp_path / "ev"), max_depth=0.2, progress=False)
    assert np.isfinite(ev["mean"]["rmse"]) and np.isfinite(ev["mean"]["ate_rmse"])


def test_supervised_variant_trains_on_ground_truth(two_sequences, tmp_path):
    """Ground-truth relative poses in the snippets (mirrored with flipped frames) and a
    supervised run with checkpoints and metrics."""
    from learn.data.sequence import find_sequences
    from learn.data.snippets import SnippetDataset
    from synth.io.poses import read_vrcaps_csv

    seqs = find_sequences([two_sequences])
    _, poses = read_vrcaps_csv(seqs[0].poses_csv)
    plain = SnippetDataset(seqs[:1], (64, 64), with_depth=True, with_poses=True)[0]
    i = plain["index"]
    expected = np.stack([np.linalg.inv(poses[i - 1]) @ poses[i], np.linalg.inv(poses[i + 1]) @ poses[i]])
    np.testing.assert_allclose(plain["rel_poses"].numpy(), expected, atol=1e-6)
    aug = SnippetDataset(seqs[:1], (64, 64), augment=True, with_poses=True, scale_range=(1.0, 1.0))
    flip = np.diag([-1.0, 1.0, 1.0, 1.0])
    for epoch in range(6):  # some epochs flip, some do not
        aug.set_epoch(epoch)
        item = aug[0]
        rel = item["rel_poses"].numpy()
        flipped = item["K"][0, 2].item() != plain["K"][0, 2].item()
        np.testing.assert_allclose(rel, flip @ expected @ flip if flipped else expected, atol=1e-6)
    metrics = train_mod.train(cfg(two_sequences, tmp_path / "sup", epochs=1, variant="supervised"), progress=False)
    assert {"train/depth", "train/pose", "val/total"} <= set(metrics) and np.isfinite(metrics["val/total"])
    assert (tmp_path / "sup" / "best.pt").is_file()


@pytest.mark.parametrize("images", ["normalised", "unit"])
def test_batched_snippet_losses_equal_one_network_call_per_frame_and_pair(images):
    """snippet_losses stacks all frames into one depth-network call and all ordered pairs
    into one pose-network call; in eval mode (fixed batch-norm statistics) that must give
    the losses of the per-frame / per-pair formulation (the losses on the networks' normalised
    inputs by default, on the [0, 1] frames with loss_images="unit")."""
    from learn.losses.photometric import photo_geometric_loss
    from learn.losses.smoothness import edge_aware_smoothness

    def seen(x):
        return (x - 0.45) / 0.225 if images == "normalised" else x

    c = TrainConfig(size=(64, 64), loss_images=images)
    disp_net, pose_net = train_mod.build_models(c)
    disp_net.eval()
    pose_net.eval()
    g = torch.Generator().manual_seed(3)
    b, n_ref = 2, 2
    K = torch.tensor([[32.0, 0, 31.5], [0, 32.0, 31.5], [0, 0, 1]]).repeat(b, 1, 1)
    batch = {"tgt": torch.rand(b, 3, 64, 64, generator=g), "refs": torch.rand(b, n_ref, 3, 64, 64, generator=g),
             "mask": torch.ones(b, 1, 64, 64), "ref_masks": torch.ones(b, n_ref, 1, 64, 64), "K": K}
    with torch.no_grad():
        got = train_mod.snippet_losses(disp_net, pose_net, batch, c)
        tgt = batch["tgt"]
        tgt_depth = 1.0 / disp_net(tgt)[0]
        photo = geometry = 0.0
        smooth = edge_aware_smoothness(tgt_depth, seen(tgt))
        for j in range(n_ref):
            ref = batch["refs"][:, j]
            ref_depth = 1.0 / disp_net(ref)[0]
            p1, g1 = photo_geometric_loss(seen(tgt), seen(ref), tgt_depth, ref_depth, pose_net(tgt, ref), K,
                                          c.brightness_mode, tgt_mask=batch["mask"], ref_mask=batch["ref_masks"][:, j])
            p2, g2 = photo_geometric_loss(seen(ref), seen(tgt), ref_depth, tgt_depth, pose_net(ref, tgt), K,
                                          c.brightness_mode, tgt_mask=batch["ref_masks"][:, j], ref_mask=batch["mask"])
            photo, geometry = photo + p1 + p2, geometry + g1 + g2
            smooth = smooth + edge_aware_smoothness(ref_depth, seen(ref))
    for name, want in (("photo", photo), ("geometry", geometry), ("smooth", smooth)):
        torch.testing.assert_close(got[name], want, rtol=1e-4, atol=1e-6)
    assert got["photo"] > 0 and got["geometry"] > 0


def test_disparity_spread_and_collapse_warning():
    constant = torch.full((3, 1, 8, 8), 0.4)
    assert train_mod.disparity_spread(constant) == pytest.approx(0.0, abs=1e-12)
    ramp = torch.linspace(1.0, 3.0, 64).reshape(1, 1, 8, 8).repeat(2, 1, 1, 1)
    expected = float(ramp[0].flatten().double().std() / ramp[0].double().mean())
    assert train_mod.disparity_spread(ramp) == pytest.approx(expected)
    assert train_mod.disparity_spread(ramp * 7.0) == pytest.approx(expected)  # scale-free
    with pytest.raises(ValueError, match="B, 1, H, W"):
        train_mod.disparity_spread(torch.ones(2, 3, 4, 4))
    assert train_mod.collapse_warning({"val/disp_spread": 0.2}, 3) is None
    assert train_mod.collapse_warning({}, 3) is None
    message = train_mod.collapse_warning({"val/disp_spread": 1e-5}, 3)
    assert message is not None and "constant depth" in message and "epoch 3" in message


def test_training_warns_when_the_depth_network_collapses(two_sequences, tmp_path, monkeypatch):
    """The validation spread is logged every epoch; below the threshold training warns (the
    threshold is raised here so that the small random network counts as collapsed)."""
    import learn.health

    monkeypatch.setattr(learn.health, "COLLAPSED_DISP_SPREAD", 10.0)
    with pytest.warns(RuntimeWarning, match="constant depth"):
        train_mod.train(cfg(two_sequences, tmp_path / "run", epochs=1, collapse_restarts=0), progress=False)
    last = json.loads((tmp_path / "run" / "metrics.jsonl").read_text().splitlines()[-1])
    assert 0.0 < last["val/disp_spread"] < 10.0


def test_learning_rate_schedules():
    constant = TrainConfig(lr=1e-3)
    assert [train_mod.learning_rate(s, 10, constant) for s in (0, 5, 9)] == [1e-3] * 3
    warm = TrainConfig(lr=1e-3, warmup_steps=4)
    assert [train_mod.learning_rate(s, 10, warm) for s in range(6)] == pytest.approx(
        [2.5e-4, 5e-4, 7.5e-4, 1e-3, 1e-3, 1e-3])
    cosine = TrainConfig(lr=1e-3, warmup_steps=2, lr_schedule="cosine")
    lrs = [train_mod.learning_rate(s, 102, cosine) for s in range(102)]
    assert lrs[:3] == pytest.approx([5e-4, 1e-3, 1e-3])  # ramp, then the cosine starts at the peak
    assert lrs[52] == pytest.approx(5e-4)  # half-way through the decay
    assert all(a >= b for a, b in zip(lrs[2:-1], lrs[3:], strict=True))
    assert 0 < lrs[-1] < 1e-6
    assert train_mod.learning_rate(500, 102, cosine) == 0.0  # past the end: stays at 0
    with pytest.raises(ValueError, match="step"):
        train_mod.learning_rate(-1, 10, cosine)
    with pytest.raises(ValueError, match="lr_schedule"):
        TrainConfig(lr_schedule="step")
    with pytest.raises(ValueError, match="warmup_steps"):
        TrainConfig(warmup_steps=-1)


def test_scheduled_run_follows_the_schedule_and_resumes_exactly(two_sequences, tmp_path, monkeypatch):
    """The optimiser gets learning_rate(step) at every step, also after --resume (the step
    count comes from the epoch, so a resumed run continues the same schedule)."""
    sched = dict(epochs=3, max_steps_per_epoch=2, batch_size=1, lr=1e-3, warmup_steps=3, lr_schedule="cosine")
    seen: list[float] = []
    step = torch.optim.Adam.step

    def recording_step(self, *args, **kwargs):
        seen.append(self.param_groups[0]["lr"])
        return step(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.Adam, "step", recording_step)
    full = cfg(two_sequences, tmp_path / "full", **sched)
    train_mod.train(full, progress=False)
    assert seen == pytest.approx([train_mod.learning_rate(s, 6, full) for s in range(6)])
    logged = [json.loads(line)["train/lr"] for line in (tmp_path / "full" / "metrics.jsonl").read_text().splitlines()]
    assert logged == pytest.approx(seen[1::2])

    epoch_fn = train_mod.train_epoch

    def interrupted(*args, **kwargs):
        if args[5] == 2:
            raise KeyboardInterrupt
        return epoch_fn(*args, **kwargs)

    part = cfg(two_sequences, tmp_path / "part", **sched)
    monkeypatch.setattr(train_mod, "train_epoch", interrupted)
    with pytest.raises(KeyboardInterrupt):
        train_mod.train(part, progress=False)
    monkeypatch.setattr(train_mod, "train_epoch", epoch_fn)
    seen.clear()
    train_mod.train(part, resume=True, progress=False)
    assert seen == pytest.approx([train_mod.learning_rate(s, 6, full) for s in (4, 5)])
    a = torch.load(tmp_path / "full" / "last.pt", weights_only=True)
    b = torch.load(tmp_path / "part" / "last.pt", weights_only=True)
    for key in a["disp_net"]:
        torch.testing.assert_close(a["disp_net"][key], b["disp_net"][key], atol=1e-6, rtol=1e-5)


def test_a_collapsed_run_starts_again_with_a_new_seed_and_resumes_in_that_attempt(two_sequences, tmp_path,
                                                                                   monkeypatch):
    """Attempt 0 is made to count as collapsed after its first epoch: training warns, starts
    again from epoch 0 with restart_seed(seed, 1), keeps both attempts in metrics.jsonl, and a
    resumed run continues the second attempt (same weights as the uninterrupted run)."""
    real = train_mod.collapse_warning

    def first_attempt_collapses(metrics, epoch):
        return real({**metrics, "val/disp_spread": 0.0} if metrics["restart"] == 0 else metrics, epoch)

    monkeypatch.setattr(train_mod, "collapse_warning", first_attempt_collapses)
    run = cfg(two_sequences, tmp_path / "run", epochs=2, collapse_restarts=1)
    with pytest.warns(RuntimeWarning, match=r"starting again from epoch 0 with seed 1000003 \(restart 1 of at most 1"):
        last = train_mod.train(run, progress=False)
    lines = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert [(m["epoch"], m["restart"]) for m in lines] == [(0, 0), (0, 1), (1, 1)]
    assert last["restart"] == 1 and load_checkpoint(tmp_path / "run" / "best.pt", *train_mod.build_models(run))[
        "metrics"]["restart"] == 1

    no_restart = cfg(two_sequences, tmp_path / "plain", epochs=2, collapse_restarts=0)
    with pytest.warns(RuntimeWarning, match="constant depth"):
        train_mod.train(no_restart, progress=False)
    a = torch.load(tmp_path / "run" / "last.pt", weights_only=True)
    b = torch.load(tmp_path / "plain" / "last.pt", weights_only=True)
    assert any(not torch.equal(a["disp_net"][k], b["disp_net"][k]) for k in a["disp_net"])

    # Interrupt the same run in its second attempt's last epoch, then resume.
    epoch_fn, calls = train_mod.train_epoch, []

    def interrupted(*args, **kwargs):
        calls.append(args[5])
        if len(calls) == 3:
            raise KeyboardInterrupt
        return epoch_fn(*args, **kwargs)

    part = cfg(two_sequences, tmp_path / "part", epochs=2, collapse_restarts=1)
    monkeypatch.setattr(train_mod, "train_epoch", interrupted)
    with pytest.warns(RuntimeWarning), pytest.raises(KeyboardInterrupt):
        train_mod.train(part, progress=False)
    monkeypatch.setattr(train_mod, "train_epoch", epoch_fn)
    train_mod.train(part, resume=True, progress=False)
    c = torch.load(tmp_path / "part" / "last.pt", weights_only=True)
    assert c["metrics"]["restart"] == 1
    for key in a["disp_net"]:
        torch.testing.assert_close(a["disp_net"][key], c["disp_net"][key], atol=1e-6, rtol=1e-5)
    with pytest.raises(ValueError, match="collapse_restarts"):
        TrainConfig(collapse_restarts=-1)


def test_cli_train_flags_come_from_train_config():
    """Each train flag's default is the TrainConfig field's; no flag repeats a default."""
    import dataclasses

    from learn.cli import _parser
    from learn.train_flags import TRAIN_FLAGS, train_config

    fields = {f.name: f for f in dataclasses.fields(TrainConfig)}
    assert set(TRAIN_FLAGS) <= set(fields)
    args = _parser().parse_args(["train", "--data", "d"])
    assert train_config(args) == TrainConfig(data=["d"])
    for name in TRAIN_FLAGS:
        if name not in ("data", "anchor_data"):  # lists: argparse's None becomes the field's []
            assert getattr(args, name) == fields[name].default, name
    args = _parser().parse_args(["train", "--data", "d", "--data", "e", "--no-attention", "--size", "64", "96",
                                 "--steps-per-epoch", "3", "--workers", "2", "--attention", "reference"])
    assert train_config(args) == TrainConfig(data=["d", "e"], variant="no-attention", size=(64, 96),
                                             max_steps_per_epoch=3, num_workers=2, attention_impl="reference")
    args = _parser().parse_args(["train", "--data", "d", "--no-attention", "--variant", "supervised"])
    assert train_config(args).variant == "supervised"  # --no-attention only turns endosfm into no-attention


def test_cli_prints_user_errors_and_lets_bugs_through(tmp_path, monkeypatch, capsys):
    from synth.errors import DataError

    def fails_with(exc):
        def fake_train(*args, **kwargs):
            raise exc
        return fake_train

    argv = ["train", "--data", str(tmp_path), "--out", str(tmp_path / "o")]
    monkeypatch.setattr(train_mod, "train", fails_with(DataError("bad\nsequence folder")))
    assert learn_main(argv) == 2
    assert capsys.readouterr().err == "learn: error: bad sequence folder\n"
    monkeypatch.setattr(train_mod, "train", fails_with(train_mod.RunExistsError("o already holds a run")))
    assert learn_main(argv) == 2 and "already holds a run" in capsys.readouterr().err
    monkeypatch.setattr(train_mod, "train", fails_with(ValueError("an internal bug")))
    with pytest.raises(ValueError, match="an internal bug"):
        learn_main(argv)


def test_cli_bad_checkpoint_is_a_one_line_error(small_sequence, tmp_path, capsys):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    torch.save({"epoch": 0}, tmp_path / "foreign.pt")
    for ckpt, words in ((tmp_path / "none.pt", "checkpoint not found"), (junk, "not a checkpoint of this project"),
                        (tmp_path / "foreign.pt", "not a checkpoint of this project")):
        code = learn_main(["infer", "--checkpoint", str(ckpt), "--data", str(small_sequence), "--out",
                           str(tmp_path / "inf"), "--no-progress"])
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1 and words in err, err


def test_init_starts_from_a_checkpoints_weights_strictly(tmp_path, capsys):
    from learn.checkpoint import save_checkpoint

    source = TrainConfig(variant="supervised", seed=5)
    disp, pose = train_mod.build_models(source)
    save_checkpoint(tmp_path / "sup.pt", disp, pose, None, 3, source.to_dict(), {})
    d2, p2 = train_mod.build_models(TrainConfig(variant="endosfm", seed=0, init=str(tmp_path / "sup.pt")))
    for a, b in ((disp, d2), (pose, p2)):
        for (ka, va), (kb, vb) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
            assert ka == kb and torch.equal(va, vb)
    fresh, _ = train_mod.build_models(TrainConfig(seed=0))
    assert not torch.equal(fresh.state_dict()["encoder.conv1.weight"], d2.state_dict()["encoder.conv1.weight"])
    # Another pose network (no attention): one line, exit 2, nothing written.
    code = learn_main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "o"), "--variant", "no-attention",
                       "--init", str(tmp_path / "sup.pt")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "do not fit" in err, err
    code = learn_main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "o"), "--init", str(tmp_path / "x")])
    assert code == 2 and "not found" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_every_variant_trains_and_evaluates(two_sequences, tmp_path, variant):
    run = cfg(two_sequences, tmp_path / "r", epochs=1, variant=variant)
    metrics = train_mod.train(run, progress=False)
    assert np.isfinite(metrics["train/total"]) and np.isfinite(metrics["val/total"])
    assert np.isfinite(metrics["val/depth_rmse"])
    code = learn_main(["eval", "--checkpoint", str(tmp_path / "r" / "last.pt"), "--data", str(two_sequences / "a"),
                       "--out", str(tmp_path / "ev"), "--no-progress"])
    assert code == 0 and (tmp_path / "ev" / "metrics.json").is_file()


def test_fast_step_equals_the_plain_step():
    """A training step with the attention's 1x1 projections as one matrix product (the default)
    gives the plain nn.Conv2d path's losses and gradients to float32 rounding."""
    from learn.models.attention import SpatialAttention
    from learn.objective import snippet_losses

    size, b = 64, 2
    config = TrainConfig(batch_size=b, size=(size, size))
    g = torch.Generator().manual_seed(3)
    K = torch.tensor([[0.5 * size, 0, size / 2 - 0.5], [0, 0.5 * size, size / 2 - 0.5], [0, 0, 1.0]])
    batch = {"tgt": torch.rand(b, 3, size, size, generator=g), "refs": torch.rand(b, 2, 3, size, size, generator=g),
             "mask": torch.ones(b, 1, size, size), "ref_masks": torch.ones(b, 2, 1, size, size),
             "K": K.repeat(b, 1, 1)}
    results = {}
    for projection in ("conv", "matmul"):
        disp_net, pose_net = train_mod.build_models(config)
        attention = [m for m in pose_net.modules() if isinstance(m, SpatialAttention)]
        assert len(attention) == 1
        attention[0].projection = projection
        torch.nn.init.normal_(attention[0].out.weight, std=0.05)  # the block in use, not the identity
        losses = snippet_losses(disp_net, pose_net, batch, config)
        losses["total"].backward()
        grads = {f"{n}.{k}": p.grad.clone() for n, net in (("disp", disp_net), ("pose", pose_net))
                 for k, p in net.named_parameters() if p.grad is not None}
        results[projection] = ({k: v.item() for k, v in losses.items()}, grads)
    (plain_losses, plain_grads), (fast_losses, fast_grads) = results["conv"], results["matmul"]
    assert fast_losses == pytest.approx(plain_losses, rel=1e-5)
    assert fast_grads.keys() == plain_grads.keys()
    for k, v in plain_grads.items():
        torch.testing.assert_close(fast_grads[k], v, rtol=2e-3, atol=1e-6, msg=k)


def _one_adam_step(depth_lr_scale: float) -> tuple[dict, dict, dict]:
    """Depth / pose weights before and after one step of the same batch and initialisation."""
    c = TrainConfig(size=(64, 64), lr=1e-3, depth_lr_scale=depth_lr_scale)
    disp_net, pose_net = train_mod.build_models(c)
    before = {k: v.clone() for k, v in (*disp_net.named_parameters(), *pose_net.named_parameters(prefix="pose"))}
    opt = train_mod.build_optimizer(disp_net, pose_net, c)
    train_mod.set_learning_rate(opt, c.lr)
    g = torch.Generator().manual_seed(4)
    K = torch.tensor([[32.0, 0, 31.5], [0, 32.0, 31.5], [0, 0, 1]]).repeat(2, 1, 1)
    batch = {"tgt": torch.rand(2, 3, 64, 64, generator=g), "refs": torch.rand(2, 2, 3, 64, 64, generator=g),
             "mask": torch.ones(2, 1, 64, 64), "ref_masks": torch.ones(2, 2, 1, 64, 64), "K": K}
    train_mod.snippet_losses(disp_net, pose_net, batch, c)["total"].backward()
    opt.step()
    after = dict((*disp_net.named_parameters(), *pose_net.named_parameters(prefix="pose")))
    delta = {k: (after[k] - before[k]).detach() for k in before}
    return before, delta, {g.get("lr_scale", 1.0): g["lr"] for g in opt.param_groups}


def test_depth_lr_scale_scales_only_the_depth_networks_steps():
    """Adam's first step moves each weight by about lr (m / sqrt(v) = +-1): with depth_lr_scale
    s the depth network's moves are s times those of s = 1, the pose network's unchanged, and
    s = 0 leaves the depth weights exactly as they start. The default is one parameter group
    (the optimiser state of the checkpoints before the option)."""
    _, full, groups = _one_adam_step(1.0)
    assert groups == {1.0: 1e-3}
    _, half, groups = _one_adam_step(0.5)
    assert groups == pytest.approx({0.5: 5e-4, 1.0: 1e-3})
    _, frozen, _ = _one_adam_step(0.0)
    moved = 0
    for k in full:
        if k.startswith("pose"):
            torch.testing.assert_close(half[k], full[k], rtol=1e-5, atol=2e-7)
            moved += int(frozen[k].abs().max() > 0)
        else:
            torch.testing.assert_close(half[k], 0.5 * full[k], rtol=1e-3, atol=2e-7)  # float32 weights: 1 ulp
            assert torch.count_nonzero(frozen[k]) == 0, k
    assert moved > 0
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match=r"depth_lr_scale must be in \[0, 1\]"):
            TrainConfig(depth_lr_scale=bad)


def test_a_frozen_depth_network_skips_its_backward_and_leaves_the_pose_gradients_as_they_were():
    """depth_lr_scale 0: no depth parameter gets a gradient (its backward pass is skipped),
    and the pose network's gradients equal those of the same batch with the depth network
    trainable."""
    grads = {}
    for scale in (1.0, 0.0):
        c = TrainConfig(size=(64, 64), depth_lr_scale=scale)
        disp_net, pose_net = train_mod.build_models(c)
        batch = _snippet_batch(torch.Generator().manual_seed(6))
        train_mod.snippet_losses(disp_net, pose_net, batch, c)["total"].backward()
        grads[scale] = {k: p.grad for k, p in pose_net.named_parameters()}
        depth_grads = [p.grad for p in disp_net.parameters()]
        if scale == 0.0:
            assert all(g is None for g in depth_grads)
            assert not any(p.requires_grad for p in disp_net.parameters())
        else:
            assert sum(g is not None for g in depth_grads) > len(depth_grads) // 2
    assert grads[0.0].keys() == grads[1.0].keys()
    assert sum(g is not None for g in grads[1.0].values()) > len(grads[1.0]) // 2
    for k, g in grads[1.0].items():
        if g is None:
            assert grads[0.0][k] is None, k
        else:
            torch.testing.assert_close(grads[0.0][k], g, rtol=1e-5, atol=1e-8, msg=k)


def test_a_run_with_a_frozen_depth_network_keeps_its_weights_and_resumes(two_sequences, tmp_path):
    run = cfg(two_sequences, tmp_path / "r", epochs=1, depth_lr_scale=0.0, collapse_restarts=0)
    start, _ = train_mod.build_models(run)
    train_mod.train(run, progress=False)
    disp, pose = DispNet(), PoseNet(attention=run.attention)
    load_checkpoint(tmp_path / "r" / "last.pt", disp, pose, None)
    for (k, v), w in zip(start.named_parameters(), disp.parameters(), strict=True):
        assert torch.equal(v, w), k
    # Its batch-norm statistics still follow the training data (AdaBN-like), as the adaptation
    # experiment's target_frozen_depth rows say.
    moved = [k for (k, v), w in zip(start.named_buffers(), disp.buffers(), strict=True)
             if k.endswith("running_mean") and not torch.equal(v, w)]
    assert moved and len(moved) == sum(k.endswith("running_mean") for k, _ in start.named_buffers())
    metrics = train_mod.train(dataclasses.replace(run, epochs=2), resume=True, progress=False)
    assert np.isfinite(metrics["train/total"])
    assert json.loads((tmp_path / "r" / "config.json").read_text())["depth_lr_scale"] == 0.0


def test_restarted_batch_norm_statistics_become_the_plain_average_of_the_batches_seen():
    """AdaBN: after restart_batch_norm_statistics, train-mode forward passes make each running
    mean the mean of the batch means and each running variance the mean of the (unbiased)
    batch variances, however many batches; eval mode then normalises with them."""
    g = torch.Generator().manual_seed(7)
    net = nn.Sequential(nn.Conv2d(3, 5, 3), nn.BatchNorm2d(5))
    net(torch.randn(4, 3, 9, 9, generator=g) * 3 + 2)  # statistics of another "domain" first
    train_mod.restart_batch_norm_statistics(net)
    bn = net[1]
    assert bn.momentum is None and int(bn.num_batches_tracked) == 0
    means, variances = [], []
    for _ in range(5):
        x = torch.randn(3, 3, 9, 9, generator=g)
        with torch.no_grad():
            feat = net[0](x)
            net(x)
        means.append(feat.mean(dim=(0, 2, 3)))
        variances.append(feat.var(dim=(0, 2, 3), unbiased=True))
    torch.testing.assert_close(bn.running_mean, torch.stack(means).mean(0), rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(bn.running_var, torch.stack(variances).mean(0), rtol=1e-5, atol=1e-6)
    assert int(bn.num_batches_tracked) == 5


def test_a_bn_stats_only_run_trains_no_weight_and_re_estimates_the_statistics(two_sequences, tmp_path):
    run = cfg(two_sequences, tmp_path / "r", epochs=1, bn_stats_only=True, max_steps_per_epoch=3)
    start_disp, start_pose = train_mod.build_models(dataclasses.replace(run, bn_stats_only=False))
    train_mod.train(run, progress=False)
    disp, pose = DispNet(), PoseNet(attention=run.attention)
    load_checkpoint(tmp_path / "r" / "last.pt", disp, pose, None)
    steps = int(next(b for k, b in disp.named_buffers() if k.endswith("num_batches_tracked")))
    assert 1 <= steps <= 3
    for start, trained in ((start_disp, disp), (start_pose, pose)):
        for (k, v), w in zip(start.named_parameters(), trained.parameters(), strict=True):
            assert torch.equal(v, w), k
        counts = {int(b) for k, b in trained.named_buffers() if k.endswith("num_batches_tracked")}
        assert counts == {steps}  # every layer averaged the training batches (not the validation's)
        moved = [k for (k, v), w in zip(start.named_buffers(), trained.buffers(), strict=True)
                 if k.endswith("running_mean") and not torch.equal(v, w)]
        assert len(moved) == sum(k.endswith("running_mean") for k, _ in start.named_buffers())
    metrics = train_mod.train(dataclasses.replace(run, epochs=2), resume=True, progress=False)
    assert np.isfinite(metrics["train/total"])
    load_checkpoint(tmp_path / "r" / "last.pt", disp, pose, None)
    assert {int(b) for k, b in disp.named_buffers() if k.endswith("num_batches_tracked")} == {2 * steps}
    with pytest.raises(ValueError, match="bn_stats_only trains no weight"):
        TrainConfig(bn_stats_only=True, anchor_data=["src"])
    # Multi-process training refuses it before any rank starts: one line, exit 2, nothing written.
    refused = tmp_path / "ddp"
    assert learn_main(["train", "--data", str(two_sequences), "--out", str(refused), "--nproc", "2",
                       "--bn-stats-only", "--no-progress"]) == 2
    assert not refused.exists()
    # The CLI form, from that run's weights (AdaBN of a trained model on new data).
    out = tmp_path / "adabn"
    assert learn_main(["train", "--data", str(two_sequences), "--out", str(out), "--epochs", "1", "--batch-size", "2",
                       "--size", "64", "64", "--steps-per-epoch", "3", "--init", str(tmp_path / "r" / "last.pt"),
                       "--bn-stats-only", "--no-progress"]) == 0
    assert json.loads((out / "config.json").read_text())["bn_stats_only"] is True
    adapted_disp, adapted_pose = DispNet(), PoseNet(attention=run.attention)
    load_checkpoint(out / "last.pt", adapted_disp, adapted_pose, None)
    for (k, v), w in zip(disp.named_parameters(), adapted_disp.parameters(), strict=True):
        assert torch.equal(v, w), k
    assert {int(b) for k, b in adapted_disp.named_buffers() if k.endswith("num_batches_tracked")} == {steps}


def _is_batch_norm_affine(net: nn.Module, name: str) -> bool:
    module = net.get_submodule(name.rsplit(".", 1)[0])
    return isinstance(module, nn.BatchNorm2d)


@pytest.mark.parametrize("depth_lr_scale", [1.0, 0.0])
def test_a_bn_affine_only_run_trains_only_the_batch_norm_affine_weights(two_sequences, tmp_path, depth_lr_scale):
    from learn.checkpoint import save_checkpoint

    plain = cfg(two_sequences, tmp_path / "r", epochs=1, max_steps_per_epoch=2, collapse_restarts=0)
    save_checkpoint(tmp_path / "init.pt", *train_mod.build_models(plain), None, 0, plain.to_dict(), {})
    run = dataclasses.replace(plain, bn_affine_only=True, depth_lr_scale=depth_lr_scale, init=str(tmp_path / "init.pt"))
    start = train_mod.build_models(run)
    train_mod.train(run, progress=False)
    trained = DispNet(), PoseNet(attention=run.attention)
    load_checkpoint(tmp_path / "r" / "last.pt", *trained, None)
    for net, s, t, learns in ((
            "depth", start[0], trained[0], depth_lr_scale > 0), ("pose", start[1], trained[1], True)):
        affine = [k for k, _ in s.named_parameters() if _is_batch_norm_affine(s, k)]
        assert len(affine) == 2 * sum(isinstance(m, nn.BatchNorm2d) for m in s.modules()) > 0
        for (k, v), w in zip(s.named_parameters(), t.parameters(), strict=True):
            if k in affine and learns:
                assert not torch.equal(v, w), (net, k)
            else:
                assert torch.equal(v, w), (net, k)
    with pytest.raises(ValueError, match="bn_affine_only .* contradicts it"):
        TrainConfig(bn_stats_only=True, bn_affine_only=True, init="x.pt")
    with pytest.raises(ValueError, match="of trained networks: give init"):
        TrainConfig(bn_affine_only=True)


def _snippet_batch(g: torch.Generator, b: int = 2, with_truth: bool = False) -> dict:
    K = torch.tensor([[32.0, 0, 31.5], [0, 32.0, 31.5], [0, 0, 1]]).repeat(b, 1, 1)
    batch = {"tgt": torch.rand(b, 3, 64, 64, generator=g), "refs": torch.rand(b, 2, 3, 64, 64, generator=g),
             "mask": torch.ones(b, 1, 64, 64), "ref_masks": torch.ones(b, 2, 1, 64, 64), "K": K}
    if with_truth:
        rel = torch.eye(4).repeat(b, 2, 1, 1)
        rel[..., :3, 3] = 0.002 * torch.randn(b, 2, 3, generator=g)
        batch |= {"depth": 0.01 + 0.03 * torch.rand(b, 1, 64, 64, generator=g), "rel_poses": rel}
    return batch


def test_anchored_losses_add_the_weighted_supervised_loss_of_the_anchor_batch():
    from learn.anchor import anchored_losses

    c = TrainConfig(size=(64, 64), anchor_data=["src"], anchor_weight=0.3)
    disp_net, pose_net = train_mod.build_models(c)
    disp_net.eval()
    pose_net.eval()
    g = torch.Generator().manual_seed(5)
    batch = _snippet_batch(g) | {"anchor": _snippet_batch(g, with_truth=True)}
    with torch.no_grad():
        got = anchored_losses(disp_net, pose_net, batch, c)
        own = train_mod.snippet_losses(disp_net, pose_net, batch, c)
        sup = train_mod.snippet_losses(disp_net, pose_net, batch["anchor"], TrainConfig(variant="supervised"))
    torch.testing.assert_close(got["total"], own["total"] + 0.3 * sup["total"])
    for k in ("photo", "smooth", "geometry"):
        torch.testing.assert_close(got[k], own[k])
    torch.testing.assert_close(got["anchor_depth"], sup["depth"])
    torch.testing.assert_close(got["anchor_pose"], sup["pose"])
    assert sup["total"] > 0
    with pytest.raises(ValueError, match="supervised already"):
        TrainConfig(variant="supervised", anchor_data=["src"])
    for bad in (0.0, -1.0, float("inf")):
        with pytest.raises(ValueError, match="anchor_weight must be"):
            TrainConfig(anchor_weight=bad)


def test_anchored_batches_pair_every_batch_and_reshuffle_the_anchor_set_deterministically():
    from torch.utils.data import DataLoader, Dataset

    from learn.anchor import AnchoredBatches
    from learn.ddp.world import SINGLE_PROCESS

    class Items(Dataset):
        def __init__(self, n):
            self.n = n

        def __len__(self):
            return self.n

        def __getitem__(self, i):
            return {"tgt": torch.full((1,), float(i))}

        def set_epoch(self, epoch):
            pass

    c = TrainConfig(batch_size=2, seed=3)
    target = DataLoader(Items(14), batch_size=2)

    def anchors(epoch):
        return [b["anchor"]["tgt"].flatten().tolist()
                for b in AnchoredBatches(target, Items(4), c, SINGLE_PROCESS, 3, epoch)]

    first = anchors(0)
    assert len(first) == len(AnchoredBatches(target, Items(4), c, SINGLE_PROCESS, 3, 0)) == 7
    passes = [sorted(x for b in first[k:k + 2] for x in b) for k in (0, 2, 4)]  # 2 batches per pass over 4 items
    assert passes == [[0.0, 1.0, 2.0, 3.0]] * 3
    assert anchors(0) == first and anchors(1) != first
    assert len({tuple(map(tuple, first[k:k + 2])) for k in (0, 2, 4)}) > 1  # each pass its own order


def test_a_run_with_a_supervised_anchor_trains_logs_it_and_resumes_exactly(two_sequences, tmp_path):
    run = cfg(two_sequences, tmp_path / "r", epochs=1, anchor_data=[str(two_sequences / "a")], anchor_weight=0.5)
    metrics = train_mod.train(run, progress=False)
    assert np.isfinite(metrics["train/anchor_depth"]) and np.isfinite(metrics["train/anchor_pose"])
    assert "val/anchor_depth" not in metrics  # validation stays the target's
    more = train_mod.train(dataclasses.replace(run, epochs=2), resume=True, progress=False)
    full = train_mod.train(dataclasses.replace(run, epochs=2, out=str(tmp_path / "full")), progress=False)
    assert more["train/total"] == pytest.approx(full["train/total"], rel=1e-6)
    code = learn_main(["train", "--data", str(two_sequences), "--out", str(tmp_path / "s"), "--variant", "supervised",
                       "--anchor-data", str(two_sequences / "a")])
    assert code == 2 and not (tmp_path / "s").exists()
    code = learn_main(["train", "--data", str(two_sequences), "--out", str(tmp_path / "n"), "--nproc", "2",
                       "--anchor-data", str(two_sequences / "a")])
    assert code == 2 and not (tmp_path / "n").exists()


def test_deterministic_gives_the_same_weights_for_any_thread_count(two_sequences, tmp_path):
    """--deterministic trains on one thread whatever --threads says: bit-identical weights; plain
    runs at different thread counts are not (CPU reductions in another order)."""
    args = ["train", "--data", str(two_sequences), "--epochs", "1", "--steps-per-epoch", "2", "--batch-size", "2",
            "--size", "64", "64", "--no-progress"]
    threads = torch.get_num_threads()
    try:
        assert learn_main([*args, "--out", str(tmp_path / "one"), "--threads", "1"]) == 0
        assert learn_main([*args, "--out", str(tmp_path / "det"), "--threads", "2", "--deterministic"]) == 0
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(threads)
    a = torch.load(tmp_path / "one" / "last.pt", weights_only=True)
    b = torch.load(tmp_path / "det" / "last.pt", weights_only=True)
    for net in ("disp_net", "pose_net"):
        for key in a[net]:
            assert torch.equal(a[net][key], b[net][key]), key
    assert learn_main([*args, "--out", str(tmp_path / "x"), "--deterministic", "--nproc", "2"]) == 2
    assert not (tmp_path / "x").exists()
