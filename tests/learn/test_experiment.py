"""`learn experiment` end to end on a tiny config, and its config validation."""

import json
from pathlib import Path

import pytest
import yaml

from learn.cli import main as learn_main
from learn.experiment import ExperimentError, load_experiment, run_experiment
from tests.paths import REPO

# the spline model: its camera moves in 4 frames (the capsule model may rest), which the baselines need
SMALL = {"texture.height_px": 256, "texture.width_px": 512, "texture.texel_size_m": 0.00064,
         "trajectory.model": "spline"}


def write(tmp_path, cfg):
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


@pytest.mark.gl
def test_tiny_experiment_writes_one_report(tmp_path, monkeypatch):
    cfg = {
        "name": "tiny",
        "render": {"train": [{"seed": 5, "frames": 12, "set": SMALL}],
                   "test": {"held_out": [{"seed": 6, "frames": 4, "set": SMALL}]}},
        "train": {"epochs": 1, "max_steps_per_epoch": 1, "size": [64, 64], "batch_size": 2},
        "variants": ["sc-sfmlearner"],
        "max_depth_m": 0.2,
    }
    out = tmp_path / "report"
    assert learn_main(["experiment", str(write(tmp_path, cfg)), "--out", str(out), "--no-progress"]) == 0
    results = json.loads((out / "results.json").read_text())
    base = results["baselines"]["held_out"]
    assert base["constant_depth_rmse"] > 0 and base["zero_motion_ate"] > 0
    assert base["zero_motion_rpe_rot_mean_deg"] > 0 and base["constant_velocity_rpe_trans_mean"] >= 0
    assert 0 < base["prior_depth_rmse"] and 0 < base["prior_depth_abs_rel"]
    assert "rmse" in results["variants"]["sc-sfmlearner"]["held_out"]
    health = results["training"]["sc-sfmlearner"]
    assert health["epochs"] == 1 and health["val_disp_spread"] > 0 and health["depth_collapsed"] is False
    assert health["restarts"] == 0 and health["seed"] == 0
    report = (out / "report.md").read_text()
    assert "## Verdicts on `held_out`" in report and "| sc-sfmlearner | " in report
    assert "vs fixed depth map (depth RMSE [m])" in report and "vs best constant depth" in report
    seqs = results["runs"]["sc-sfmlearner"]["tests"]["held_out"]
    assert list(seqs) == list(results["sequences"]["held_out"]) and "rmse" in next(iter(seqs.values()))
    # A second call (the same folder spelled differently) reuses the rendered data and the finished run ...
    monkeypatch.chdir(tmp_path)
    assert learn_main(["experiment", str(write(tmp_path, cfg)), "--out", "report", "--no-progress"]) == 0
    # ... but refuses to report a finished run under settings it was not trained with.
    cfg["train"]["lr"] = 1e-3
    with pytest.raises(ExperimentError, match="other settings"):
        run_experiment(write(tmp_path, cfg), out, progress=False)


@pytest.mark.parametrize("bad, needle", [
    ({"wibble": 1}, "unknown keys"),
    ({"variants": ["nope"]}, "unknown variant"),
    ({"train": {"colour": 1}}, "unknown train keys"),
    ({"variant_train": {"sc-sfmlearner": {"epochs": 1}}}, "not in variants"),
    ({"variant_train": {"endosfm": {"colour": 1}}}, "unknown variant_train.endosfm keys"),
    ({"variant_train": ["endosfm"]}, "must map variant names"),
    ({"variant_train": {"endosfm": [1]}}, "variant_train.endosfm must be a mapping"),
])
def test_config_errors(tmp_path, bad, needle):
    cfg = {"render": {"train": [{"frames": 3}], "test": {"t": [{"frames": 3}]}}, "variants": ["endosfm"], **bad}
    with pytest.raises(ExperimentError, match=needle):
        load_experiment(write(tmp_path, cfg))


def test_variant_train_overrides_the_shared_train_block():
    from learn.experiment import variant_train_settings

    cfg = {"train": {"epochs": 9, "size": [64, 64], "lr": 3e-4}, "variants": ["endosfm", "supervised"],
           "variant_train": {"supervised": {"epochs": 2, "size": [32, 32]}}}
    assert variant_train_settings(cfg, "endosfm") == {"epochs": 9, "size": (64, 64), "lr": 3e-4}
    assert variant_train_settings(cfg, "supervised") == {"epochs": 2, "size": (32, 32), "lr": 3e-4}
    assert cfg["train"] == {"epochs": 9, "size": [64, 64], "lr": 3e-4}  # not modified


def test_shipped_configs_validate():

    for path in sorted((REPO / "experiments").glob("*.yaml")):
        load_experiment(path)


@pytest.mark.gl
def test_named_training_sets_train_each_variant_on_each(tmp_path, experiment_renders, quick_figures):
    """render.train as a mapping (e.g. domain randomization off / on): one run per set."""
    randomized = {**SMALL, "randomize.enabled": True, "effects.noise.enabled": True}
    cfg = {
        "name": "dr",
        "render": {"train": {"fixed": [{"seed": 5, "frames": 12, "set": SMALL}],
                             "randomized": [{"seed": 5, "frames": 12, "set": randomized}]},
                   "test": {"held_out": [{"seed": 6, "frames": 4, "set": SMALL}],
                            "held_out_2": [{"seed": 7, "frames": 4, "set": SMALL}]}},
        "train": {"epochs": 1, "max_steps_per_epoch": 1, "size": [64, 64], "batch_size": 2},
        "variants": ["sc-sfmlearner"],
        "fixed_depth_from": {"held_out": ["fixed"], "held_out_2": ["randomized"]},
    }
    out = tmp_path / "report"
    # the plain sequences are the other experiment tests' (rendered once); the randomized one is rendered here
    path = write(tmp_path, cfg)
    experiment_renders.seed(path, out, {"fixed", "held_out", "held_out_2"})
    assert learn_main(["experiment", str(path), "--out", str(out), "--no-progress"]) == 0
    results = json.loads((out / "results.json").read_text())
    assert set(results["variants"]) == {"sc-sfmlearner [train: fixed]", "sc-sfmlearner [train: randomized]"}
    assert results["training"]["sc-sfmlearner [train: randomized]"]["train_set"] == "randomized"
    # Each run is tested on both pairs' test sets, each beside that test set's own baselines; one
    # sequence per test set is a single draw, and the report says so.
    report = (out / "report.md").read_text()
    for test in ("held_out", "held_out_2"):
        table = report.split(f"## Verdicts on `{test}`")[1].split("##")[0]
        assert "| sc-sfmlearner [train: fixed] |" in table and "| sc-sfmlearner [train: randomized] |" in table
    assert "**Few test sequences** in `held_out`, `held_out_2`" in report
    assert results["sequences"]["held_out"] != results["sequences"]["held_out_2"]
    assert len(list((out / "data" / "train" / "fixed").iterdir())) == 1
    # ... and each run trained on its own set's folder (the fixed one holds the seeded render)
    trained = sorted(tuple(Path(d).resolve() for d in json.loads(c.read_text())["data"])
                     for c in (out / "runs").glob("*/config.json"))
    sets = [out / "data" / "train" / t for t in ("fixed", "randomized")]
    assert trained == sorted((p.resolve(),) for folder in sets for p in folder.iterdir())
    meta = json.loads((next((out / "data" / "train" / "randomized").iterdir()) / "meta.json").read_text())
    assert meta["randomization"] and meta["config"]["effects"]["noise"]["enabled"] is True


@pytest.mark.parametrize("config", sorted((REPO / "experiments").glob("*.yaml")),
                         ids=lambda p: p.stem)
def test_shipped_experiment_configs_are_valid(config):
    """Every shipped config loads, each variant's train settings build a TrainConfig, and each sequence
    spec (organ, camera, per-sequence `set`) builds a render config."""
    from learn.config import TrainConfig
    from learn.experiment import load_spec
    from synth.config import load_config, parse_assignment

    spec = load_spec(config)
    assert spec.runs
    for run in spec.runs:  # a run's init is another run's last.pt (as the spec checks it)
        TrainConfig(variant=run.variant, init=run.init and f"{run.init}/last.pt", **run.train)
    for seq in [s for group in [*spec.train_sets.values(), *spec.test_sets.values()] for s in group]:
        overrides = [parse_assignment(f"{k}={v}") for k, v in seq.overrides.items()]
        overrides.append(seq.settings())
        load_config(None, overrides)


def test_report_warns_about_a_collapsed_depth_network():
    from learn.experiment import report_markdown

    base = {"constant_depth_rmse": 0.02, "constant_depth_abs_rel": 0.3, "zero_motion_ate": 0.1,
            "constant_velocity_ate": 0.03}
    row = {"rmse": 0.02, "abs_rel": 0.3, "a1": 0.4, "ate_rmse": 0.09, "rpe_trans_mean": 0.01, "rpe_rot_mean_deg": 4.0}
    results = {"name": "x", "baselines": {"t": base}, "variants": {"endosfm": {"t": row}, "supervised": {"t": row}},
               "training": {"endosfm": {"epochs": 12, "val_disp_spread": 0.0, "depth_collapsed": True},
                            "supervised": {"epochs": 2, "val_disp_spread": 0.3, "depth_collapsed": False},
                            "sc-sfmlearner": {"epochs": 2, "val_disp_spread": 0.3, "depth_collapsed": False,
                                              "restarts": 1, "seed": 1000003}}}
    report = report_markdown(results)
    assert "endosfm's depth network collapsed" in report
    assert "supervised's depth network collapsed" not in report
    assert "sc-sfmlearner's depth network collapsed to a constant depth 1 time(s)" in report
    assert "seed 1000003" in report and "endosfm's depth network collapsed to a constant depth 1" not in report


def test_report_scores_rotation_against_zero_motion():
    from learn.experiment import report_markdown

    base = {"constant_depth_rmse": 0.02, "constant_depth_abs_rel": 0.3, "zero_motion_ate": 0.1,
            "constant_velocity_ate": 0.03, "zero_motion_rpe_trans_mean": 0.003, "zero_motion_rpe_rot_mean_deg": 2.5,
            "constant_velocity_rpe_trans_mean": 0.002, "constant_velocity_rpe_rot_mean_deg": 3.0}
    rows = {"better": {"rmse": 0.02, "ate_rmse": 0.02, "rpe_trans_mean": 0.001, "rpe_rot_mean_deg": 2.0},
            "worse": {"rmse": 0.02, "ate_rmse": 0.02, "rpe_trans_mean": 0.001, "rpe_rot_mean_deg": 3.0}}
    variants = {k: {"t": v} for k, v in rows.items()}
    report = report_markdown({"name": "x", "baselines": {"t": base}, "variants": variants})
    assert "| baseline: zero motion | - | - | - | 0.1 | 0.003 | 2.5 |" in report
    assert "| baseline: constant velocity | - | - | - | 0.03 | 0.002 | 3 |" in report
    assert "better: depth RMSE" in report and "rotation RPE +20.0% vs zero motion" in report
    assert "rotation RPE -20.0% vs zero motion" in report
    # Results written before the RPE baselines existed still make a report.
    old = {k: v for k, v in base.items() if "rpe" not in k}
    report = report_markdown({"name": "x", "baselines": {"t": old}, "variants": variants})
    assert "| baseline: zero motion | - | - | - | 0.1 | - | - |" in report and "vs zero motion" not in report


def test_own_pair_summary_only_where_tables_mix_training_sets():
    from learn.experiment.report import own_pair_summary

    base = {"constant_depth_rmse": 0.02, "prior_depth_rmse": 0.025, "constant_velocity_ate": 0.04,
            "zero_motion_rpe_rot_mean_deg": 2.0}
    row = {"rmse": 0.02, "ate_rmse": 0.03, "rpe_rot_mean_deg": 2.5}
    results = {"config": {"fixed_depth_from": {"t1": ["s1"], "t2": ["s2"]}}, "baselines": {"t1": base, "t2": base},
               "variants": {"a [s1]": {"t1": row, "t2": row}, "a [s2]": {"t1": row, "t2": row}},
               "training": {"a [s1]": {"train_set": "s1"}, "a [s2]": {"train_set": "s2"}}}
    lines = own_pair_summary(results)
    assert "| t1 | a [s1] | 0.02 | +20.0% | 0.03 | +25.0% | -25.0% |" in lines
    assert "| t2 | a [s2] | 0.02 | +20.0% | 0.03 | +25.0% | -25.0% |" in lines
    assert not any("| t1 | a [s2]" in x or "| t2 | a [s1]" in x for x in lines)
    # No pairing: no summary; a run without a recorded train_set (older results) is no one's own.
    assert own_pair_summary({**results, "config": {}}) == []
    older = {**results, "training": {"a [s1]": {"train_set": "s1"}, "a [s2]": {}}}
    lines = own_pair_summary(older)
    assert not any("a [s2]" in x for x in lines) and any("a [s1]" in x for x in lines)
    # The adaptation form: each run tested on one test set, a source-only run among them (trained
    # on a set no test set is paired with): the tables say it all, and no row is dropped.
    results["variants"] = {"a [s1]": {"t1": row}, "a [s2]": {"t2": row}, "source": {"t1": row}}
    results["training"]["source"] = {"train_set": "s0"}
    assert own_pair_summary(results) == []


def test_the_spec_is_typed(tmp_path):
    from learn.experiment import ExperimentSpec, SequenceSpec, load_spec

    cfg = {"render": {"train": {"a": [{"organ": "stomach", "frames": 3, "set": {"texture.height_px": 256}}]},
                      "test": {"t": [{"seed": 4}]}},
           "variants": ["endosfm", "supervised"], "train": {"epochs": 3, "size": [64, 64]},
           "variant_train": {"supervised": {"epochs": 1}}, "max_depth_m": 0.2}
    spec = load_spec(write(tmp_path, cfg))
    assert isinstance(spec, ExperimentSpec) and spec.name == "exp" and spec.max_depth_m == 0.2
    assert spec.train_sets == {"a": [SequenceSpec(organ="stomach", frames=3, overrides={"texture.height_px": 256})]}
    assert spec.test_sets["t"][0].settings() == {"seed": 4}
    assert spec.train_settings("endosfm") == {"epochs": 3, "size": (64, 64)}
    assert spec.train_settings("supervised") == {"epochs": 1, "size": (64, 64)}
    assert spec.raw == cfg and load_experiment(write(tmp_path, cfg)) == cfg


@pytest.mark.parametrize("bad, needle", [
    ({"train": {"epochs": 0}}, "train settings of endosfm: epochs must be >= 1"),
    ({"train": {"lr_schedule": "step"}}, "unknown lr_schedule"),
    ({"max_depth_m": -1}, "max_depth_m must be a positive number"),
    ({"render": {"train": [3], "test": {"t": [{"frames": 3}]}}}, "a sequence must be a mapping"),
    ({"render": {"train": [{"frames": 3, "set": [1]}], "test": {"t": [{"frames": 3}]}}}, "`set` must map"),
    ({"render": {"train": "x", "test": {"t": [{"frames": 3}]}}}, "render.train must be a list"),
    ({"variants": "endosfm"}, "variants must be a list"),
])
def test_more_config_errors_are_one_line(tmp_path, bad, needle):
    cfg = {"render": {"train": [{"frames": 3}], "test": {"t": [{"frames": 3}]}}, "variants": ["endosfm"], **bad}
    path = write(tmp_path, cfg)
    with pytest.raises(ExperimentError, match=needle) as info:
        load_experiment(path)
    assert str(path) in str(info.value) and len(str(info.value).splitlines()) == 1


@pytest.mark.gl
def test_report_shows_each_models_depth_on_real_frames(tmp_path, experiment_renders, quick_figures):
    import cv2
    import numpy as np

    frames = tmp_path / "frames"
    frames.mkdir()
    rng = np.random.default_rng(0)
    for name in ("pillcam_colon2_1.png", "highcam_exvivo_1.png"):  # stand-ins with the real files' names
        cv2.imwrite(str(frames / name), rng.integers(0, 255, (96, 96, 3), dtype=np.uint8))
    cfg = {
        "name": "tiny_real",
        "render": {"train": [{"seed": 5, "frames": 12, "set": SMALL}],
                   "test": {"held_out": [{"seed": 6, "frames": 4, "set": SMALL}]}},
        "train": {"epochs": 1, "max_steps_per_epoch": 1, "size": [64, 64], "batch_size": 2},
        "variants": ["sc-sfmlearner", "monodepth2"],
        "real_frames": "frames",  # relative to the experiment file's folder
    }
    out = tmp_path / "report"
    experiment_renders.seed(write(tmp_path, cfg), out)  # the sequences other tests render too
    assert learn_main(["experiment", str(write(tmp_path, cfg)), "--out", str(out), "--no-progress"]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["real_frames"]["frames"] == ["pillcam_colon2_1.png", "highcam_exvivo_1.png"]
    figure = cv2.imread(str(out / "real_frames.png"))
    assert figure.shape[:2] == (2 * 160, 3 * 160)  # two frames; the frame, then one column per model
    report = (out / "report.md").read_text()
    assert "![real frames](real_frames.png)" in report and "not a measurement" in report
    cfg["real_frames"] = "nope"
    assert learn_main(["experiment", str(write(tmp_path, cfg)), "--out", str(out), "--no-progress"]) == 0
    assert "is not there: no picture" in (out / "report.md").read_text()


@pytest.mark.gl
def test_runs_start_from_another_runs_weights(tmp_path, monkeypatch, experiment_renders, quick_figures):
    """`runs` with init (the adaptation experiment's form): the fine-tuned run starts from the
    source run's last weights, is evaluated only on its test set, and the fixed depth map comes
    from the training set named for that test set."""
    import torch

    cfg = {
        "name": "adapt",
        "render": {"train": {"source": [{"seed": 5, "frames": 12, "set": SMALL}],
                             "target": [{"seed": 7, "frames": 12, "domain": "ex-vivo", "camera": "pillcam",
                                         "set": SMALL}]},
                   "test": {"target_test": [{"seed": 6, "frames": 4, "domain": "ex-vivo", "camera": "pillcam",
                                             "set": SMALL}],
                            "source_test": [{"seed": 6, "frames": 4, "set": SMALL}]}},
        "train": {"epochs": 1, "max_steps_per_epoch": 1, "size": [64, 64], "batch_size": 2},
        "runs": {"source_only": {"variant": "supervised", "train_set": "source"},
                 "pretrained": {"variant": "endosfm", "train_set": "target", "init": "source_only",
                                "train": {"lr": 1e-4}, "test": ["target_test"]},
                 "anchored": {"variant": "endosfm", "train_set": "target", "init": "source_only",
                              "anchor_set": "source", "test": ["target_test"]}},
        "fixed_depth_from": {"target_test": ["target"]},
    }
    out = tmp_path / "report"
    # the in-vivo sequences are the other experiment tests' (rendered once); the ex-vivo ones are rendered here
    experiment_renders.seed(write(tmp_path, cfg), out, {"source", "source_test"})
    assert learn_main(["experiment", str(write(tmp_path, cfg)), "--out", str(out), "--no-progress"]) == 0
    results = json.loads((out / "results.json").read_text())
    assert set(results["variants"]["source_only"]) == {"target_test", "source_test"}
    assert set(results["variants"]["pretrained"]) == {"target_test"}
    assert results["training"]["pretrained"]["init"] == "source_only"
    stored = json.loads((out / "runs" / "pretrained" / "config.json").read_text())
    assert Path(stored["init"]).samefile(out / "runs" / "source_only" / "last.pt") and stored["lr"] == 1e-4
    # the anchored run: the source set's sequences are its anchor, and its steps log the anchor's terms
    anchored = json.loads((out / "runs" / "anchored" / "config.json").read_text())
    source_root = next((out / "data" / "train" / "source").iterdir())
    assert [Path(p).resolve() for p in anchored["anchor_data"]] == [source_root.resolve()]
    assert stored["anchor_data"] == [] and set(results["variants"]["anchored"]) == {"target_test"}
    last = json.loads((out / "runs" / "anchored" / "metrics.jsonl").read_text().splitlines()[-1])
    assert last["train/anchor_depth"] > 0
    # the fine-tuned run's first step started from the source weights: one Adam step of lr 1e-4
    # moves no weight by more than ~1e-4 (random initialisations differ by O(0.1))
    src = torch.load(out / "runs" / "source_only" / "last.pt", weights_only=False)["disp_net"]
    tuned = torch.load(out / "runs" / "pretrained" / "last.pt", weights_only=False)["disp_net"]
    moved = max((tuned[k].float() - src[k].float()).abs().max().item() for k in src if src[k].is_floating_point()
                and "running" not in k)
    assert moved < 5e-4
    # each test set's fixed depth map: target_test from the target set only, source_test from both
    from learn.baselines import sequence_baselines, training_depth_prior

    target_root = next((out / "data" / "train" / "target").iterdir())
    test_root = next((out / "data" / "test" / "target_test").iterdir())
    expected = sequence_baselines(test_root, None, training_depth_prior([target_root]))["prior_depth_rmse"]
    assert results["baselines"]["target_test"]["prior_depth_rmse"] == pytest.approx(expected)
    report = (out / "report.md").read_text()
    assert "pretrained started from source_only's last weights" in report
    assert "vs constant velocity" in report
    # cached: the same experiment with the folder spelled differently trains nothing again
    monkeypatch.chdir(tmp_path)
    before = {r: (out / "runs" / r / "last.pt").stat().st_mtime_ns for r in ("pretrained", "anchored")}
    assert learn_main(["experiment", str(write(tmp_path, cfg)), "--out", "report", "--no-progress"]) == 0
    assert {r: (out / "runs" / r / "last.pt").stat().st_mtime_ns for r in before} == before


RUNS = {"src": {"variant": "supervised"}}


@pytest.mark.parametrize("bad, needle", [
    ({"variants": ["endosfm"], "runs": RUNS}, "either variants"),
    ({"runs": []}, "runs must map run names"),
    ({"runs": {"a": {"variant": "nope"}}}, "runs.a.variant must be one of"),
    ({"runs": {"a": {"variant": "endosfm", "colour": 1}}}, "unknown runs.a keys"),
    ({"runs": {"a": {"variant": "endosfm", "train_set": "x"}}}, "runs.a.train_set must name a render.train set"),
    ({"runs": {"a": {"variant": "endosfm", "init": "c"}, "b": {"variant": "endosfm"}}},
     "runs.a.init must name another run"),
    ({"runs": {"a": {"variant": "endosfm", "init": "b"}, "b": {"variant": "endosfm", "init": "a"}}},
     "in a cycle: a -> b -> a"),
    ({"runs": {"a": {"variant": "endosfm", "test": ["nope"]}}}, "runs.a.test names 'nope'"),
    ({"runs": {"a": {"variant": "endosfm", "train": {"init": "x.pt"}}}}, "give init as the run's init"),
    ({"runs": {"a": {"variant": "endosfm", "train": {"epochs": 0}}}}, "train settings of a"),
    ({"runs": {"a": {"variant": "endosfm", "train": {"bn_affine_only": "no"}}}},
     "train settings of a: bn_affine_only must be true or false, got 'no'"),
    ({"runs": {"a": {"variant": "endosfm", "train": {"rotation_prior_weight": 1.0}}}},
     "train settings of a: .*give init"),
    ({"runs": {"a": {"variant": "supervised"}, "b": {"variant": "monodepth2", "init": "a",
                                                     "train": {"rotation_prior_weight": 1.0}}}},
     "train settings of b: rotation_prior_weight applies to the Endo-SfMLearner objective"),
    ({"runs": {"a/b": {"variant": "endosfm"}}}, "cannot be a folder name"),
    ({"runs": {"a": {"variant": "endosfm", "anchor_set": "x"}}}, r"runs.a.anchor_set must name a render.train set"),
    ({"runs": {"a": {"variant": "supervised", "anchor_set": ""}}}, r"runs.a.anchor_set must name"),
    ({"runs": {"a": {"variant": "endosfm", "train": {"anchor_data": ["x"]}}}}, "unknown"),
    ({"render": {"train": {"s": [{"frames": 3}]}, "test": {"t": [{"frames": 3}]}},
      "runs": {"a": {"variant": "supervised", "train_set": "s", "anchor_set": "s"}}}, "is supervised already"),
    ({"runs": RUNS, "fixed_depth_from": {"nope": ["x"]}}, "fixed_depth_from names 'nope'"),
    ({"runs": RUNS, "fixed_depth_from": {"t": "x"}}, "fixed_depth_from.t must be a non-empty list"),
    ({"runs": RUNS, "fixed_depth_from": {"t": ["x"]}}, "fixed_depth_from.t names 'x'"),
])
def test_runs_config_errors_are_one_line(tmp_path, bad, needle):
    cfg = {"render": {"train": [{"frames": 3}], "test": {"t": [{"frames": 3}]}}, **bad}
    path = write(tmp_path, cfg)
    with pytest.raises(ExperimentError, match=needle) as info:
        load_experiment(path)
    assert str(path) in str(info.value) and len(str(info.value).splitlines()) == 1


def test_runs_are_ordered_so_that_each_init_comes_first(tmp_path):
    """A run may be listed before the run it starts from: the spec orders them, and Ray's waves
    start a run only after the run it starts from has finished."""
    from learn.experiment import load_spec
    from learn.experiment.run import _waves

    runs = {"tuned": {"variant": "endosfm", "init": "mid"}, "mid": {"variant": "endosfm", "init": "base"},
            "base": {"variant": "supervised"}, "other": {"variant": "endosfm"}}
    cfg = {"render": {"train": [{"frames": 3}], "test": {"t": [{"frames": 3}]}}, "runs": runs}
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    spec = load_spec(path)
    assert [r.name for r in spec.runs] == ["base", "mid", "tuned", "other"]
    assert [[r.name for r in wave] for wave in _waves(spec.runs)] == [["base", "other"], ["mid"], ["tuned"]]
    assert all(r.tests == ("t",) and r.train_set == "" for r in spec.runs)


def test_select_runs_keeps_the_named_runs_their_inits_and_their_sequences(tmp_path):
    """`learn experiment --runs`: one seed pair of a file of several, e.g. adaptation.yaml."""
    from learn.experiment.spec import load_spec, select_runs

    spec = load_spec(REPO / "experiments" / "adaptation.yaml")
    mixed = select_runs(spec, ["target_anchored_c"])
    assert [r.name for r in mixed.runs] == ["source_only_c", "target_anchored_c"]
    assert mixed.runs[1].anchor_set == "source_c" and set(mixed.train_sets) == {"source_c", "target_c"}
    prior = select_runs(spec, ["target_rotation_prior_long_c"])
    assert [r.name for r in prior.runs] == ["source_long_c", "target_bn_stats_long_c", "target_rotation_prior_long_c"]
    assert prior.runs[2].init == "target_bn_stats_long_c" and prior.runs[2].train["rotation_prior_weight"] == 1.0
    both = select_runs(spec, ["target_pose_prior_long_a"])
    assert [r.name for r in both.runs] == ["source_long_a", "target_bn_stats_long_a", "target_pose_prior_long_a"]
    assert both.runs[2].train["translation_length_prior_weight"] == 1.0 == both.runs[2].train["rotation_prior_weight"]
    full = select_runs(spec, ["target_full_prior_long_b"]).runs[2].train
    assert full["freeze_bn_stats"] is True and full["translation_direction_prior_weight"] == 1.0
    part = select_runs(spec, ["target_pretrained_b", "target_supervised_b"])
    assert [r.name for r in part.runs] == ["source_only_b", "target_pretrained_b", "target_supervised_b"]
    assert set(part.train_sets) == {"source_b", "target_b"} and set(part.test_sets) == {"target_test_b"}
    assert part.fixed_depth_from == {"target_test_b": ("target_b",)} and part.real_frames == spec.real_frames
    with pytest.raises(ExperimentError, match="--runs names 'nope'; allowed: source_only_a, ") as info:
        select_runs(spec, ["nope"])
    assert len(str(info.value).splitlines()) == 1
    out = tmp_path / "report"
    assert learn_main(["experiment", str(REPO / "experiments" / "adaptation.yaml"), "--out", str(out),
                       "--runs", "nope"]) == 2
    assert not out.exists()


def test_fresh_pair_adaptation_runs_adaptation_yaml_recipes_unchanged_on_new_seeds():
    """experiments/adaptation_fresh.yaml claims to test adaptation.yaml's chosen rows unchanged on
    seed triples none of adaptation.yaml's sequences use: every run's settings, init chain and
    sequence settings equal pair a's, only the seeds differ (the replicate form: run NAME@PAIR.s0)."""
    from dataclasses import replace

    from learn.experiment.spec import load_spec

    old = load_spec(REPO / "experiments" / "adaptation.yaml")
    new = load_spec(REPO / "experiments" / "adaptation_fresh.yaml")
    old_runs = {r.name: r for r in old.runs}
    assert len(new.runs) == 12
    for run in new.runs:
        label = new.run_labels[run.name]
        base, pair = label["recipe"], label["replicate"]
        ref = old_runs[f"{base}_a"]
        assert run.variant == ref.variant and run.train == ref.train | {"seed": 0}, run.name
        assert run.train_set.replace(f"@{pair}", "_a") == ref.train_set
        assert (run.init or "").replace(f"@{pair}.s0", "_a") == (ref.init or "")
        assert run.tests == (f"target_test@{pair}",)

    def unseeded(spec):
        return {name: [replace(s, seed=None) for s in seqs]
                for name, seqs in {**spec.train_sets, **spec.test_sets}.items()}

    old_seqs, new_seqs = unseeded(old), unseeded(new)
    for name, seqs in new_seqs.items():
        assert seqs == old_seqs[name.split("@")[0] + "_a"], name

    def seeds(spec):
        return {s.seed for seqs in {**spec.train_sets, **spec.test_sets}.values() for s in seqs}

    assert seeds(new) == {51, 52, 53, 61, 62, 63, 71, 72, 73} and not seeds(new) & seeds(old)
    assert new.max_depth_m == old.max_depth_m and new.real_frames == old.real_frames
