"""Clinical artefacts (issue 36): the per-pixel artefact classes and the artefacts rendered so far
(lens fouling). Each artefact has a config block under `artefacts.` and is off by default."""
