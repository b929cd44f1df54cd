"""Hostile but fair uses of learn's output folders (the hostile-input campaign's run cases):
--out inside an input, two trainings into one run folder, a full disk during a checkpoint,
SIGTERM and Ctrl-C, one-line argparse errors, unbounded sizes, --keep, flat depth.

Each must end in one line on stderr with the documented exit code and leave nothing behind
(no .partial-*, no .tmp-*, no lock file; --out absent or unchanged). GL-free and tiny: 32x32
hand-written sequences (tests/learn/hostile_data.py), one-step trainings."""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

import learn.evaluate as evaluate_mod
import learn.train as train_mod
from learn.cli import main as learn_main
from learn.config import TrainConfig
from learn.ddp.world import World
from learn.outdir import RUN_LOCK_FILE, RunLock, RunLockedError, run_lock_holder
from tests.learn.hostile_data import PY_ENV, ROOT, TINY, make_sequence, snapshot


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("runs") / "data"
    make_sequence(root / "a", size=32, seed=1)
    make_sequence(root / "b", size=32, seed=2)
    return root


@pytest.fixture(scope="module")
def run(data, tmp_path_factory) -> Path:
    """A finished one-epoch run that kept only last.pt (--keep last), then given a best.pt for
    the readers (a weights-only copy: a third of last.pt, read three times faster)."""
    out = tmp_path_factory.mktemp("run") / "r"
    assert learn_main(["train", "--data", str(data), "--out", str(out), *TINY, "--keep", "last"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["config.json", "last.pt", "metrics.jsonl", "tensorboard"]
    last = torch.load(out / "last.pt", weights_only=True)
    torch.save({**last, "optimizer": {}}, out / "best.pt")
    return out


def one_line(capsys_or_text, *words: str) -> str:
    err = capsys_or_text if isinstance(capsys_or_text, str) else capsys_or_text.readouterr().err
    assert err.count("\n") == 1 and err.startswith("learn"), err
    for w in words:
        assert w in err, (w, err)
    return err


def listing(root: Path) -> dict[str, tuple[int, int]]:
    """Every file under root with its size and mtime (the checkpoints are too big to compare by content)."""
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted(root.rglob("*")) if p.is_file()}


def leftovers(root: Path) -> list[str]:
    """Staging folders, temporary checkpoints and lock files anywhere under root."""
    return sorted(str(p) for p in root.rglob(".*") if ".partial-" in p.name or p.name.startswith(".tmp-")
                  or p.name == RUN_LOCK_FILE)


# --- 1. output paths ---------------------------------------------------------------------------


def test_no_command_writes_into_its_input_a_sequence_or_a_run(data, run, tmp_path, capsys):
    before, kept = snapshot(data), listing(run)
    other = make_sequence(tmp_path / "other", n=3, size=32)
    seq, ckpt = data / "a", str(run / "best.pt")
    infer = ["infer", "--checkpoint", ckpt, "--data", str(seq), "--no-progress", "--threads", "1"]
    ev = ["eval", "--checkpoint", ckpt, "--data", str(data), "--no-progress", "--threads", "1"]
    train = ["train", "--data", str(data), *TINY]
    report = tmp_path / "report"
    report.mkdir()
    (report / "results.json").write_text("{}")
    cases = [
        (infer, seq, "is the input"),  # the campaign's case: cam.txt replaced by the network's intrinsics
        (infer, seq / "depth", "lies inside the input"),
        (infer, run / "pred", "lies inside the input"),  # the checkpoint's folder
        (infer, other, "is a sequence folder"),
        (infer, run / "best.pt", "is the input"),  # the checkpoint itself
        (ev, data, "is the input"),
        (ev, seq / "ev", "lies inside the input"),
        (ev, run, "is the input"),
        (ev, other / "ev", "lies inside the sequence folder"),
        (train, seq, "lies inside the input"),
        (train, other, "is a sequence folder"),
        (train, run / "sub", "lies inside the run folder"),
        (["experiment", str(ROOT / "experiments" / "smoke.yaml")], seq / "x", "lies inside the sequence folder"),
        (["report", str(report)], report / "results.md", "lies inside the input"),
        (["report", str(report)], other / "results.md", "lies inside the sequence folder"),
    ]
    for argv, out, words in cases:
        assert learn_main([*argv, "--out", str(out)]) == 2, (argv, out)
        one_line(capsys, "--out", out.name, words, "choose a")  # the guard cuts long paths in the middle
    assert snapshot(data) == before and listing(run) == kept
    assert sorted(p.name for p in other.iterdir()) == ["Frames", "Pixelwise Depths", "Poses", "cam.txt"]
    assert sorted(p.name for p in report.iterdir()) == ["results.json"] and not leftovers(tmp_path)


def test_odd_output_paths_are_one_line(data, run, tmp_path, capsys):
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    ckpt = str(run / "best.pt")
    paths = (("/proc/self/learn-out", "/proc is the kernel's"), (tmp_path / "dangling", "is a dangling symlink"),
             (tmp_path / "dangling" / "sub", "is a dangling symlink"), (tmp_path / "loop", "a symlink loop"))
    for argv, cases in ((["train", "--data", str(data), *TINY], paths[:1]),  # each train builds its networks first
                        (["infer", "--checkpoint", ckpt, "--data", str(data / "a"), "--no-progress"], paths),
                        (["eval", "--checkpoint", ckpt, "--data", str(data), "--no-progress"], paths),
                        (["report", str(tmp_path)], paths)):
        for out, words in cases:
            assert learn_main([*argv, "--out", str(out)]) == 2, (argv, out)
            one_line(capsys, words)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dangling", "loop"]


# --- 2. one training per run folder --------------------------------------------------------------


def _hold_lock(folder: Path) -> subprocess.Popen:
    """Another process holding the training lock of `folder` (as a running learn train does)."""
    code = ("import sys, time\nfrom learn.outdir import RunLock\nwith RunLock(sys.argv[1]):\n"
            "    print('locked', flush=True)\n    time.sleep(120)\n")
    proc = subprocess.Popen([sys.executable, "-c", code, str(folder)], stdout=subprocess.PIPE, text=True, env=PY_ENV,
                            cwd=ROOT)
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_a_second_training_into_a_run_folder_is_refused_naming_the_first(data, run, tmp_path, capsys):
    part = tmp_path / "part"
    shutil.copytree(run, part)
    kept = listing(part)
    holder = _hold_lock(part)
    try:
        assert run_lock_holder(part) == f"pid {holder.pid}"
        for extra in ([], ["--resume", "--epochs", "2"]):
            assert learn_main(["train", "--data", str(data), "--out", str(part), *TINY, *extra]) == 2
            one_line(capsys, f"run folder '{part}' is in use by another learn train (pid {holder.pid})",
                     "wait for it to finish")
        fresh = tmp_path / "fresh"
        with RunLock(fresh):  # a training that has just started: no file yet but the lock
            with pytest.raises(RunLockedError, match=f"pid {os.getpid()}"):
                RunLock(fresh).acquire()
        assert not (fresh / RUN_LOCK_FILE).exists()
        # Evaluating a checkpoint of a run in training works (checkpoints are replaced atomically)
        # and says so in one line and in the report.
        ev = tmp_path / "ev"
        assert learn_main(["eval", "--checkpoint", str(part / "best.pt"), "--data", str(data / "a"), "--out",
                           str(ev), "--no-progress", "--threads", "1"]) == 0
        one_line(capsys, "learn: warning:", f"belongs to a run that learn train (pid {holder.pid}) is still training",
                 "latest finished epoch")
        report, result = (ev / "report.md").read_text(), json.loads((ev / "metrics.json").read_text())
        assert "still training" in report and "still training" in result["warning"]
        # An untrained network's depth is not flat (spread 0.003-0.005, learn.health): no such warning.
        assert "flat depth" not in report and "flat depth" not in result["warning"]
        assert result["depth_spread"]["sequences"]["a"] > result["depth_spread"]["collapse_threshold"]
    finally:
        holder.send_signal(signal.SIGINT)  # ends its `with RunLock`: the lock file goes
        holder.wait(timeout=30)
    assert listing(part) == kept
    # Free again: a plain train into the finished run is refused as before (no --resume).
    assert learn_main(["train", "--data", str(data), "--out", str(part), *TINY]) == 2
    one_line(capsys, "already holds a run; use --resume")
    assert listing(part) == kept and not leftovers(tmp_path)


# --- 3. a full disk while a checkpoint is written ------------------------------------------------


def _full_disk(monkeypatch) -> None:
    def save(obj, f, *args, **kwargs):  # writes a little, then the disk is full
        if isinstance(f, (str, os.PathLike)):
            f = open(f, "wb")  # noqa: SIM115 - closed by the caller's clean-up (or the garbage collector)
        f.write(b"\0" * 65536)
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(torch, "save", save)


def test_a_full_disk_during_a_checkpoint_is_one_line_and_leaves_no_temporary_file(data, run, tmp_path, monkeypatch,
                                                                                  capsys):
    part = tmp_path / "part"
    shutil.copytree(run, part, ignore=shutil.ignore_patterns("best.pt"))  # a --keep last run
    last = listing(part)["last.pt"]
    _full_disk(monkeypatch)
    # A resumed run: its last.pt (epoch 0) stays whole, the hint says how to continue.
    assert learn_main(["train", "--data", str(data), "--out", str(part), *TINY, "--epochs", "2", "--resume"]) == 2
    one_line(capsys, f"learn: error: cannot write {part / 'last.pt'}: No space left on device (ENOSPC)",
             "is whole (the last finished epoch)", "`learn train --resume`")
    assert listing(part)["last.pt"] == last and not leftovers(tmp_path)
    # A new run: nothing to keep, the run folder is removed.
    fresh = tmp_path / "deep" / "fresh"
    assert learn_main(["train", "--data", str(data), "--out", str(fresh), *TINY]) == 2
    one_line(capsys, f"cannot write {fresh / 'last.pt'}: No space left on device", "no epoch was kept")
    assert not (tmp_path / "deep").exists() and not leftovers(tmp_path)
    monkeypatch.undo()
    assert torch.load(part / "last.pt", weights_only=True)["epoch"] == 0
    # learn eval: the staged output goes, --out stays absent.
    real_write = Path.write_text

    def write_text(self, *args, **kwargs):
        if self.name == "metrics.json":
            raise OSError(errno.ENOSPC, "No space left on device", str(self))
        return real_write(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", write_text)
    out = tmp_path / "ev"
    assert learn_main(["eval", "--checkpoint", str(run / "best.pt"), "--data", str(data / "a"), "--out", str(out),
                       "--no-progress", "--threads", "1"]) == 2
    one_line(capsys, "metrics.json: No space left on device (ENOSPC)", f"nothing was written to {out}")
    assert not out.exists() and not leftovers(tmp_path)


# --- 4. SIGTERM and Ctrl-C --------------------------------------------------------------------------


SLOW_EVAL = """
import sys, time
import learn.evaluate as ev
real = ev.evaluate_sequence
def slow(*args, **kwargs):
    out = real(*args, **kwargs)
    print("staged", flush=True)  # the figures are in the staging folder
    time.sleep(120)
    return out
ev.evaluate_sequence = slow
from learn.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_sigterm_of_eval_leaves_no_staging_folder(data, run, tmp_path):
    out = tmp_path / "ev"
    proc = subprocess.Popen([sys.executable, "-c", SLOW_EVAL, "eval", "--checkpoint", str(run / "best.pt"), "--data",
                             str(data / "a"), "--out", str(out), "--no-progress", "--threads", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=PY_ENV, cwd=ROOT)
    try:
        assert proc.stdout.readline().strip() == "staged"
        assert any(p.name.startswith(".ev.partial-") for p in tmp_path.iterdir())
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143
    one_line(err, f"learn: stopped by SIGTERM; nothing was written to {out}")
    assert list(tmp_path.iterdir()) == []


def _stop_in_epoch(monkeypatch, stop_epoch: int, how: str) -> None:
    real = train_mod.train_epoch

    def train_epoch(*args, **kwargs):
        if args[5] == stop_epoch:
            if how == "sigterm":
                os.kill(os.getpid(), signal.SIGTERM)  # handled as an exception by learn's main
                time.sleep(10)
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(train_mod, "train_epoch", train_epoch)


@pytest.mark.parametrize(("how", "code", "words"), [("sigterm", 143, "learn: stopped by SIGTERM"),
                                                    ("ctrl-c", 130, "learn: interrupted")])
def test_sigterm_and_ctrl_c_of_train(how, code, words, data, run, tmp_path, monkeypatch, capsys):
    before = signal.getsignal(signal.SIGTERM)  # SIG_DFL, or pytest-xdist's handler in a worker
    part = tmp_path / "part"
    shutil.copytree(run, part, ignore=shutil.ignore_patterns("best.pt"))  # a --keep last run
    last = listing(part)["last.pt"]
    _stop_in_epoch(monkeypatch, 1, how)
    assert learn_main(["train", "--data", str(data), "--out", str(part), *TINY, "--epochs", "2", "--resume"]) == code
    one_line(capsys, f"{words}; `learn train --resume` continues from the last finished epoch")
    assert listing(part)["last.pt"] == last and not leftovers(tmp_path)
    # Stopped in the first epoch of a new run: nothing to resume, no run folder left.
    _stop_in_epoch(monkeypatch, 0, how)
    assert learn_main(["train", "--data", str(data), "--out", str(tmp_path / "new" / "r"), *TINY]) == code
    one_line(capsys, f"{words}; no epoch had finished, so no run was kept")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["part"]
    assert signal.getsignal(signal.SIGTERM) is before  # restored


def test_ctrl_c_of_eval_and_infer_leaves_out_as_it_was(data, run, tmp_path, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(evaluate_mod, "evaluate_sequence", interrupted)
    monkeypatch.setattr("learn.infer.atomic_write_bytes", interrupted)
    out = tmp_path / "out"
    for argv in (["eval", "--data", str(data)], ["infer", "--data", str(data / "a")]):
        assert learn_main([*argv, "--checkpoint", str(run / "best.pt"), "--out", str(out), "--no-progress",
                           "--threads", "1"]) == 130
        one_line(capsys, f"learn: interrupted; nothing was written to {out}")
        assert list(tmp_path.iterdir()) == []


# --- 5. one-line argparse errors; --resume names the differing settings -------------------------


@pytest.mark.parametrize(("argv", "words"), [
    (["train", "--data", "d", "--threads", "0"], "learn train: argument --threads: must be a whole number in 1..256"),
    (["train", "--data", "d", "--threads", "1000"], "got 1000"),
    (["train", "--data", "d", "--nproc", "0"], "argument --nproc"),
    (["train", "--data", "d", "--epochs", "two"], "argument --epochs: invalid int value: 'two'"),
    (["train", "--data", "d", "--keep", "all"], "argument --keep: invalid choice: 'all'"),
    (["train"], "the following arguments are required: --data"),
    (["eval", "--data", "d", "--out", "o"], "learn eval: the following arguments are required: --checkpoint"),
    (["infer", "--bogus"], "learn infer: "),
    (["metrics", "--gt"], "learn metrics: argument --gt"),
    (["report"], "learn report: "),
    (["frobnicate"], "learn: argument COMMAND: invalid choice"),
    ([], "learn: the following arguments are required: COMMAND"),
])
def test_argparse_errors_are_one_line(argv, words, capsys):
    with pytest.raises(SystemExit) as exit_:
        learn_main(argv)
    assert exit_.value.code == 2
    err = one_line(capsys, "learn: error: ", words)
    assert err.rstrip().endswith("--help)"), err


def test_resume_with_other_settings_names_each_of_them(data, run, capsys):
    kept = listing(run)
    assert learn_main(["train", "--data", str(data), "--out", str(run), *TINY, "--resume", "--variant",
                       "no-attention"]) == 2
    err = one_line(capsys, "cannot --resume", "variant 'endosfm' -> 'no-attention'")
    assert "disp_net" not in err and "state_dict" not in err and "Missing key" not in err
    assert learn_main(["train", "--data", str(data), "--out", str(run), *TINY, "--resume", "--variant", "sfmlearner",
                       "--lr", "0.001", "--skip", "2"]) == 2
    one_line(capsys, "variant 'endosfm' -> 'sfmlearner'", "lr 0.0001 -> 0.001", "skip 1 -> 2")
    assert listing(run) == kept


# --- 6. unbounded sizes ---------------------------------------------------------------------------


def test_unbounded_numbers_are_refused_naming_the_flag_and_the_range(data, run, tmp_path, capsys):
    out = tmp_path / "o"
    for extra, words in ((["--size", "32000", "32000"], "--size must be H W, multiples of 32 in 64..2048, got 32000"),
                         (["--size", "32", "64"], "--size must be"),  # the networks need 64
                         (["--batch-size", "100000"], "--batch-size must be <= 4096, got 100000"),
                         (["--batch-size", "50"], "--batch-size 50 is larger than the"),
                         (["--epochs", "1000000000"], "--epochs must be <= 100000"),
                         (["--epochs", "0"], "--epochs must be >= 1, got 0 (a whole number in 1..100000)"),
                         (["--steps-per-epoch", "0"], "--steps-per-epoch must be >= 1"),
                         (["--workers", "1000"], "--workers must be <= 64"),
                         (["--seed", "-1"], "--seed must be >= 0"),
                         (["--skip", "0"], "--skip must be >= 1"),
                         (["--warmup-steps", "-5"], "--warmup-steps must be >= 0"),
                         (["--collapse-restarts", "1000"], "--collapse-restarts must be <= 100"),
                         (["--lr", "inf"], "--lr must be a finite number > 0, got inf"),
                         (["--lr", "-1"], "--lr must be a finite number > 0"),
                         (["--rotation-prior-weight", "nan"], "--rotation-prior-weight must be a finite number >= 0")):
        assert learn_main(["train", "--data", str(data), "--out", str(out), *TINY, *extra]) == 2, extra
        err = one_line(capsys, words)
        if extra == ["--batch-size", "50"]:
            assert "training snippets of --data: give at most" in err, err
    ckpt = str(run / "best.pt")
    for extra, words in ((["--max-depth", "inf"], "--max-depth must be a finite number > 0"),
                         (["--max-depth", "nan"], "--max-depth must be a finite number > 0"),
                         (["--depth-scale", "-1"], "--depth-scale must be a finite number > 0")):
        assert learn_main(["eval", "--checkpoint", ckpt, "--data", str(data), "--out", str(out), *extra]) == 2
        one_line(capsys, words)
    with pytest.raises(ValueError, match="photo_weight must be a finite number >= 0"):
        TrainConfig(photo_weight=float("inf"))
    assert not out.exists() and not leftovers(tmp_path)


# --- 7. checkpoints: best.pt weights only, --keep ----------------------------------------------------


def test_keep_best_leaves_a_weights_only_best_pt_that_eval_and_infer_read(data, run, tmp_path, capsys):
    out = tmp_path / "best"
    assert learn_main(["train", "--data", str(data), "--out", str(out), *TINY, "--keep", "best"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["best.pt", "config.json", "metrics.jsonl", "tensorboard"]
    best = torch.load(out / "best.pt", weights_only=True)
    assert best["optimizer"] == {} and "rotation_prior_net" not in best and best["epoch"] == 0
    assert (out / "best.pt").stat().st_size < 0.4 * (run / "last.pt").stat().st_size  # no Adam moments
    capsys.readouterr()
    assert learn_main(["infer", "--checkpoint", str(out / "best.pt"), "--data", str(data / "a"), "--out",
                       str(tmp_path / "pred"), "--no-progress", "--threads", "1"]) == 0
    assert (tmp_path / "pred" / "cam.txt").is_file() and capsys.readouterr().err == ""
    # Not resumable (no last.pt), and still a run: a plain train into it is refused.
    kept = listing(out)
    assert learn_main(["train", "--data", str(data), "--out", str(out), *TINY, "--resume"]) == 2
    one_line(capsys, "no last.pt in it", "--keep best")
    assert learn_main(["train", "--data", str(data), "--out", str(out), *TINY]) == 2
    one_line(capsys, "already holds a run")
    assert listing(out) == kept and not leftovers(tmp_path)


# --- 8. DDP runs record their process count -----------------------------------------------------------


def test_config_json_records_the_process_count_of_a_ddp_run():
    cfg = TrainConfig(data=["d"], out="o")
    assert train_mod.run_record(cfg, (32, 32), World(0, 2, 0))["world_size"] == 2
    one = train_mod.run_record(cfg, (32, 32), World())
    assert "world_size" not in one and one["resolved_size"] == [32, 32]  # one process: as before


# --- 9. flat depth ----------------------------------------------------------------------------------------


def test_eval_warns_when_the_depth_is_flat(data, run, tmp_path, monkeypatch, capsys):
    ckpt, seq = str(run / "best.pt"), str(data / "a")
    real = evaluate_mod.predict_sequence

    def flat(*args, **kwargs):  # a collapsed depth network: one depth everywhere
        for i, img, depth, pose in real(*args, **kwargs):
            yield i, img, depth * 0 + 0.05, pose

    monkeypatch.setattr(evaluate_mod, "predict_sequence", flat)
    out = tmp_path / "flat"
    assert learn_main(["eval", "--checkpoint", ckpt, "--data", seq, "--out", str(out), "--no-progress",
                       "--threads", "1"]) == 0
    captured = capsys.readouterr()
    one_line(captured.err, "learn: warning: flat depth", "on 1 of 1 sequence(s)", "< 0.0001")
    assert json.loads(captured.out)  # the metrics line still comes
    assert "**Warning: flat depth" in (out / "report.md").read_text()
