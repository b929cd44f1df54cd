"""The pose priors toward a frozen copy of the starting pose network (rotation_prior_weight,
translation_length_prior_weight, translation_direction_prior_weight) and freeze_bn_stats."""

import copy
import dataclasses
import math

import numpy as np
import pytest
import torch

import learn.train as train_mod
from learn.adapt import freeze_batch_norm_statistics
from learn.checkpoint import save_checkpoint
from learn.cli import main as learn_main
from learn.config import TrainConfig
from learn.losses import (
    RotationPrior,
    TranslationDirectionPrior,
    TranslationLengthPrior,
    rotation_prior,
    translation_direction_prior,
    translation_length_prior,
)


def test_rotation_prior_is_the_l1_distance_of_the_euler_angles_only():
    pose = torch.tensor([[0.1, 0.2, 0.3, 0.10, -0.20, 0.05],
                         [5.0, -1.0, 2.0, 0.00, 0.00, 0.00]], requires_grad=True)
    prior = torch.tensor([[9.0, 9.0, 9.0, 0.00, 0.00, 0.00],
                          [0.0, 0.0, 0.0, 0.01, 0.02, -0.03]], requires_grad=True)
    value = rotation_prior(pose, prior)
    torch.testing.assert_close(value, torch.tensor((0.35 + 0.06) / 2))
    torch.testing.assert_close(RotationPrior()(pose, prior), value)
    value.backward()
    assert prior.grad is None  # the prior is a fixed target
    torch.testing.assert_close(pose.grad[:, :3], torch.zeros(2, 3))  # translations are free
    torch.testing.assert_close(pose.grad[0, 3:], torch.tensor([0.5, -0.5, 0.5]))
    assert rotation_prior(prior.detach(), prior.detach()) == 0
    with pytest.raises(ValueError, match="two \\(B, 6\\) pose vectors"):
        rotation_prior(pose[:, :5], prior[:, :5])
    with pytest.raises(ValueError, match="two \\(B, 6\\) pose vectors"):
        rotation_prior(pose, prior[:1])


def test_translation_length_prior_is_the_squared_log_length_ratio_whatever_the_direction():
    pose = torch.tensor([[0.0, 0.0, 0.02, 0.3, 0.2, 0.1],   # the prior's length, another direction
                         [0.0, 0.006, 0.008, 0.0, 0.0, 0.0],  # length 0.01 against 0.02: x0.5
                         [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]], requires_grad=True)  # zero motion stays finite
    prior = torch.tensor([[0.02, 0.0, 0.0, 0.0, 0.0, 0.0],
                          [0.0, 0.0, 0.02, 0.5, 0.5, 0.5],
                          [0.0, 0.0, 0.001, 0.0, 0.0, 0.0]], requires_grad=True)
    value = translation_length_prior(pose, prior)
    eps = 1e-6
    expected = (0.0 + math.log((0.01 + eps) / (0.02 + eps)) ** 2 + math.log(eps / (0.001 + eps)) ** 2) / 3
    torch.testing.assert_close(value, torch.tensor(expected))
    torch.testing.assert_close(TranslationLengthPrior()(pose, prior), value)
    value.backward()
    assert prior.grad is None
    torch.testing.assert_close(pose.grad[:, 3:], torch.zeros(3, 3))  # rotations are free
    torch.testing.assert_close(pose.grad[0], torch.zeros(6))  # the right length: no pull on the direction
    # Too short: the gradient points along -t (descent lengthens it), none across it.
    g, t = pose.grad[1, :3], pose[1, :3].detach()
    assert torch.dot(g, t) < 0 and torch.linalg.norm(torch.linalg.cross(g, t)) < 1e-6 * torch.linalg.norm(g)
    assert torch.isfinite(pose.grad).all()
    scaled = prior.detach().clone()
    scaled[:, :3] *= 2  # x2 and x0.5 cost the same
    torch.testing.assert_close(translation_length_prior(scaled, prior.detach()),
                               translation_length_prior(prior.detach(), scaled), rtol=1e-3, atol=0)
    with pytest.raises(ValueError, match="two \\(B, 6\\) pose vectors"):
        translation_length_prior(pose[:, :5], prior[:, :5])


def test_translation_direction_prior_is_one_minus_the_cosine_whatever_the_length():
    pose = torch.tensor([[0.0, 0.0, 0.08, 0.3, 0.2, 0.1],    # the prior's direction, 4x as long
                         [0.0, 0.01, 0.0, 0.0, 0.0, 0.0],    # 90 degrees
                         [0.0, 0.0, -0.02, 0.0, 0.0, 0.0],   # opposite
                         [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]], requires_grad=True)  # zero motion
    prior = torch.tensor([[0.0, 0.0, 0.02, 0.0, 0.0, 0.0]] * 4, requires_grad=True)
    value = translation_direction_prior(pose, prior)
    eps = 1e-6
    cos0 = 0.08 * 0.02 / math.sqrt((0.08**2 + eps**2) * (0.02**2 + eps**2))
    cos2 = -0.02 * 0.02 / (0.02**2 + eps**2)
    torch.testing.assert_close(value, torch.tensor((1 - cos0 + 1 + 1 - cos2 + 1) / 4))
    torch.testing.assert_close(TranslationDirectionPrior()(pose, prior), value)
    value.backward()
    assert prior.grad is None and torch.isfinite(pose.grad).all()
    torch.testing.assert_close(pose.grad[:, 3:], torch.zeros(4, 3))  # rotations are free
    # Lengths are free: the gradient is across each translation, not along it (but for eps's share).
    for k in range(3):
        t = pose[k, :3].detach()
        assert abs(torch.dot(pose.grad[k, :3], t / t.norm())) < 1e-3
    assert pose.grad[1, :3].norm() > 10  # the 90-degree pair: 1 / (4 x 0.01) across
    assert pose.grad[1, 2] < 0  # descent turns the 90-degree translation toward the prior's
    turned = prior.detach().clone()
    turned[:, 1], turned[:, 2] = 0.02 * math.sin(math.radians(30)), 0.02 * math.cos(math.radians(30))
    torch.testing.assert_close(translation_direction_prior(turned, prior.detach()),
                               torch.tensor(1 - math.cos(math.radians(30))), rtol=1e-3, atol=0)
    with pytest.raises(ValueError, match="two \\(B, 6\\) pose vectors"):
        translation_direction_prior(pose, prior[:2])


def _batch(g: torch.Generator, b: int = 2) -> dict:
    K = torch.tensor([[32.0, 0, 31.5], [0, 32.0, 31.5], [0, 0, 1]]).repeat(b, 1, 1)
    return {"tgt": torch.rand(b, 3, 64, 64, generator=g), "refs": torch.rand(b, 2, 3, 64, 64, generator=g),
            "mask": torch.ones(b, 1, 64, 64), "ref_masks": torch.ones(b, 2, 1, 64, 64), "K": K}


def test_the_prior_term_adds_the_weighted_mean_over_the_ordered_pairs_and_changes_no_other_term(tmp_path):
    plain = TrainConfig(size=(64, 64), seed=2)
    disp_net, pose_net = train_mod.build_models(plain)
    save_checkpoint(tmp_path / "init.pt", disp_net, pose_net, None, 0, plain.to_dict(), {})
    c = dataclasses.replace(plain, init=str(tmp_path / "init.pt"), rotation_prior_weight=0.7,
                            translation_length_prior_weight=0.3, translation_direction_prior_weight=0.2)
    prior_net = train_mod.pose_prior_net(c, pose_net)
    assert not prior_net.training and not any(p.requires_grad for p in prior_net.parameters())
    assert train_mod.pose_prior_net(plain, pose_net) is None
    for p in pose_net.parameters():  # the trained network moves away from its frozen copy
        p.data.add_(0.01 * torch.randn_like(p))
    disp_net.eval()
    pose_net.eval()
    batch = _batch(torch.Generator().manual_seed(4))
    with torch.no_grad():
        got = train_mod.snippet_losses(disp_net, pose_net, batch, c, prior_net=prior_net)
        own = train_mod.snippet_losses(disp_net, pose_net, batch, plain)
        tgt, refs = batch["tgt"], batch["refs"]
        pairs = [(a, b) for j in range(2) for a, b in ((tgt, refs[:, j]), (refs[:, j], tgt))]
        by_hand = sum(rotation_prior(pose_net(a, b), prior_net(a, b)) for a, b in pairs) / 4
        length_by_hand = sum(translation_length_prior(pose_net(a, b), prior_net(a, b)) for a, b in pairs) / 4
        direction_by_hand = sum(translation_direction_prior(pose_net(a, b), prior_net(a, b)) for a, b in pairs) / 4
    for k in ("photo", "smooth", "geometry"):
        torch.testing.assert_close(got[k], own[k])
    torch.testing.assert_close(got["rotation_prior"], by_hand)
    torch.testing.assert_close(got["translation_length_prior"], length_by_hand)
    torch.testing.assert_close(got["translation_direction_prior"], direction_by_hand)
    torch.testing.assert_close(got["total"], own["total"] + 0.7 * by_hand + 0.3 * length_by_hand
                               + 0.2 * direction_by_hand)
    assert by_hand > 0 and length_by_hand > 0 and direction_by_hand > 0
    only_length = dataclasses.replace(c, rotation_prior_weight=0.0, translation_direction_prior_weight=0.0)
    with torch.no_grad():
        got_length = train_mod.snippet_losses(disp_net, pose_net, batch, only_length, prior_net=prior_net)
    assert "rotation_prior" not in got_length and "translation_direction_prior" not in got_length
    torch.testing.assert_close(got_length["total"], own["total"] + 0.3 * length_by_hand)
    with torch.no_grad():  # the network itself as its prior: nothing to pay
        same = train_mod.snippet_losses(disp_net, pose_net, batch, c, prior_net=copy.deepcopy(pose_net))
    assert same["rotation_prior"] == 0 and same["translation_length_prior"] == 0
    assert same["translation_direction_prior"] == pytest.approx(0, abs=1e-4)  # eps: cos a hair below 1
    with pytest.raises(ValueError, match="needs the prior pose network"):
        train_mod.snippet_losses(disp_net, pose_net, batch, c)


@pytest.mark.parametrize("name", ["rotation_prior_weight", "translation_length_prior_weight",
                                  "translation_direction_prior_weight"])
def test_pose_prior_settings_are_checked(name):
    for bad in (-0.1, float("inf"), float("nan")):
        with pytest.raises(ValueError, match=f"{name} must be a finite number >= 0"):
            TrainConfig(**{name: bad}, init="x.pt")
    with pytest.raises(ValueError, match=f"{name} pulls the pose network .* give init"):
        TrainConfig(**{name: 1.0})
    for variant in ("supervised", "monodepth2", "sfmlearner"):
        with pytest.raises(ValueError, match="variants endosfm, no-attention, no-brightness, sc-sfmlearner"):
            TrainConfig(variant=variant, **{name: 1.0}, init="x.pt")
    with pytest.raises(ValueError, match=f"bn_stats_only trains no weight; .* \\({name}\\)"):
        TrainConfig(bn_stats_only=True, **{name: 1.0}, init="x.pt")
    assert not TrainConfig(**{name: 0.0}).pose_prior
    cfg = TrainConfig(variant="sc-sfmlearner", **{name: 2.0}, init="x.pt")
    assert getattr(cfg, name) == 2.0 and cfg.pose_prior


def test_a_run_with_both_pose_priors_logs_them_and_resumes_exactly(two_sequences, tmp_path, capsys):
    base = dict(data=[str(two_sequences)], epochs=1, batch_size=2, size=(64, 64), max_steps_per_epoch=2,
                collapse_restarts=0)
    train_mod.train(TrainConfig(out=str(tmp_path / "init"), **base), progress=False)
    init = str(tmp_path / "init" / "last.pt")
    run = TrainConfig(out=str(tmp_path / "r"), init=init, rotation_prior_weight=1.0,
                      translation_length_prior_weight=1.0, **base)
    metrics = train_mod.train(run, progress=False)
    for k in ("rotation_prior", "translation_length_prior"):
        assert np.isfinite(metrics[f"train/{k}"]) and metrics[f"train/{k}"] > 0, k
        assert np.isfinite(metrics[f"val/{k}"]), k
    full = train_mod.train(dataclasses.replace(run, epochs=2, out=str(tmp_path / "full")), progress=False)
    # The prior network is the --init network as the run began, also after --resume: not the
    # run's own weights, nor what the --init file holds by then (here: other weights).
    disp_net, pose_net = train_mod.build_models(run)
    for p in pose_net.parameters():
        p.data.add_(0.05)
    save_checkpoint(init, disp_net, pose_net, None, 0, run.to_dict(), {})
    more = train_mod.train(dataclasses.replace(run, epochs=2), resume=True, progress=False)
    for k in ("train/total", "train/rotation_prior", "val/rotation_prior", "train/translation_length_prior",
              "val/translation_length_prior", "val/photo"):
        assert more[k] == pytest.approx(full[k], rel=1e-6), k
    # Refused in one line, exit 2, nothing written: no --init, a supervised variant, several processes.
    for flag, word in (("--rotation-prior-weight", "rotation"), ("--translation-length-prior-weight", "translation"),
                       ("--translation-direction-prior-weight", "direction")):
        for extra in ([], ["--init", init, "--variant", "supervised"], ["--init", init, "--nproc", "2"]):
            out = tmp_path / "bad"
            code = learn_main(["train", "--data", str(two_sequences), "--out", str(out), flag, "1",
                               "--no-progress", *extra])
            err = capsys.readouterr().err.strip()
            assert code == 2 and len(err.splitlines()) == 1 and word in err, (flag, extra, err)
            assert not out.exists()


def test_freeze_bn_stats_keeps_the_stored_statistics_and_trains_the_weights(two_sequences, tmp_path, capsys):
    base = dict(data=[str(two_sequences)], epochs=1, batch_size=2, size=(64, 64), max_steps_per_epoch=2,
                collapse_restarts=0)
    train_mod.train(TrainConfig(out=str(tmp_path / "init"), **base), progress=False)
    init = tmp_path / "init" / "last.pt"
    run = TrainConfig(out=str(tmp_path / "r"), init=str(init), freeze_bn_stats=True, **base)
    train_mod.train(run, progress=False)
    start, end = torch.load(init, weights_only=True), torch.load(tmp_path / "r" / "last.pt", weights_only=True)
    for net in ("disp_net", "pose_net"):
        stats = [k for k in start[net] if k.endswith(("running_mean", "running_var", "num_batches_tracked"))]
        weights = [k for k in start[net] if k.endswith(".weight") and start[net][k].is_floating_point()]
        assert stats and all(torch.equal(start[net][k], end[net][k]) for k in stats), net
        assert any(not torch.equal(start[net][k], end[net][k]) for k in weights), net
    # Without the switch the same run moves the statistics (the test can fail).
    train_mod.train(dataclasses.replace(run, freeze_bn_stats=False, out=str(tmp_path / "moving")), progress=False)
    moving = torch.load(tmp_path / "moving" / "last.pt", weights_only=True)["pose_net"]
    means = [k for k in start["pose_net"] if k.endswith("running_mean")]
    assert not all(torch.equal(start["pose_net"][k], moving[k]) for k in means)
    # In training mode with the switch, a network computes what it computes in eval mode.
    disp_net, pose_net = train_mod.build_models(run)
    pose_net.train()
    freeze_batch_norm_statistics(pose_net)
    a, b = torch.rand(2, 3, 64, 64), torch.rand(2, 3, 64, 64)
    with torch.no_grad():
        frozen = pose_net(a, b)
        torch.testing.assert_close(frozen, pose_net.eval()(a, b))
    with pytest.raises(ValueError, match="freeze_bn_stats keeps the batch-norm statistics of trained networks"):
        TrainConfig(freeze_bn_stats=True)
    with pytest.raises(ValueError, match="bn_stats_only re-estimates .* contradicts it"):
        TrainConfig(freeze_bn_stats=True, bn_stats_only=True, init="x.pt")
    out = tmp_path / "bad"
    code = learn_main(["train", "--data", str(two_sequences), "--out", str(out), "--freeze-bn-stats", "--init",
                       str(init), "--nproc", "2", "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "--freeze-bn-stats" in err, err
    assert not out.exists()
