"""`learn experiment --ray`: the renders and trainings as Ray tasks (a local 2-CPU Ray) give
the same results as the sequential run, a run started from another run's weights included
(it waits for that run: a later wave)."""

from __future__ import annotations

import json

import pytest

from learn.experiment import run_experiment
from tests.learn.test_experiment import SMALL, write

ray = pytest.importorskip("ray")
torch = pytest.importorskip("torch")
# xdist_group: with `pytest -n 2 --dist loadgroup` the tests that start a local Ray run on one worker.
pytestmark = [pytest.mark.gl, pytest.mark.slow, pytest.mark.xdist_group("ray")]


def test_ray_experiment_matches_the_sequential_one(tmp_path, experiment_renders, quick_figures):
    cfg = {
        "name": "tiny-ray",
        "render": {"train": [{"seed": 5, "frames": 12, "set": SMALL}],
                   "test": {"held_out": [{"seed": 6, "frames": 4, "set": SMALL}]}},
        "train": {"epochs": 1, "max_steps_per_epoch": 1, "size": [64, 64], "batch_size": 2},
        "runs": {"tuned": {"variant": "endosfm", "init": "base", "train": {"lr": 1e-4}},
                 "base": {"variant": "no-brightness"}, "other": {"variant": "sc-sfmlearner"}},
        "max_depth_m": 0.2,
    }
    path = write(tmp_path, cfg)
    # The sequential run takes its sequences from the other experiment tests' renders (the same
    # render_cached, once per session); the Ray run renders them as Ray tasks, and must match.
    experiment_renders.seed(path, tmp_path / "local")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one torch thread here (evaluation) and in the Ray tasks (training)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    try:
        local = run_experiment(path, tmp_path / "local", progress=False)
        on_ray = run_experiment(path, tmp_path / "ray", progress=False, ray="local", threads=1)
    finally:
        ray.shutdown()
        torch.set_num_threads(threads)
    assert json.dumps(on_ray["variants"], sort_keys=True) == json.dumps(local["variants"], sort_keys=True)
    assert on_ray["training"] == local["training"] and on_ray["baselines"] == local["baselines"]
    assert on_ray["training"]["tuned"]["init"] == "base" and set(on_ray["variants"]) == {"base", "tuned", "other"}
    assert (tmp_path / "ray" / "report.md").read_text() == (tmp_path / "local" / "report.md").read_text()
