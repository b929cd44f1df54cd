"""Paths the tests share (the test tree mirrors the packages, so no test computes the root itself)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]  # the repository root
TEST_DATA = REPO / "tests" / "data"
