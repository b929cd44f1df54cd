"""`synth preview`, `synth video` and `synth augment` through the command line."""

import pytest

from synth.cli import main as synth_main
from synth.io.camera_files import read_meta_json


def test_tools_run_from_the_command_line(small_sequence, tmp_path, capsys):
    png, mp4, aug = tmp_path / "p.png", tmp_path / "v.mp4", tmp_path / "aug"
    pytest.importorskip("pyvista")
    assert synth_main(["preview", str(small_sequence), "--out", str(png)]) == 0
    assert synth_main(["video", str(small_sequence), "--out", str(mp4), "--no-progress"]) == 0
    assert synth_main(["augment", str(small_sequence), "--out", str(aug), "--resize", "160", "--no-progress"]) == 0
    out = capsys.readouterr().out.split()
    assert out == [str(png), str(mp4), str(aug)]
    assert png.stat().st_size > 10_000 and mp4.stat().st_size > 1_000
    assert read_meta_json(aug / "meta.json")["camera"]["width"] == 160


@pytest.mark.parametrize("argv", [["preview", "/nonexistent"], ["video", "/nonexistent"],
                                  ["augment", "/nonexistent", "--out", "/tmp/x", "--resize", "10"]])
def test_tools_reject_a_missing_sequence_with_one_line(argv, capsys):
    assert synth_main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("synth: error:") and "\n" not in err


def test_render_refuses_to_resume_an_augmented_sequence(small_sequence, tmp_path, capsys):
    aug = tmp_path / "aug"
    assert synth_main(["augment", str(small_sequence), "--out", str(aug), "--fps", "1.5", "--no-progress"]) == 0
    capsys.readouterr()
    code = synth_main(["render", "--out", str(tmp_path), "--name", "aug", "--resume", "--frames", "2"])
    assert code == 2 and "synth augment" in capsys.readouterr().err


def test_render_refuses_to_resume_an_older_format(small_sequence, tmp_path, capsys):
    import json
    import shutil

    old = tmp_path / "old"
    shutil.copytree(small_sequence, old)
    meta = json.loads((old / "meta.json").read_text())
    meta["format_version"] = 1
    (old / "meta.json").write_text(json.dumps(meta))
    code = synth_main(["render", "--out", str(tmp_path), "--name", "old", "--resume", "--frames", "4", "--seed", "3"])
    assert code == 2 and "format version 1" in capsys.readouterr().err
