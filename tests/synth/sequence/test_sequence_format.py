"""The sequence format package: stream list, layout, meta.json checks, folder preparation and
the reader (GL-free: sequences rendered with the stand-in renderer of tests/fakes.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from synth.config import load_config
from synth.errors import ConfigError, DataError, UserError
from synth.pipeline import render_sequence
from synth.sequence import STREAMS, SequenceLayout, open_sequence
from synth.sequence.dirs import check_writable, prepare_derived_dir, prepare_render_dir, sequence_state
from synth.sequence.streams import StreamOptions, frame_streams
from tests.fakes import fake_renderer

SMALL = {"texture": {"height_px": 64, "width_px": 128, "texel_size_m": 0.00256}}


@pytest.fixture(scope="module")
def sequence(tmp_path_factory) -> Path:
    cfg = load_config(None, [SMALL, {"frames": 3, "seed": 4, "out": str(tmp_path_factory.mktemp("fmt")),
                                     "polyps": {"count": 1}}])
    return render_sequence(cfg, progress=False, workers=1, renderer_factory=fake_renderer)


def test_stream_names_folders_and_patterns_are_unique():
    names = [s.name for s in STREAMS]
    patterns = [s.pattern() for s in STREAMS]
    assert len(set(names)) == len(names) and len(set(patterns)) == len(patterns)
    assert all(s.carry in ("image", "nearest", "drop") for s in STREAMS)
    layout = SequenceLayout(Path("/x"), "colon")
    files = layout.file_patterns()
    assert all(files[s.name] == s.pattern() for s in STREAMS)
    assert layout.rgb(7) == Path("/x/Frames/image_000007.png")
    assert layout.frame_path("depth_exr", 3) == Path("/x/Pixelwise Depths/depth_000003.exr")


def test_frame_streams_follow_the_options():
    none = StreamOptions(write_exr=False)
    assert [s.name for s in frame_streams(none, 0, 5)] == ["rgb", "depth_png"]
    every = StreamOptions(write_exr=True, write_normals=True, write_flow=True, write_scene_flow=True, polyps=True,
                          artefacts=True)
    assert [s.name for s in frame_streams(every, 3, 5)] == [s.name for s in STREAMS]
    assert "flow" not in [s.name for s in frame_streams(every, 4, 5)]  # pairwise: not for the last frame


def test_reader_gives_the_stored_camera_streams_and_poses(sequence):
    seq = open_sequence(sequence)
    meta = json.loads((sequence / "meta.json").read_text())
    assert seq.complete and seq.indices == [0, 1, 2] and seq.organ == "colon"
    assert np.allclose(seq.camera.K, meta["camera"]["K"]) and seq.fps == meta["camera"]["fps"]
    assert set(seq.streams) == {"rgb", "depth_png", "depth_exr", "mask"}
    rgb, depth = seq.rgb(1), seq.depth(1)
    assert rgb.shape == (seq.camera.height, seq.camera.width, 3) and rgb.dtype == np.uint8
    assert depth.dtype == np.float32 and depth.shape == rgb.shape[:2]
    png = seq.read("depth_png", 1)
    assert np.abs(png - depth).max() <= meta["depth_png"]["unit_m"]  # the 16-bit copy, quantized
    assert seq.read("normals", 0) is None and seq.mask(0).shape == rgb.shape[:2]
    assert seq.poses.shape == (3, 4, 4) and seq.poses_file.name == "trajectory_tum.txt"


def test_reader_errors_are_one_line_user_errors(sequence, tmp_path):
    with pytest.raises(DataError, match="is not a folder"):
        open_sequence(tmp_path / "missing")
    with pytest.raises(DataError, match="has no meta.json"):
        open_sequence(tmp_path)
    (tmp_path / "meta.json").write_text("{not json")
    with pytest.raises(DataError, match="cannot read"):
        open_sequence(tmp_path)
    (tmp_path / "meta.json").write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(DataError, match="is not the meta.json of an endosynth-sequence"):
        open_sequence(tmp_path)
    assert issubclass(DataError, UserError)


def test_prepare_checks_before_anything_is_written(sequence, tmp_path):
    cfg = load_config(None, [SMALL, {"frames": 3, "seed": 4, "out": str(sequence.parent), "polyps": {"count": 1}}])
    assert sequence_state(cfg) == "complete"
    with pytest.raises(ConfigError, match="not empty; use --overwrite or --resume"):
        prepare_render_dir(cfg, overwrite=False, resume=False)
    assert prepare_render_dir(cfg, overwrite=False, resume=True).root == sequence
    other = load_config(None, [SMALL, {"frames": 3, "seed": 4, "out": str(sequence.parent)}])
    with pytest.raises(ConfigError, match=r"different settings \(polyps\)"):
        prepare_render_dir(other, overwrite=False, resume=True)
    with pytest.raises(ConfigError, match="lies inside the input .*no command writes into its input"):
        prepare_derived_dir(sequence, sequence / "inner", overwrite=False)
    with pytest.raises(ConfigError, match="must lie outside the source"):
        prepare_derived_dir(sequence, sequence.parent, overwrite=False)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigError, match="is not writable"):
        check_writable(tmp_path / "file" / "below")
    assert not (tmp_path / "file" / "below").exists()
