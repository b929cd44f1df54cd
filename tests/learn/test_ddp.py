"""Distributed training on the CPU (gloo, 2 processes): the global-batch statistics, one DDP
step against one process with the same global batch, rank 0 alone writing, exact resume, and
`learn train --nproc` errors."""

from __future__ import annotations

import builtins
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp
from torch import nn

import learn.train as train_mod
from learn.cli import main as learn_main
from learn.config import TrainConfig
from learn.ddp import batch
from learn.ddp.syncbn import SyncBatchNorm2d, convert_batchnorm
from learn.ddp.world import World, world_from_env
from synth.errors import ConfigError
from tests.conftest import render_small
from tests.paths import REPO

WORLD = 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _join(rank: int, port: int) -> None:
    os.environ.update(RANK=str(rank), WORLD_SIZE=str(WORLD), LOCAL_RANK=str(rank), MASTER_ADDR="127.0.0.1",
                      MASTER_PORT=str(port), OMP_NUM_THREADS="1")
    torch.set_num_threads(1)


# ---------------------------------------------------------------- global-batch statistics

def _inputs() -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    mask = (torch.rand(8, 1, 5, 5, generator=g) > 0.3).float()
    mask[4:] = 0.0  # rank 1 has no valid pixel in two of its images: uneven counts
    mask[6:, :, 0, 0] = 1.0
    return {"x": torch.randn(8, 3, 5, 5, generator=g) * 2 + 1, "w_out": torch.randn(8, 3, 5, 5, generator=g),
            "mask": mask, "items": torch.rand(5, generator=g)}


def _statistics(x: torch.Tensor, mask: torch.Tensor, items: torch.Tensor, w_out: torch.Tensor, bn: nn.Module,
                rank_items: slice) -> dict[str, torch.Tensor]:
    """Outputs and input gradients of each statistic on (this rank's part of) the batch."""
    out = {}
    xs = {name: x.clone().requires_grad_(True) for name in ("bn", "masked", "std", "items")}
    y = bn(xs["bn"])
    (y * w_out).sum().backward()
    out.update(bn_y=y.detach(), bn_grad_x=xs["bn"].grad, bn_grad_w=bn.weight.grad, bn_grad_b=bn.bias.grad,
               bn_running_mean=bn.running_mean.clone(), bn_running_var=bn.running_var.clone())
    m = batch.masked_mean(xs["masked"], mask)
    m.backward()
    out.update(masked=m.detach(), masked_grad=xs["masked"].grad)
    mean, std = batch.channel_mean_std(xs["std"])
    (mean.sum() + 3 * std.sum()).backward()
    out.update(mean=mean.detach(), std=std.detach(), std_grad=xs["std"].grad)
    it = items.clone().requires_grad_(True)
    s = batch.mean_of_items(list(it[rank_items]), it)
    s.backward()
    out["items_mean"] = s.detach()
    return out


def _bn(sync: bool) -> nn.Module:
    torch.manual_seed(1)
    bn = nn.BatchNorm2d(3)
    with torch.no_grad():
        bn.weight.uniform_(0.5, 1.5)
        bn.bias.uniform_(-1, 1)
    return convert_batchnorm(bn) if sync else bn


def _statistics_worker(rank: int, port: int, out_dir: str) -> None:
    _join(rank, port)
    dist.init_process_group("gloo", rank=rank, world_size=WORLD)
    try:
        data, half = _inputs(), slice(4 * rank, 4 * rank + 4)
        items = slice(0, 5) if rank == 0 else slice(5, 5)  # rank 1 has no items at all
        with batch.statistics_over(dist.new_group(backend="gloo")):
            res = _statistics(data["x"][half], data["mask"][half], data["items"], data["w_out"][half], _bn(True),
                              items)
        torch.save(res, Path(out_dir) / f"rank{rank}.pt")
    finally:
        dist.destroy_process_group()


def test_statistics_over_two_ranks_equal_the_whole_batch_in_one_process(tmp_path):
    mp.spawn(_statistics_worker, args=(_free_port(), str(tmp_path)), nprocs=WORLD)
    ranks = [torch.load(tmp_path / f"rank{r}.pt", weights_only=True) for r in range(WORLD)]
    data = _inputs()
    full = _statistics(data["x"], data["mask"], data["items"], data["w_out"], _bn(False), slice(0, 5))
    close = dict(atol=1e-5, rtol=1e-5)
    # Batch norm: outputs and input gradients per rank's half; parameter gradients summed over
    # ranks (DDP then averages the ranks' W * local contributions); running statistics identical.
    torch.testing.assert_close(torch.cat([r["bn_y"] for r in ranks]), full["bn_y"], **close)
    torch.testing.assert_close(torch.cat([r["bn_grad_x"] for r in ranks]), full["bn_grad_x"], **close)
    torch.testing.assert_close(sum(r["bn_grad_w"] for r in ranks), full["bn_grad_w"], **close)
    torch.testing.assert_close(sum(r["bn_grad_b"] for r in ranks), full["bn_grad_b"], **close)
    for r in ranks:
        torch.testing.assert_close(r["bn_running_mean"], full["bn_running_mean"], **close)
        torch.testing.assert_close(r["bn_running_var"], full["bn_running_var"], **close)
    # Scalars that every rank holds: the same value; each rank's input gradient is that of the sum
    # of all ranks' losses (W times the one-process gradient), which DDP's average divides by W.
    for key in ("masked", "mean", "std", "items_mean"):
        for r in ranks:
            torch.testing.assert_close(r[key], full[key], **close)
    for key in ("masked_grad", "std_grad"):
        torch.testing.assert_close(torch.cat([r[key] for r in ranks]), WORLD * full[key], **close)


def test_sync_batchnorm_keeps_state_dict_keys_and_is_batchnorm_without_a_group():
    plain, sync = _bn(False), _bn(True)
    assert isinstance(sync, SyncBatchNorm2d) and list(sync.state_dict()) == list(plain.state_dict())
    x = torch.randn(4, 3, 5, 5)
    torch.testing.assert_close(sync(x), plain(x), atol=0, rtol=0)
    net = nn.Sequential(nn.Conv2d(3, 3, 1), nn.BatchNorm2d(3))
    params = list(net.parameters())
    convert_batchnorm(net)
    assert isinstance(net[1], SyncBatchNorm2d) and all(a is b for a, b in zip(params, net.parameters(), strict=True))


def test_world_from_env():
    assert world_from_env({}) == World() and not World().distributed
    master = {"MASTER_ADDR": "127.0.0.1", "MASTER_PORT": "29500"}
    assert world_from_env({"WORLD_SIZE": "4", "RANK": "2", "LOCAL_RANK": "0", **master}) == World(2, 4, 0)
    for env in ({"WORLD_SIZE": "2"}, {"WORLD_SIZE": "2", "RANK": "x"}, {"WORLD_SIZE": "2", "RANK": "2"},
                {"WORLD_SIZE": "2", "RANK": "1"}):  # the last: no MASTER_ADDR (not started by torchrun)
        with pytest.raises(ConfigError):
            world_from_env(env)


# ---------------------------------------------------------------- training


@pytest.fixture(scope="module")
def two_sequences(tmp_path_factory):
    """Two different small sequences (copies of one would make a degenerate batch: its batch-norm
    gradient sums cancel so exactly that float32 rounding dominates them)."""
    root = tmp_path_factory.mktemp("ddp_data")
    for seed in (3, 5):
        assert render_small(root, frames=8, seed=seed) == 0
    return root


def _cfg(data: Path, out: Path, **kw) -> TrainConfig:
    base = dict(data=[str(data)], out=str(out), epochs=1, batch_size=4, size=(64, 64), max_steps_per_epoch=1)
    return TrainConfig(**{**base, **kw})


def _record_first_step_gradients(path: Path) -> None:
    """Save the gradients Adam sees at its first step (after DDP's averaging) to `path`."""
    real = torch.optim.Adam.step

    def step(self, *args, **kwargs):
        if not path.exists():
            grads = [p.grad.detach().clone() if p.grad is not None else None
                     for group in self.param_groups for p in group["params"]]
            torch.save(grads, path)
        return real(self, *args, **kwargs)

    torch.optim.Adam.step = step


def _record_writes(under: Path, log: list[str]) -> None:
    """Record every file opened for writing, replaced or folder made below `under`."""
    real_open, real_replace, real_makedirs = builtins.open, os.replace, os.makedirs
    under = str(under.resolve())

    def note(path) -> None:
        if str(Path(os.fspath(path)).resolve()).startswith(under):
            log.append(os.fspath(path))

    def opened(file, mode="r", *args, **kwargs):
        if isinstance(file, (str, os.PathLike)) and any(c in mode for c in "wax+"):
            note(file)
        return real_open(file, mode, *args, **kwargs)

    def replaced(src, dst, *args, **kwargs):
        note(dst)
        return real_replace(src, dst, *args, **kwargs)

    def made(name, *args, **kwargs):
        note(name)
        return real_makedirs(name, *args, **kwargs)

    builtins.open, os.replace, os.makedirs = opened, replaced, made


def _train_worker(rank: int, port: int, cfg: dict, record: str) -> None:
    _join(rank, port)
    record = Path(record)
    _record_first_step_gradients(record / f"grads{rank}.pt")
    writes: list[str] = []
    if rank != 0:
        _record_writes(Path(cfg["out"]), writes)
    train_mod.train(TrainConfig.from_dict(cfg), progress=False)
    if rank != 0:
        (record / f"writes{rank}.json").write_text(json.dumps(writes))


@pytest.mark.slow
@pytest.mark.gl  # renders its data
@pytest.mark.parametrize(("variant", "overall", "per_tensor"), [("endosfm", 1e-4, 0.02), ("supervised", 1e-2, 0.03)])
def test_two_process_step_equals_one_process_with_the_same_global_batch(two_sequences, tmp_path, monkeypatch,
                                                                        variant, overall, per_tensor):
    """One DDP step with 2 x 2 snippets gives the gradients (and so the weights) of one process
    with the batch of 4: batch order, batch norm, masked means, validation all global."""
    brightness = "reference" if variant == "endosfm" else None  # the batch-statistics brightness mode
    one = _cfg(two_sequences, tmp_path / "one", variant=variant, brightness=brightness)
    two = _cfg(two_sequences, tmp_path / "two", variant=variant, brightness=brightness)
    monkeypatch.setattr(torch.optim.Adam, "step", torch.optim.Adam.step)  # restored after the test
    _record_first_step_gradients(tmp_path / "grads_one.pt")
    train_mod.train(one, progress=False)
    mp.spawn(_train_worker, args=(_free_port(), two.to_dict(), str(tmp_path)), nprocs=WORLD)

    assert json.loads((tmp_path / "writes1.json").read_text()) == []  # rank 1 wrote nothing
    # Float32 rounding differs (sums in another order). Measured on this data against a float64
    # one-process gradient (the distributed arithmetic agrees with it to 1e-14 in float64): the
    # float32 one-process gradient is off by up to 0.6% (endosfm) and 1.2% (supervised: four pose
    # passes of 4 images, batch norms over 16 values at the last stage) in its worst tensor, the
    # two-process one by 0.6% and 0.4%. An error in the distributed arithmetic (a missing
    # reduction, a factor of 2) shows as 30-100%.
    g1 = torch.load(tmp_path / "grads_one.pt", weights_only=True)
    flat1 = torch.cat([g.flatten() for g in g1 if g is not None])
    for rank in range(WORLD):
        g2 = torch.load(tmp_path / f"grads{rank}.pt", weights_only=True)
        assert [g is None for g in g1] == [g is None for g in g2]
        flat2 = torch.cat([g.flatten() for g in g2 if g is not None])
        assert float((flat2 - flat1).norm()) <= overall * float(flat1.norm())
        for a, b in zip(g1, g2, strict=True):
            if a is not None:
                assert float((b - a).norm()) <= per_tensor * float(a.norm()) + 1e-12
    a = torch.load(tmp_path / "one" / "last.pt", weights_only=True)
    b = torch.load(tmp_path / "two" / "last.pt", weights_only=True)
    # Adam's first step moves each weight by about lr * sign(g): where a gradient element is
    # rounding noise (near 0), its sign, and so that weight, may differ by up to 2 lr. Such
    # elements must be rare; the others agree far below lr.
    diff = torch.cat([(b[net][k].double() - a[net][k].double()).abs().flatten() for net in ("disp_net", "pose_net")
                      for k in a[net]])
    assert float((diff > 0.1 * one.lr).double().mean()) <= 1e-3
    ma = json.loads((tmp_path / "one" / "metrics.jsonl").read_text())
    mb = json.loads((tmp_path / "two" / "metrics.jsonl").read_text())
    assert ma.keys() == mb.keys()
    for key in ma:
        if key != "train/images_per_s":
            assert mb[key] == pytest.approx(ma[key], rel=1e-4, abs=1e-7), key


def _learn(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-m", "learn", *args], capture_output=True, text=True, env=env,
                          cwd=REPO, timeout=600)


@pytest.mark.slow
@pytest.mark.gl  # renders its data
def test_nproc_run_resumes_exactly_and_reports_errors_in_one_line(two_sequences, tmp_path):
    common = ["--data", str(two_sequences), "--batch-size", "4", "--size", "64", "64", "--steps-per-epoch", "1",
              "--no-progress", "--nproc", "2"]
    full = _learn("train", *common, "--out", str(tmp_path / "full"), "--epochs", "2")
    assert full.returncode == 0, full.stderr
    assert sorted(p.name for p in (tmp_path / "full").iterdir()) == [
        "best.pt", "config.json", "last.pt", "metrics.jsonl", "tensorboard"]
    part = _learn("train", *common, "--out", str(tmp_path / "part"), "--epochs", "1")
    assert part.returncode == 0, part.stderr
    resumed = _learn("train", *common, "--out", str(tmp_path / "part"), "--epochs", "2", "--resume")
    assert resumed.returncode == 0, resumed.stderr
    a = torch.load(tmp_path / "full" / "last.pt", weights_only=True)
    b = torch.load(tmp_path / "part" / "last.pt", weights_only=True)
    assert a["epoch"] == b["epoch"] == 1
    for net in ("disp_net", "pose_net"):
        for key in a[net]:
            torch.testing.assert_close(a[net][key], b[net][key], atol=1e-6, rtol=1e-5)

    # Every rank finds the run already there: one line (rank 0's), exit 2, nothing changed.
    before = (tmp_path / "full" / "last.pt").read_bytes()
    again = _learn("train", *common, "--out", str(tmp_path / "full"), "--epochs", "2")
    assert again.returncode == 2 and again.stderr.strip().count("\n") == 0, again.stderr
    assert "already holds a run" in again.stderr and (tmp_path / "full" / "last.pt").read_bytes() == before


def test_nproc_errors_before_launching(tmp_path, capsys):
    for extra, words in ((["--batch-size", "3"], "multiple of 2"),
                         (["--device", "cuda"], "cuda")):
        code = learn_main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "o"), "--nproc", "2", *extra])
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1 and words in err, err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
@pytest.mark.gl  # renders its data
def test_sigterm_to_an_nproc_run_stops_every_rank_with_one_line(two_sequences, tmp_path):
    out = tmp_path / "run"
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-m", "learn", "train", "--data", str(two_sequences), "--out", str(out),
                             "--epochs", "100", "--batch-size", "4", "--size", "64", "64", "--steps-per-epoch", "1",
                             "--no-progress", "--nproc", "2"], stderr=subprocess.PIPE, text=True, env=env, cwd=REPO,
                            start_new_session=True)
    deadline = time.monotonic() + 120
    while not (out / "last.pt").exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert (out / "last.pt").exists(), "no epoch finished"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and err.strip().splitlines() == [
        "learn: stopped by SIGTERM; `learn train --resume` continues from the last finished epoch"], err
    left = subprocess.run(["pgrep", "-f", str(out)], capture_output=True, text=True).stdout.split()
    assert left == []  # no rank left behind
    assert torch.load(out / "last.pt", weights_only=True)["epoch"] >= 0  # a whole checkpoint
