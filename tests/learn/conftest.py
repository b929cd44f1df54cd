"""Fixtures of the learn tests."""

import json
import shutil
from pathlib import Path

import pytest


@pytest.fixture(scope="module")
def two_sequences(small_sequence, tmp_path_factory):
    """A data folder of two copies (a, b) of the small rendered sequence."""
    root = tmp_path_factory.mktemp("data")
    for name in ("a", "b"):
        shutil.copytree(small_sequence, root / name)
    return root


class ExperimentRenders:
    """Renders of experiment sequences, each made once per test session (per xdist worker) and
    copied into a report folder's data/ where `learn experiment` would render it: the experiment
    finds it complete with its settings (the render cache's own test: `synth.sequence`'s state
    check) and reuses it, as it reuses its own earlier renders. Several experiment tests share a
    few sequences (tests/learn/test_experiment.py's SMALL spline sequences of seeds 5, 6 and 7),
    which each rendered again before."""

    def __init__(self, root: Path):
        self.root = root
        self.done: dict[str, Path] = {}

    def _rendered(self, spec) -> Path:
        from learn.experiment.cache import render_cached

        key = json.dumps([spec.organ, spec.domain, spec.camera, spec.seed, spec.frames, spec.overrides],
                         sort_keys=True)
        if key not in self.done:
            self.done[key] = render_cached(spec, self.root / str(len(self.done)), False)
        return self.done[key]

    def seed(self, config: Path, out: Path, sets: set[str] | None = None) -> list[str]:
        """Copy the renders of experiment file `config`'s sequences (those of the training and
        test sets named in `sets`; None: all) into the report folder `out` where
        learn.experiment.run puts them; returns the (flat) set names seeded."""
        from learn.experiment.spec import load_spec

        spec = load_spec(config)
        data = out / "data"
        jobs = [(name, s, data / "train" / name if name else data / "train")
                for name, specs in spec.train_sets.items() for s in specs]
        jobs += [(name, s, data / "test" / name) for name, specs in spec.test_sets.items() for s in specs]
        seeded = []
        for name, s, dest in jobs:
            if sets is None or name in sets:
                src = self._rendered(s)
                shutil.copytree(src, dest / src.name)
                seeded.append(name)
        return seeded


@pytest.fixture(scope="session")
def experiment_renders(tmp_path_factory) -> ExperimentRenders:
    return ExperimentRenders(tmp_path_factory.mktemp("experiment_renders"))


def _placeholder_png(path) -> None:
    import cv2
    import numpy as np

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), np.zeros((1, 1, 3), np.uint8))


@pytest.fixture
def quick_eval_figures(monkeypatch):
    """learn eval's depth and trajectory panels (figures/<sequence>_depth.png, _trajectory.png)
    as 1 x 1 PNGs at their paths: matplotlib takes 1.5-2.5 s per evaluated sequence on a 2-core
    CPU. For experiment tests whose assertions are on the numbers and the report, not on the
    pictures: the files are still there, so a report copies and links them as it would the real
    ones. The panels themselves are drawn for real by tests/learn/test_eval.py and by
    test_experiment.py::test_tiny_experiment_writes_one_report."""
    import learn.evaluate

    monkeypatch.setattr(learn.evaluate, "depth_panels", lambda images, gts, preds, path, max_depth=None:
                        _placeholder_png(path))
    monkeypatch.setattr(learn.evaluate, "plot_trajectory", lambda gt, est, path, title="": _placeholder_png(path))


@pytest.fixture
def quick_figures(quick_eval_figures, monkeypatch):
    """quick_eval_figures, and the report's paired plots (figures/<row>_<test>_paired.png, about
    1.4 s each) as 1 x 1 PNGs at their paths; the paired plots are drawn for real by
    test_experiment.py::test_tiny_experiment_writes_one_report and by
    test_experiment_replicates.py::test_a_replicated_experiment_runs_one_replicate_then_reports_all."""
    import learn.experiment.figures

    monkeypatch.setattr(learn.experiment.figures, "paired_plot", lambda comparisons, path, title:
                        _placeholder_png(path))
