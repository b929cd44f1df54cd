"""Rendering on Ray (a local 2-CPU Ray instance): the same bytes as the local path, finished
sequences skipped, and a task whose worker dies mid-sequence retried to the same bytes."""

from __future__ import annotations

import filecmp
import os
from pathlib import Path

import pytest

from synth.config import load_config
from synth.errors import ConfigError
from synth.pipeline import render_sequence
from tests.fakes import dying_fake_renderer, fake_renderer
from tests.paths import REPO

ray = pytest.importorskip("ray")
# xdist_group: with `pytest -n 2 --dist loadgroup` the tests that start a local Ray run on one worker.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("ray")]

SMALL = {"texture": {"height_px": 64, "width_px": 128, "texel_size_m": 0.00256}, "frames": 8}


def _cfgs(out: Path, seeds=(1, 2)):
    return [load_config(None, [SMALL, {"seed": s, "out": str(out)}]) for s in seeds]


def _files(root: Path) -> list[Path]:
    return sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())


def _same(a: Path, b: Path) -> bool:
    return _files(a) == _files(b) and all(filecmp.cmp(a / r, b / r, shallow=False) for r in _files(a))


@pytest.fixture(scope="module")
def local_ray(tmp_path_factory):
    marker_dir = tmp_path_factory.mktemp("markers")
    os.environ["SYNTH_TEST_DIE_MARKER_DIR"] = str(marker_dir)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR",
             runtime_env={"env_vars": {"PYTHONPATH": str(REPO), "SYNTH_TEST_DIE_MARKER_DIR": str(marker_dir),
                                       "OMP_NUM_THREADS": "1"}})
    yield marker_dir
    ray.shutdown()


@pytest.fixture(scope="module")
def local_reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    return [render_sequence(c, progress=False, workers=1, renderer_factory=fake_renderer) for c in _cfgs(out)]


def test_ray_render_is_byte_identical_to_local_and_skips_finished(local_ray, local_reference, tmp_path):
    from synth.cluster import render_on_ray

    roots = render_on_ray(_cfgs(tmp_path), progress=False, renderer_factory=fake_renderer)
    assert [r.name for r in roots] == [r.name for r in local_reference]
    assert all(_same(a, b) for a, b in zip(roots, local_reference, strict=True))
    before = {r: (r / "meta.json").stat().st_mtime_ns for r in roots}
    again = render_on_ray(_cfgs(tmp_path), progress=False, renderer_factory=fake_renderer)
    assert again == roots and all((r / "meta.json").stat().st_mtime_ns == before[r] for r in roots)  # skipped


def test_a_killed_task_is_retried_and_resumes_to_the_same_bytes(local_ray, local_reference, tmp_path):
    from synth.cluster import render_on_ray

    roots = render_on_ray(_cfgs(tmp_path), progress=False, renderer_factory=dying_fake_renderer)
    died = sorted(p.name for p in local_ray.iterdir())
    assert died == [f"died-{r.name}" for r in local_reference]  # each first attempt died mid-sequence
    assert all(_same(a, b) for a, b in zip(roots, local_reference, strict=True))


def test_unreachable_cluster_and_missing_ray_are_one_line_errors(monkeypatch):
    import time

    import synth.cluster as cluster

    t0 = time.monotonic()
    with pytest.raises(ConfigError, match="cannot reach the Ray cluster at '127.0.0.1:1'"):
        cluster.check_reachable("127.0.0.1:1")
    assert time.monotonic() - t0 < 10
    with pytest.raises(ConfigError, match="must be auto, host:port or ray://host:port"):
        cluster.check_reachable("nowhere")
    monkeypatch.setattr(cluster, "_ray", lambda: (_ for _ in ()).throw(ConfigError("--ray needs Ray")))
    with pytest.raises(ConfigError, match="needs Ray"):
        cluster.connect("ray://nowhere:1")


@pytest.mark.gl
def test_cli_ray_render_of_two_sequences_equals_the_local_render(local_ray, tmp_path):
    from synth.cli import main

    small = ["--frames", "3", "--sequences", "2", "--seed", "7", "--effects", "none", "--no-progress",
             "--set", "texture.height_px=128", "--set", "texture.width_px=256", "--set", "texture.texel_size_m=0.00128"]
    assert main(["render", "--out", str(tmp_path / "local"), "--workers", "1", *small]) == 0
    assert main(["render", "--out", str(tmp_path / "ray"), "--ray", *small]) == 0
    names = sorted(p.name for p in (tmp_path / "local").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "ray").iterdir()) and len(names) == 2
    for n in names:
        assert _same(tmp_path / "local" / n, tmp_path / "ray" / n), n
