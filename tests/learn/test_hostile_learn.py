"""Hostile but fair inputs to `learn` (issue 16, Learning and Silent bad data): each must give
one line on stderr with the documented exit code, write nothing to --out and change no input.

GL-free: the sequences are hand-written folders (tests/learn/hostile_data.py)."""

from __future__ import annotations

import json
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import learn.train as train_mod
from learn.cli import _parser, default_threads
from learn.cli import main as learn_main
from learn.config import TrainConfig
from synth.errors import ConfigError
from synth.io.poses import read_tum, write_tum
from tests.learn.hostile_data import PY_ENV, ROOT, TINY, make_sequence, poses_along_z, snapshot


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("hostile") / "data"
    make_sequence(root / "a", seed=1)
    make_sequence(root / "b", seed=2)
    return root


@pytest.fixture(scope="module")
def run(data, tmp_path_factory) -> Path:
    """A finished one-epoch run (constant learning rate)."""
    out = tmp_path_factory.mktemp("run") / "r"
    assert learn_main(["train", "--data", str(data), "--out", str(out), *TINY]) == 0
    return out


def one_line(capsys, *words: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("learn"), err
    for w in words:
        assert w in err, (w, err)
    return err


def copy_of(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


# --- checkpoints: text, truncated, empty, foreign, malicious pickles --------------------------


class Payload:
    """A pickle that would create `marker` when unpickled without weights_only."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def bad_checkpoints(folder: Path, good: Path) -> dict[str, tuple[Path, str]]:
    folder.mkdir(exist_ok=True)
    marker = folder / "EXECUTED"
    files = {
        "text": (b"hello, I am a text file\n", "not a"),
        "truncated": (good.read_bytes()[: good.stat().st_size // 2], "not a"),
        "empty": (b"", "not a"),
        "pickle2": (pickle.dumps(Payload(marker), protocol=2), "refused unsafe content"),
        "pickle5": (pickle.dumps(Payload(marker), protocol=5), "not a"),  # refused at its first opcode
    }
    out = {}
    for name, (content, words) in files.items():
        (folder / f"{name}.pt").write_bytes(content)
        out[name] = (folder / f"{name}.pt", words)
    torch.save(Payload(marker), folder / "zip_pickle.pt")
    out["zip_pickle"] = (folder / "zip_pickle.pt", "refused unsafe content")
    torch.save({"epoch": 0, "weights": torch.zeros(2)}, folder / "foreign.pt")
    out["foreign"] = (folder / "foreign.pt", "not a")
    return out


@pytest.mark.parametrize("command", ["infer", "eval", "resume", "pretrained"])
def test_bad_checkpoints_are_one_line_and_run_nothing(command, data, run, tmp_path, capsys):
    before = snapshot(data)
    for name, (ckpt, words) in bad_checkpoints(tmp_path / "ckpts", run / "last.pt").items():
        out = tmp_path / f"out_{name}"
        if command == "infer":
            argv = ["infer", "--checkpoint", str(ckpt), "--data", str(data / "a"), "--out", str(out)]
        elif command == "eval":
            argv = ["eval", "--checkpoint", str(ckpt), "--data", str(data), "--out", str(out)]
        elif command == "resume":
            copy_of(run, out)
            shutil.copy(ckpt, out / "last.pt")
            argv = ["train", "--data", str(data), "--out", str(out), *TINY, "--resume"]
        else:
            argv = ["train", "--data", str(data), "--out", str(out), *TINY, "--pretrained", str(ckpt)]
        kept = snapshot(out) if out.exists() else None
        assert learn_main([*argv, "--no-progress"]) == 2, name
        err = one_line(capsys, str(ckpt) if command != "resume" else "last.pt", words)
        if command == "pretrained" and words == "not a":
            assert "not a pretrained weights file" in err, err
        elif words == "not a":
            assert "not a checkpoint of this project" in err, err
        assert (snapshot(out) == kept) if kept is not None else not out.exists(), name
    assert not (tmp_path / "ckpts" / "EXECUTED").exists()
    assert snapshot(data) == before


# --- PyTorch missing; `| head` -------------------------------------------------------------


NO_TORCH = """
import sys


class NoTorch:  # as if torch were not installed (sys.modules['torch'] = None confuses scipy)
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "torch":
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)


sys.meta_path.insert(0, NoTorch())
from learn.cli import main
sys.exit(main(ARGV))
"""


def _run_without_torch(argv: list[str]) -> subprocess.CompletedProcess:
    code = NO_TORCH.replace("ARGV", repr(argv))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=PY_ENV, cwd=ROOT,
                          timeout=120)


def test_without_torch_one_line_install_hint_and_metrics_still_works(data, tmp_path):
    seq = str(data / "a")
    cases = {"train": ["train", "--data", str(data), "--out", str(tmp_path / "o")],
             "infer": ["infer", "--checkpoint", "x.pt", "--data", seq, "--out", str(tmp_path / "o")],
             "eval": ["eval", "--checkpoint", "x.pt", "--data", seq, "--out", str(tmp_path / "o")],
             "experiment": ["experiment", "experiments/smoke.yaml", "--out", str(tmp_path / "o")]}
    for command, argv in cases.items():
        done = _run_without_torch(argv)
        assert done.returncode == 2, (command, done.stderr)
        assert done.stderr.count("\n") == 1 and "pip install 'endosynth[learn]'" in done.stderr, done.stderr
        assert done.stderr.startswith(f"learn: error: learn {command} needs PyTorch"), done.stderr
        assert not (tmp_path / "o").exists()
    tum = str(data / "a" / "Poses" / "trajectory_tum.txt")
    done = _run_without_torch(["metrics", "--gt", tum, "--est", tum])
    assert done.returncode == 0 and done.stderr == "" and json.loads(done.stdout)["frames"] == 6


@pytest.mark.parametrize("module", ["learn.cli metrics", "learn.metrics.cli"])
def test_metrics_into_a_closed_pipe_ends_quietly(module, data):
    tum = str(data / "a" / "Poses" / "trajectory_tum.txt")
    proc = subprocess.Popen([sys.executable, "-m", *module.split(), "--gt", tum, "--est", tum],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=PY_ENV, cwd=ROOT)
    proc.stdout.close()  # the reader is gone before the JSON is written: `| head -c 0`
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 141 and err == "", err
    proc.stderr.close()
    done = subprocess.run(f"{sys.executable} -m {module} --gt {tum} --est {tum} | head -c 10", shell=True,
                          capture_output=True, text=True, env=PY_ENV, cwd=ROOT, timeout=60)
    assert done.stderr == "" and len(done.stdout) == 10


# --- silent bad data: pose files ----------------------------------------------------------


def _corrupt_csv(seq: Path, row: int, column: int, value: str) -> Path:
    csv = seq / "Poses" / "colon_position_rotation.csv"
    lines = csv.read_text().splitlines()
    cells = lines[row].split(",")
    cells[column] = value
    lines[row] = ",".join(cells)
    csv.write_text("\n".join(lines) + "\n")
    return csv


@pytest.mark.parametrize("value, words", [("abc", "rY 'abc' is not a number"), ("nan", "rY is nan"),
                                          ("-inf", "rY is -inf"), ("", "rY '' is not a number")])
def test_pose_csv_with_a_bad_cell_is_refused_before_training(value, words, data, tmp_path, capsys):
    bad = tmp_path / "bad"
    copy_of(data, bad)
    csv = _corrupt_csv(bad / "b", 3, 4, value)
    before = snapshot(bad)
    out = tmp_path / "run"
    assert learn_main(["train", "--data", str(bad), "--out", str(out), *TINY]) == 2
    one_line(capsys, str(csv), "row 3 (line 4)", words)
    assert not out.exists() and snapshot(bad) == before
    assert learn_main(["metrics", "--gt", str(csv), "--est", str(csv)]) == 2
    one_line(capsys, str(csv), "row 3", words)


def test_tum_with_a_bad_cell_or_short_row_is_refused(data, tmp_path, capsys):
    tum = tmp_path / "t.txt"
    good = (data / "a" / "Poses" / "trajectory_tum.txt").read_text().splitlines()
    for row, words in (("0.3 0 0 x 0 0 0 1", "tz 'x' is not a number"), ("0.3 0 0 0 0 0 nan 1", "qz is nan"),
                       ("0.3 0 0 0 0 0 1", "7 values, expected 8"), ("0.3 0 0 0 0 0 0 0", "zero-length quaternion")):
        tum.write_text("\n".join([*good[:3], row, *good[3:]]) + "\n")
        assert learn_main(["metrics", "--gt", str(tum), "--est", str(tum)]) == 2
        one_line(capsys, str(tum), words)


def _gt_and_est(tmp_path: Path, n: int = 60) -> tuple[Path, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    poses = poses_along_z(n)
    poses[:, :3, 3] += rng.normal(scale=1e-3, size=(n, 3))
    times = np.arange(n) / 10.0
    write_tum(tmp_path / "gt.txt", times, poses)
    return tmp_path / "gt.txt", times, poses


def test_metrics_partial_swapped_and_duplicate_timestamps(tmp_path, capsys):
    gt, times, poses = _gt_and_est(tmp_path)
    est = tmp_path / "est.txt"
    write_tum(est, times[10:50], poses[10:50])  # 40 of 60 rows
    assert learn_main(["metrics", "--gt", str(gt), "--est", str(est)]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["matched"] == {"poses": 40, "gt_poses": 60, "est_poses": 40, "max_dt_s": 0.001}
    assert captured.err.count("\n") == 1 and "note: scored the 40 poses matched within --max-dt 0.001 s" in captured.err
    assert "60 in" in captured.err
    lines = est.read_text().splitlines()
    swapped = lines[:5] + [lines[6], lines[5]] + lines[7:]
    for name, text, words in (("swapped", swapped, "row 6: timestamp 1.400000 is earlier than row 5's 1.500000"),
                              ("duplicate", lines[:6] + lines[5:], "row 6: timestamp 1.400000 repeats row 5's")):
        bad = tmp_path / f"{name}.txt"
        bad.write_text("\n".join(text) + "\n")
        for argv in (["--gt", str(gt), "--est", str(bad)], ["--gt", str(bad), "--est", str(gt)]):
            assert learn_main(["metrics", *argv]) == 2
            one_line(capsys, str(bad), words)


def test_metrics_refuses_a_trajectory_of_another_sequence(data, run, tmp_path, capsys):
    """The README's example scored sequence a's estimate against sequence b's ground truth."""
    pred = tmp_path / "pred"
    assert learn_main(["infer", "--checkpoint", str(run / "last.pt"), "--data", str(data / "a"), "--out", str(pred),
                       "--no-progress", "--threads", "1"]) == 0
    est = pred / "trajectory_tum.txt"
    assert "# sequence: a" in est.read_text()
    np.testing.assert_array_equal(read_tum(est)[0], read_tum(data / "a" / "Poses" / "trajectory_tum.txt")[0])
    capsys.readouterr()
    gt_b = data / "b" / "Poses" / "trajectory_tum.txt"
    assert learn_main(["metrics", "--gt", str(gt_b), "--est", str(est)]) == 2
    one_line(capsys, "sequence 'a'", "ground truth of 'b'", "--other-sequence")
    assert learn_main(["metrics", "--gt", str(gt_b), "--est", str(est), "--other-sequence"]) == 0
    assert learn_main(["metrics", "--gt", str(data / "a" / "Poses" / "colon_position_rotation.csv"),
                       "--est", str(est)]) == 0
    assert capsys.readouterr().err == ""


# --- silent bad data: frames ----------------------------------------------------------------


@pytest.mark.parametrize("command", ["train", "infer", "eval"])
def test_truncated_frame_is_found_before_anything_is_written(command, data, run, tmp_path, capsys):
    bad = copy_of(data, tmp_path / "bad")
    frame = bad / "b" / "Frames" / "image_000003.png"
    frame.write_bytes(frame.read_bytes()[: frame.stat().st_size // 2])
    before = snapshot(bad)
    out = tmp_path / "out"
    argv = {"train": ["train", "--data", str(bad), "--out", str(out), *TINY],
            "infer": ["infer", "--checkpoint", str(run / "last.pt"), "--data", str(bad / "b"), "--out", str(out)],
            "eval": ["eval", "--checkpoint", str(run / "last.pt"), "--data", str(bad), "--out", str(out)]}[command]
    assert learn_main([*argv, "--no-progress"]) == 2
    one_line(capsys, str(frame), "truncated PNG")
    assert not out.exists() and snapshot(bad) == before


def test_eval_failing_half_way_leaves_no_output(data, run, tmp_path, capsys):
    out = tmp_path / "deep" / "eval"
    assert learn_main(["eval", "--checkpoint", str(run / "last.pt"), "--data", str(data), "--out", str(out),
                       "--max-depth", "1e-6", "--no-progress", "--threads", "1"]) == 2
    one_line(capsys, "max")
    assert not (tmp_path / "deep").exists()


def test_eval_endoslam_layout_on_a_folder_without_trajectories(run, tmp_path, capsys, monkeypatch):
    empty = tmp_path / "empty"
    empty.mkdir()
    monkeypatch.chdir(tmp_path)
    for data in (str(empty), "empty", "."):
        assert learn_main(["eval", "--checkpoint", str(run / "last.pt"), "--data", data, "--layout", "endoslam",
                           "--out", str(tmp_path / "ev")]) == 2
        one_line(capsys, "holds no EndoSLAM trajectory", "Cameras/<camera>/<organ>/<trajectory>")
        assert not (tmp_path / "ev").exists()


# --- training failures and resume ------------------------------------------------------------


def test_nan_at_the_first_step_does_not_claim_a_checkpoint(data, tmp_path, monkeypatch, capsys):
    real = train_mod.snippet_losses

    def nan_losses(*args, **kwargs):
        out = real(*args, **kwargs)
        out["total"] = out["total"] * float("nan")
        return out

    monkeypatch.setattr(train_mod, "snippet_losses", nan_losses)
    out = tmp_path / "n"
    assert learn_main(["train", "--data", str(data), "--out", str(out), *TINY]) == 1
    err = one_line(capsys, "non-finite loss at epoch 0, step 0", "no checkpoint was written")
    assert "last.pt" not in err and not (out / "last.pt").exists()


def test_resume_for_more_epochs_with_a_constant_rate_matches_a_longer_run(data, run, tmp_path, capsys):
    part = copy_of(run, tmp_path / "part")
    assert learn_main(["train", "--data", str(data), "--out", str(part), *TINY, "--epochs", "2", "--resume"]) == 0
    full = tmp_path / "full"
    assert learn_main(["train", "--data", str(data), "--out", str(full), *TINY, "--epochs", "2"]) == 0
    a, b = (torch.load(p / "last.pt", weights_only=True) for p in (part, full))
    assert a["epoch"] == b["epoch"] == 1 and a["config"] == {**b["config"], "out": str(part)}
    for net in ("disp_net", "pose_net"):
        for key in a[net]:
            assert torch.equal(a[net][key], b[net][key]), (net, key)
    assert json.loads((part / "config.json").read_text())["epochs"] == 2
    # Fewer epochs than already trained, or another setting: refused, naming the keys; nothing changes.
    before = snapshot(part)
    for extra, words in ((["--epochs", "1"], "it has already trained 2 epochs"),
                         (["--epochs", "3", "--lr", "0.001"], "epochs 2 -> 3, lr 0.0001 -> 0.001"),
                         (["--epochs", "2", "--batch-size", "1"], "batch_size 2 -> 1")):
        assert learn_main(["train", "--data", str(data), "--out", str(part), *TINY, *extra, "--resume"]) == 2
        one_line(capsys, *words.split(", "))
        assert snapshot(part) == before


def test_resume_for_more_epochs_with_a_cosine_schedule_is_refused_with_the_reason(data, tmp_path, capsys):
    out = tmp_path / "cos"
    argv = ["train", "--data", str(data), "--out", str(out), *TINY, "--lr-schedule", "cosine"]
    assert learn_main(argv) == 0
    before = snapshot(out)
    assert learn_main([*argv, "--epochs", "2", "--resume"]) == 2
    one_line(capsys, "epochs 1 -> 2", "cosine learning-rate schedule spans all epochs", "--lr-schedule constant")
    assert snapshot(out) == before
    assert learn_main(["train", "--data", str(data), "--out", str(tmp_path / "none"), *TINY, "--resume"]) == 2
    one_line(capsys, "no last.pt")
    assert not (tmp_path / "none").exists()


def test_check_resumable_ignores_how_the_paths_are_spelled(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    stored = TrainConfig(data=[str(tmp_path / "d")], out=str(tmp_path / "r"))
    train_mod.check_resumable(stored, TrainConfig(data=["d"], out="./r"), 1, Path("r"))


# --- first use: --version, --help, --threads, --device --------------------------------------


def test_version_and_help_of_every_option(capsys):
    with pytest.raises(SystemExit) as exit_:
        learn_main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.strip() == "learn 0.2.0"
    parser = _parser()
    subparsers = next(a for a in parser._actions if a.choices and isinstance(a.choices, dict)).choices
    for name, sub in subparsers.items():
        text = sub.format_help()
        assert "exit status:" in text and "  2 " in text, name
        for action in sub._actions:
            assert action.help, (name, action.dest)
    train_help = subparsers["train"].format_help()
    for words in ("(default: 200)", "(default: 4)", "(default: 0)", "(default: cpu)", "(default: endosfm)",
                  "OMP_NUM_THREADS"):
        assert words in " ".join(train_help.split()), words
    assert "(default: 0.001)" in " ".join(subparsers["metrics"].format_help().split())


def test_threads_default_and_flag(monkeypatch, capsys):
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert default_threads() == 3
    monkeypatch.delenv("OMP_NUM_THREADS")
    assert 1 <= default_threads() <= (os.cpu_count() or 1)
    monkeypatch.setattr(os, "getloadavg", lambda: (99.0, 0.0, 0.0))
    assert default_threads() == 1
    for bad in ("0", "two"):
        with pytest.raises(SystemExit) as exit_:
            learn_main(["train", "--data", "d", "--threads", bad])
        assert exit_.value.code == 2
    capsys.readouterr()


def test_threads_flag_sets_torch_threads(data, tmp_path, monkeypatch, capsys):
    seen = []
    monkeypatch.setattr(train_mod, "train", lambda *a, **k: seen.append(torch.get_num_threads()) or {})
    threads = torch.get_num_threads()
    try:
        assert learn_main(["train", "--data", str(data), "--out", str(tmp_path / "o"), "--threads", "2"]) == 0
    finally:
        torch.set_num_threads(threads)
    assert seen == [2]


def test_bad_device_and_values_are_one_line(data, tmp_path, capsys):
    out = tmp_path / "o"
    for extra, words in ((["--device", "banana"], "not a torch device"),
                         (["--lr", "nan"], "--lr must be a finite number > 0"),
                         (["--workers", "-1"], "--workers must be >= 0, got -1 (a whole number in 0..64)"),
                         (["--steps-per-epoch", "0"], "--steps-per-epoch must be >= 1, got 0"),
                         (["--depth-lr-scale", "1.5"], "--depth-lr-scale must be in [0, 1], got 1.5"),
                         (["--anchor-weight", "0"], "--anchor-weight must be a finite number > 0")):
        assert learn_main(["train", "--data", str(data), "--out", str(out), *TINY, *extra]) == 2
        one_line(capsys, words)
    no_depth = tmp_path / "no_depth"
    shutil.copytree(data / "a", no_depth)
    shutil.rmtree(no_depth / "Pixelwise Depths")
    assert learn_main(["train", "--data", str(data), "--out", str(out), *TINY, "--anchor-data", str(no_depth)]) == 2
    one_line(capsys, "no depth maps")
    if not torch.cuda.is_available():
        assert learn_main(["train", "--data", str(data), "--out", str(out), *TINY, "--device", "cuda"]) == 2
        one_line(capsys, "no cuda device")
    assert not out.exists()


def test_out_that_is_a_file_or_unwritable(data, run, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("keep me\n")
    for argv in (["train", "--data", str(data), *TINY],
                 ["infer", "--checkpoint", str(run / "last.pt"), "--data", str(data / "a"), "--no-progress"],
                 ["eval", "--checkpoint", str(run / "last.pt"), "--data", str(data), "--no-progress"]):
        for out, words in ((afile, "exists and is not a folder"), (afile / "sub", "cannot be created")):
            assert learn_main([*argv, "--out", str(out)]) == 2, argv
            one_line(capsys, str(out), words)
    assert afile.read_text() == "keep me\n" and sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_ctrl_c_is_one_line_and_exit_130(data, tmp_path, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(train_mod, "train", interrupted)
    assert learn_main(["train", "--data", str(data), "--out", str(tmp_path / "o"), "--threads", "1"]) == 130
    one_line(capsys, "learn: interrupted", "no epoch had finished")  # nothing to --resume


def test_settings_of_the_wrong_kind_are_one_line_errors():
    """A YAML `true` is no weight, "false" no switch, 2.5 no epoch count; numpy scalars and
    ints for float settings are fine."""
    for kw, needle in ((dict(rotation_prior_weight=True, init="x.pt"), "rotation_prior_weight must be a number"),
                       (dict(bn_affine_only="false", init="x.pt"), "bn_affine_only must be true or false"),
                       (dict(bn_stats_only=1), "bn_stats_only must be true or false"),
                       (dict(epochs=2.5), "epochs must be a whole number, got 2.5"),
                       (dict(max_steps_per_epoch="3"), "max_steps_per_epoch must be a whole number"),
                       (dict(lr="1e-4"), "lr must be a number")):
        with pytest.raises(ConfigError, match=needle) as info:
            TrainConfig(**kw)
        assert len(str(info.value).splitlines()) == 1
    ok = TrainConfig(epochs=np.int64(3), lr=1, smooth_weight=np.float32(0.01), max_steps_per_epoch=None)
    assert ok.epochs == 3 and ok.lr == 1
