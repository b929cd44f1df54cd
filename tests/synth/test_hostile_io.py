"""Replayed cases of the hostile-input campaign (issue 34): output paths and the reader rule.

No command writes into its input (synth.sequence.guard); every command that reads a sequence
refuses an unfinished or newer-format folder (synth.sequence.reader.check_readable). Each case
ends in one line on stderr, exit 2, and nothing written.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import pytest

from synth.cli import main as synth_main
from synth.errors import ConfigError, DataError
from synth.sequence.guard import check_output, folder_kind, resolve_path


def _tree(root: Path) -> dict[str, str]:
    """Every file under `root` with its content hash."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _one_line_error(capsys, code: int, expected: int = 2) -> str:
    err = capsys.readouterr().err.strip()
    assert code == expected, err
    assert len(err.splitlines()) == 1 and err.startswith("synth: error:" if expected == 2 else "synth: "), err
    return err


@pytest.fixture
def seq(small_sequence, tmp_path) -> Path:
    """A private copy of the small sequence (the tests change its meta.json)."""
    copy = tmp_path / "data" / small_sequence.name
    shutil.copytree(small_sequence, copy)
    for extra in copy.parent.glob("*.preview.*"):
        extra.unlink()
    return copy


def _set_meta(root: Path, **fields) -> None:
    meta = json.loads((root / "meta.json").read_text())
    meta.update(fields)
    (root / "meta.json").write_text(json.dumps(meta))


@pytest.mark.parametrize("target", ["Frames/image_000000.png", "preview.png", "Depth/x.png"])
def test_preview_never_writes_into_the_sequence(seq, capsys, target):
    before = _tree(seq)
    err = _one_line_error(capsys, synth_main(["preview", str(seq), "--out", str(seq / target)]))
    assert "no command writes into its input" in err
    assert _tree(seq) == before  # frame 0 of the sequence is intact


def test_video_never_writes_into_the_sequence(seq, capsys):
    before = _tree(seq)
    err = _one_line_error(capsys, synth_main(["video", str(seq), "--out", str(seq / "Frames" / "v.mp4"),
                                              "--no-progress"]))
    assert "lies inside the input" in err
    assert _tree(seq) == before


def test_preview_default_lands_beside_the_sequence(seq, capsys):
    before = _tree(seq)
    assert synth_main(["preview", str(seq), "--frames", "1", "--tile", "32"]) == 0
    assert (seq.parent / f"{seq.name}.preview.png").is_file()
    assert _tree(seq) == before


def test_render_refuses_an_out_inside_a_sequence(seq, capsys):
    before = _tree(seq)
    err = _one_line_error(capsys, synth_main(["render", "--frames", "1", "--out", str(seq / "more"), "--no-progress"]))
    assert "inside the sequence folder" in err
    assert _tree(seq) == before


@pytest.mark.parametrize("status, hint", [("rendering", "synth render --resume"), ("augmenting", "--overwrite"),
                                          ("weird", "not written by a finished")])
@pytest.mark.parametrize("command", ["preview", "video", "augment"])
def test_readers_refuse_an_unfinished_folder(seq, tmp_path, capsys, status, hint, command):
    _set_meta(seq, status=status)
    out = tmp_path / "out" / ("x.png" if command == "preview" else "x.mp4" if command == "video" else "aug")
    argv = [command, str(seq), "--out", str(out)] + (["--fps", "2"] if command == "augment" else [])
    err = _one_line_error(capsys, synth_main(argv))
    assert "is not complete" in err and hint in err
    assert not out.parent.exists() or not any(out.parent.iterdir())


def test_preview_reads_an_unfinished_folder_when_asked(seq, tmp_path, capsys):
    _set_meta(seq, status="rendering")
    out = tmp_path / "sheet.png"
    assert synth_main(["preview", str(seq), "--out", str(out), "--frames", "1", "--tile", "32",
                       "--allow-partial"]) == 0
    assert out.is_file()


@pytest.mark.parametrize("command", ["preview", "video", "augment"])
@pytest.mark.parametrize("version", [99, 0, "3", None])
def test_readers_refuse_a_format_they_do_not_know(seq, tmp_path, capsys, command, version):
    _set_meta(seq, format_version=version)
    out = tmp_path / "o" / ("x.png" if command == "preview" else "x.mp4" if command == "video" else "aug")
    argv = [command, str(seq), "--out", str(out)] + (["--fps", "2"] if command == "augment" else [])
    err = _one_line_error(capsys, synth_main(argv))
    assert "format_version" in err and "1..3" in err
    assert not out.exists()


@pytest.mark.parametrize("argv, needle", [
    (["video", "{seq}", "--fps", "1e9", "--out", "{tmp}/v.mp4"], "--fps must be in (0, 240]"),
    (["video", "{seq}", "--fps", "nan", "--out", "{tmp}/v.mp4"], "--fps must be in"),
    (["preview", "{seq}", "--tile", "100000", "--out", "{tmp}/p.png"], "--tile must be in 32..1024"),
    (["preview", "{seq}", "--frames", "0", "--out", "{tmp}/p.png"], "--frames must be an integer in 1..64"),
    (["preview", "{seq}", "--out", "/proc/self/p.png"], "the kernel's"),
    (["video", "{seq}", "--out", "/proc/p.mp4"], "the kernel's"),
    (["preview", "{seq}", "--out", "{dir}"], "is a folder"),
])
def test_tool_arguments_are_bounded(seq, tmp_path, capsys, argv, needle):
    out = tmp_path / "outs"
    out.mkdir()
    (tmp_path / "dir.png").mkdir()
    argv = [a.format(seq=seq, tmp=out, dir=tmp_path / "dir.png") for a in argv]
    err = _one_line_error(capsys, synth_main(argv))
    assert needle in err, err
    assert not any(out.iterdir())


def test_render_refuses_odd_out_paths(tmp_path, capsys):
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere")
    loop_a, loop_b = tmp_path / "loop_a", tmp_path / "loop_b"
    loop_a.symlink_to(loop_b)
    loop_b.symlink_to(loop_a)
    for out, needle in ((dangling, "dangling symlink"), (loop_a / "x", "symlink loop"), (Path("/proc/x"), "kernel")):
        err = _one_line_error(capsys, synth_main(["render", "--frames", "1", "--out", str(out), "--no-progress"]))
        assert needle in err, err
    assert not (tmp_path / "nowhere").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dangling", "loop_a", "loop_b"]


# --- the guard as a pure function -------------------------------------------------------------

def _fake_sequence(root: Path) -> Path:
    (root / "Frames").mkdir(parents=True)
    (root / "meta.json").write_text(json.dumps({"format": "endosynth-sequence", "status": "complete"}))
    return root


def _fake_run(root: Path) -> Path:
    root.mkdir(parents=True)
    (root / "config.json").write_text("{}")
    (root / "metrics.jsonl").write_text("")
    return root


def test_guard_kinds_and_inputs(tmp_path):
    from synth.sequence.layout import FORMAT

    s = tmp_path / "s"
    (s / "Frames").mkdir(parents=True)
    (s / "meta.json").write_text(json.dumps({"format": FORMAT}))
    r = _fake_run(tmp_path / "r")
    vr = tmp_path / "vrcaps"
    (vr / "Frames").mkdir(parents=True)
    (vr / "cam.txt").write_text("1 0 0 0 1 0 0 0 1")
    assert (folder_kind(s), folder_kind(r), folder_kind(vr), folder_kind(tmp_path)) == ("sequence", "run", "sequence",
                                                                                        None)
    assert check_output(tmp_path / "new" / "deeper") == (tmp_path / "new" / "deeper").resolve()
    assert check_output(r, may_be=("run",)) == r.resolve()
    for out, inputs, needle in (
        (s, [s], "is the input"), (s / "Depth", [s], "lies inside the input"),
        (s / "x", [], "lies inside the sequence folder"), (r / "eval", [], "lies inside the run folder"),
        (r, [], "is a run folder"), (vr, [], "is a sequence folder"), (vr / "Frames" / "a.png", [], "sequence"),
        (tmp_path / "other", [tmp_path], "lies inside the input"),
    ):
        with pytest.raises(ConfigError, match=needle) as err:
            check_output(out, inputs)
        assert "\n" not in str(err.value)


def test_guard_through_a_symlink_sees_the_real_folder(tmp_path):
    s = tmp_path / "s"
    s.mkdir()
    link = tmp_path / "link"
    link.symlink_to(s)
    with pytest.raises(ConfigError, match="is the input"):
        check_output(link, [s])
    with pytest.raises(ConfigError, match="lies inside the input"):
        check_output(s / "a", [link])


def test_guard_refuses_unwritable_and_file_parents(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(ConfigError, match="is a file"):
        check_output(tmp_path / "f" / "below")
    if os.geteuid() != 0:  # root may write anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        with pytest.raises(ConfigError, match="not writable"):
            check_output(ro / "x")
    with pytest.raises(ConfigError, match="empty"):
        resolve_path("  ")
    with pytest.raises(ConfigError, match="NUL"):
        resolve_path("a\0b")


def test_learn_refuses_a_sequence_with_one_depth_frame_missing(seq):
    from learn.data.sequence import load_sequence

    assert load_sequence(seq).depths is not None
    victim = sorted((seq / "Pixelwise Depths").glob("depth_*.exr"))[1]
    victim.unlink()
    with pytest.raises(DataError, match=f"{victim.name}: missing depth frame \\(1 of 4 missing\\)") as err:
        load_sequence(seq)
    assert "\n" not in str(err.value)


def test_learn_refuses_an_unfinished_render(seq):
    from learn.data.sequence import load_sequence

    _set_meta(seq, status="rendering")
    with pytest.raises(DataError, match="is not complete"):
        load_sequence(seq)


@pytest.mark.parametrize("command, module, func, hint", [
    ("augment", "synth.augment", "run_augment", "run the same synth augment with --overwrite"),
    ("video", "synth.video", "run_video", "nothing was written"),
    ("preview", "synth.preview", "run_preview", "nothing was written"),
])
@pytest.mark.parametrize("signal_name, code", [("Terminated", 143), ("KeyboardInterrupt", 130)])
def test_an_interrupted_tool_names_its_own_way_on(monkeypatch, capsys, tmp_path, command, module, func, hint,
                                                  signal_name, code):
    import importlib

    from synth.interrupts import Terminated

    exc = Terminated if signal_name == "Terminated" else KeyboardInterrupt

    def stop(args):
        raise exc()

    monkeypatch.setattr(importlib.import_module(module), func, stop)
    argv = [command, str(tmp_path)] + (["--out", str(tmp_path / "o")] if command == "augment" else [])
    err = _one_line_error(capsys, synth_main(argv), expected=code).replace("synth: error:", "")
    assert "--resume" not in err and hint in err
