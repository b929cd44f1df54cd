"""The render pipeline's orchestration with a stand-in renderer (no GL, no pixels from OpenGL):
streams written per frame, meta.json, 1 vs 2 workers, resume, and the temp-file cleanup."""

from __future__ import annotations

import filecmp
import json
from pathlib import Path

import pytest

from synth.config import load_config
from synth.pipeline import render_sequence
from synth.sequence import open_sequence
from synth.sequence.meta import stream_options
from synth.sequence.streams import frame_streams
from tests.fakes import fake_renderer

SMALL = {"texture": {"height_px": 64, "width_px": 128, "texel_size_m": 0.00256},
         "effects": {"noise": {"enabled": False}}, "output": {"write_normals": True, "write_flow": True}}


def _render(out: Path, workers: int, **kw) -> Path:
    cfg = load_config(None, [SMALL, {"frames": 5, "seed": 11, "out": str(out)}])
    return render_sequence(cfg, progress=False, workers=workers, renderer_factory=fake_renderer, **kw)


def _files(root: Path) -> list[Path]:
    return sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())


@pytest.fixture(scope="module")
def fake_sequence(tmp_path_factory) -> Path:
    return _render(tmp_path_factory.mktemp("fake1"), workers=1)


def test_every_enabled_stream_has_its_files_and_meta_documents_them(fake_sequence):
    meta = json.loads((fake_sequence / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["render"]["gl"]["renderer"].startswith("fake")
    seq = open_sequence(fake_sequence)
    options = stream_options(load_config(None, [SMALL]), polyps=False)
    for i in range(5):
        want = {s.name for s in frame_streams(options, i, 5)}
        assert {n for n in ("rgb", "depth_png", "depth_exr", "normals", "flow") if seq.path(n, i).is_file()} == want
    assert "flow" not in {s.name for s in frame_streams(options, 4, 5)}  # the last frame has no successor
    assert meta["normals_png"] and meta["flow_png"] and meta["depth_exr"]
    assert seq.camera.K.tolist() == meta["camera"]["K"] and len(seq.poses) == 5
    assert seq.light_table()["light_gain"].shape == (5,)


def test_two_workers_and_a_resume_write_the_same_bytes(fake_sequence, tmp_path):
    two = _render(tmp_path / "two", workers=2)
    assert _files(two) == _files(fake_sequence)
    assert all(filecmp.cmp(two / rel, fake_sequence / rel, shallow=False) for rel in _files(two)
               if rel.name != "meta.json")
    (two / "Frames" / "image_000003.png").unlink()
    (two / "Normals" / "normal_000001.png").unlink()
    (two / "Flow" / ".tmp-x.png").write_bytes(b"partial")
    again = _render(tmp_path / "two", workers=2, resume=True)
    assert _files(again) == _files(fake_sequence)
    assert all(filecmp.cmp(again / rel, fake_sequence / rel, shallow=False) for rel in _files(again)
               if rel.name != "meta.json")
