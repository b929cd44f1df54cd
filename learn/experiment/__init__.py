"""`learn experiment`: render, train and evaluate as an experiment YAML says; one report.

spec: the YAML as typed, validated dataclasses; cache: reuse of rendered sequences and
trained runs; run: the pipeline; report: report.md.
"""

from learn.experiment.report import report_markdown
from learn.experiment.run import run_experiment
from learn.experiment.spec import (
    ExperimentSpec,
    SequenceSpec,
    load_experiment,
    load_spec,
    parse_experiment,
    training_sets,
    variant_train_settings,
)
from synth.errors import ExperimentError

__all__ = [
    "ExperimentError", "ExperimentSpec", "SequenceSpec", "load_experiment", "load_spec", "parse_experiment",
    "report_markdown", "run_experiment", "training_sets", "variant_train_settings",
]
