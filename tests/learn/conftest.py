"""Fixtures of the learn tests."""

import shutil

import pytest


@pytest.fixture(scope="module")
def two_sequences(small_sequence, tmp_path_factory):
    """A data folder of two copies (a, b) of the small rendered sequence."""
    root = tmp_path_factory.mktemp("data")
    for name in ("a", "b"):
        shutil.copytree(small_sequence, root / name)
    return root
