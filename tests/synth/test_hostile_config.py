"""Hostile but fair input to `synth render` (issue 16): each case is refused with one line on
stderr, exit status 2, before anything is written; values in messages are cut short.

Every case fails in the config check or the scene check, before GL starts (no render)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from synth import __version__
from synth.cli import _parser, main
from synth.config import ConfigError, load_config, parse_assignment
from synth.errors import short
from synth.sequence.dirs import check_writable

REPO = Path(__file__).resolve().parents[2]
# small texture: the cases that reach the scene check (clearance) build it
FAST = ["--no-progress", "--set", "texture.height_px=128", "--set", "texture.width_px=256", "--frames", "3"]


def refused(capsys, tmp_path: Path, args: list[str], *needles: str, out: str | None = None) -> str:
    """Run `synth render ARGS`; assert exit 2, one stderr line holding `needles`, nothing written."""
    out = out if out is not None else str(tmp_path / "out")
    before = sorted(tmp_path.rglob("*"))
    code = main(["render", "--out", out, *FAST, *args])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("synth: error: "), err
    for needle in needles:
        assert needle in err, err
    assert not (out and Path(out).exists())
    assert sorted(tmp_path.rglob("*")) == before  # nothing written anywhere under tmp_path
    return err


@pytest.mark.parametrize("args, needles", [
    (["--frames", "1000000000"], ["'frames' must be in [1, 100000], got 1000000000"]),
    (["--set", "lighting.exposure=.inf"], ["'lighting.exposure' must be a finite number", "inf"]),
    (["--set", "trajectory.clearance_m=.nan"], ["'trajectory.clearance_m' must be a finite number", "nan"]),
    (["--set", "trajectory.clearance_m=-.inf"], ["'trajectory.clearance_m' must be a finite number"]),
    (["--set", "lighting.color=[1, .nan, 1]"], ["'lighting.color[1]' must be a finite number"]),
    (["--set", "effects.noise.gain=.nan"], ["'effects.noise.gain' must be a finite number"]),
    (["--set", "effects.exposure.flicker_frequencies_hz=[.inf, 1, 2]"], ["flicker_frequencies_hz[0]", "finite"]),
    (["--set", "light_control.target=.nan"], ["'light_control.target' must be a finite number"]),
    (["--set", "texture.width_px=100000"], ["'texture.width_px' must be in [16, 8192] px"]),
    (["--set", "texture.width_px=8192", "--set", "texture.height_px=8192"], ["at most 16777216 pixels"]),
    (["--set", "render.oversample=100000"], ["'render.oversample' must be in [0.25, 4]"]),
    (["--set", "render.oversample=0.000001"], ["'render.oversample' must be in [0.25, 4]"]),
    (["--set", "render.znear_m=3"], ["'render.znear_m' must be in [1e-05, 0.05] m, got 3.0"]),
    (["--set", "render.znear_m=0.05", "--set", "render.zfar_m=0.05"],
     ["'render.znear_m' must be smaller than 'render.zfar_m'"]),
    (["--set", "render.density_quantile=2"], ["'render.density_quantile' must be in [0.01, 1]"]),
    (["--set", "trajectory.sim_rate_hz=1e9"], ["'trajectory.sim_rate_hz' must be in [1, 1000] Hz"]),
    (["--set", "trajectory.clearance_m=-1"], ["'trajectory.clearance_m' must be in [0, 0.05] m, got -1.0"]),
    (["--workers", "0"], ["--workers must be an integer in 1..256"]),
    (["--workers", "-3"], ["--workers must be an integer in 1..256"]),
    (["--sequences", "0"], ["--sequences must be an integer in 1..10000"]),
    (["--name", "/abs/path"], ["'name' must be one folder name inside --out"]),
    (["--name", "../x"], ["'name' must be one folder name inside --out"]),
    (["--name", ".."], ["'name' must be one folder name inside --out"]),
    (["--name", "a\\b"], ["'name' must be one folder name inside --out"]),
    (["--set", "trajectory={clearance_m: 0.004, clearance_m: 0.005}"], ["duplicate key 'clearance_m'"]),
    (["--set", "=5"], ["--set expects KEY=VALUE"]),
])
def test_bad_value_refused_in_one_line(tmp_path, capsys, args, needles):
    refused(capsys, tmp_path, args, *needles)


def test_clearance_larger_than_the_organ_refused_before_writing(tmp_path, capsys):
    # found by the scene check (the render's wall-distance check, made before anything is written)
    # (0.04 m: within the key's bounds, more than a colon's free radius allows)
    refused(capsys, tmp_path, ["--set", "trajectory.clearance_m=0.04"],
            "'trajectory.clearance_m' 0.04 m is larger than the organ allows", "use a value below")


def test_name_outside_out_writes_nothing_there(tmp_path, capsys):
    target = tmp_path / "elsewhere"
    refused(capsys, tmp_path, ["--name", str(target)], "'name'")
    assert not target.exists()


def test_empty_out_does_not_write_into_the_current_folder(tmp_path, capsys, monkeypatch):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    refused(capsys, tmp_path, [], "'out' must be a folder path, got an empty string", out="")
    assert list(cwd.iterdir()) == []
    code = main(["render", "--out", " ", *FAST])
    assert code == 2 and "'out' must be a folder path" in capsys.readouterr().err
    assert list(cwd.iterdir()) == []


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_out_under_proc(tmp_path, capsys):
    code = main(["render", "--out", "/proc/x", *FAST])
    err = capsys.readouterr().err.strip()
    # synth.sequence.guard refuses the kernel's pseudo file systems by name
    assert code == 2 and len(err.splitlines()) == 1 and "/proc is the kernel's" in err and "/proc/x" in err, err
    assert not Path("/proc/x").exists()


def test_probe_leaves_nothing(tmp_path):
    check_writable(tmp_path / "a" / "b", "output folder")
    assert list(tmp_path.iterdir()) == []


def test_config_is_a_folder(tmp_path, capsys):
    folder = tmp_path / "cfg"
    folder.mkdir()
    err = refused(capsys, tmp_path, ["--config", str(folder)], "is a folder", str(folder))
    assert "cannot read" not in err, err


def test_config_not_utf8(tmp_path, capsys):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("organ: colon\nname: caf\xe9\n".encode("latin-1"))
    refused(capsys, tmp_path, ["--config", str(path)], "is not UTF-8 text", "byte 0xe9")


def test_config_missing_and_not_a_regular_file(tmp_path, capsys):
    err = refused(capsys, tmp_path, ["--config", str(tmp_path / "nope.yaml")], "config file not found")
    assert err.count("config file") == 1, err
    if Path("/dev/zero").exists():
        err = refused(capsys, tmp_path, ["--config", "/dev/zero"], "config file '/dev/zero' is not a regular file")
        assert "cannot read" not in err, err


def test_config_duplicate_keys(tmp_path, capsys):
    path = tmp_path / "dup.yaml"
    path.write_text("organ: colon\nframes: 3\nseed: 1\nframes: 4\n")
    refused(capsys, tmp_path, ["--config", str(path)], "duplicate key 'frames'", "line 4", "first at line 2")
    path.write_text("trajectory:\n  clearance_m: 0.004\n  clearance_m: 0.005\n")
    refused(capsys, tmp_path, ["--config", str(path)], "duplicate key 'clearance_m'")


def test_yaml_merge_keys_are_not_duplicates():
    # `<<` merges, and explicit keys override merged ones (YAML's rule): not an error
    cfg = load_config(None, [parse_assignment("trajectory={<<: {clearance_m: 0.003, jitter_mm: 0.3}, "
                                              "clearance_m: 0.005}")])
    assert cfg.trajectory.clearance_m == 0.005 and cfg.trajectory.jitter_mm == 0.3


def test_yaml_alias_bomb_message_is_short_and_fast(tmp_path, capsys):
    # 9 levels of 9 aliases: 9**9 * 9 strings once expanded (the error message used to print them all)
    anchors = ['_a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    anchors += [f"_a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 10)]
    path = tmp_path / "bomb.yaml"
    path.write_text("organ_defaults:\n  colon:\n" + "".join(f"    {a}\n" for a in anchors) + "name: *a9\n")
    start = time.monotonic()
    err = refused(capsys, tmp_path, ["--config", str(path)], "'name' must be a string or null")
    assert time.monotonic() - start < 10 and len(err) < 300, err
    # and through --set: the same bound
    start = time.monotonic()
    err = refused(capsys, tmp_path, ["--set", "seed={" + ", ".join(a.replace(": &", ": &", 1) for a in anchors)
                                     + ", x: *a9}"], "'seed' must be an integer")
    assert time.monotonic() - start < 10 and len(err) < 300, err


def test_short_is_bounded():
    nested: list = ["lol"] * 9
    for _ in range(9):
        nested = [nested] * 9
    start = time.monotonic()
    text = short(nested)
    assert time.monotonic() - start < 1 and len(text) <= 80
    assert short("x" * 10_000, 20) == "'" + "x" * 16 + "..."
    assert short(0.5) == "0.5"


@pytest.mark.parametrize("text, value", [("2e-5", 2e-5), ("1E3", 1000.0), ("-3.5e2", -350.0), ("1.0e5", 1e5),
                                         ("4.0e-05", 4e-5), ("+2e+1", 20.0)])
def test_scientific_notation_is_a_number(text, value):
    parsed = parse_assignment(f"texture.bump_height_m={text}")["texture"]["bump_height_m"]
    assert parsed == value and isinstance(parsed, float)
    if 0 <= value <= 0.001:  # inside the key's bounds (synth.config_schema): it loads as that number
        cfg = load_config(None, [parse_assignment(f"texture.bump_height_m={text}")])
        assert cfg.texture.bump_height_m == value and isinstance(cfg.texture.bump_height_m, float)
    else:  # a number, refused by its bounds (not as a string)
        with pytest.raises(ConfigError, match=r"'texture.bump_height_m' must be in \[0, 0.001\] m"):
            load_config(None, [parse_assignment(f"texture.bump_height_m={text}")])


def test_scientific_notation_in_a_config_file(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("texture:\n  bump_height_m: 2e-5\noutput:\n  depth_png_unit_m: 1e-5\n")
    cfg = load_config(path)
    assert cfg.texture.bump_height_m == 2e-5 and cfg.output.depth_png_unit_m == 1e-5


def test_strings_that_look_like_numbers_stay_strings_where_yaml_says_so():
    assert load_config(None, [parse_assignment("name=e5")]).name == "e5"
    assert load_config(None, [parse_assignment("name='2e-5'")]).name == "2e-5"
    with pytest.raises(ConfigError, match="'frames' must be an integer"):
        load_config(None, [parse_assignment("frames=1e3")])


def test_valid_edges_still_accepted():
    # every key's edge (the memory budget, ~8 GB for these together, is tested in test_config_schema.py)
    cfg = load_config(None, [parse_assignment(a) for a in (
        "frames=100000", "render.oversample=0.25", "texture.width_px=8192", "texture.height_px=2048",
        "trajectory.clearance_m=0", "name=my sequence-1")], max_memory_bytes=math.inf)
    assert cfg.frames == 100000 and cfg.render.oversample == 0.25 and cfg.sequence_name == "my sequence-1"
    assert load_config(None, [parse_assignment("name=")]).sequence_name == "colon_mirocam_seed0000"


def test_version():
    done = subprocess.run([sys.executable, "-m", "synth.cli", "--version"], cwd=REPO, capture_output=True,
                          text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert done.returncode == 0 and done.stdout.strip() == f"synth (endosynth) {__version__}", done
    tomllib = pytest.importorskip("tomllib")
    assert tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"] == __version__


def _subparsers(parser):
    import argparse

    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def test_every_option_has_help_and_render_help_shows_the_defaults():
    parser = _parser()
    for name, sub in {"synth": parser, **_subparsers(parser)}.items():
        for action in sub._actions:
            assert action.help, f"{name} {action.option_strings or action.dest} has no help text"
        sub.format_help()  # formats (no stray % in the help texts)
    render = _subparsers(parser)["render"].format_help()
    for text in ("default 300 from", "default colon from", "default mirocam from", "default 0 from", "(default: 1)",
                 "synth/out"):
        assert text in " ".join(render.split()), text


def test_usage_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["render", "--frames", "x"])
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2 and len(err.splitlines()) == 1 and "synth render --help" in err, err
    with pytest.raises(SystemExit) as exc:
        main([])
    assert exc.value.code == 2 and len(capsys.readouterr().err.strip().splitlines()) == 1


def test_data_found_without_sys_prefix(monkeypatch, tmp_path):
    import synth.resources as res

    monkeypatch.setattr(sys, "prefix", str(tmp_path / "no-such-prefix"))
    assert (res.data_root() / "scenes.yaml").is_file()
    assert res.camera_names()


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root reads any file")
def test_config_unreadable(tmp_path, capsys):
    path = tmp_path / "secret.yaml"
    path.write_text("frames: 3\n")
    path.chmod(0)
    refused(capsys, tmp_path, ["--config", str(path)], "cannot read config file", "Permission denied")


@pytest.mark.parametrize("key", ["trajectory.end_margin_m=0.9", "polyps.end_margin_m=0.9"])  # the colon: 1.5 m
def test_end_margins_longer_than_the_organ_are_one_line(key, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["render", "--frames", "3", "--polyps", "1", "--set", key, "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and key.split("=")[0] in err and "leaves no room" in err, err
    assert not out.exists()
