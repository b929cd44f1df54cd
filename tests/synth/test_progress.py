"""Progress output: sparse plain lines when stderr is a log file, not a terminal."""

from __future__ import annotations

import io
import time

from synth import progress


def test_a_log_gets_a_few_lines_not_a_redraw_per_step(monkeypatch):
    log = io.StringIO()  # not a terminal
    monkeypatch.setattr(progress.sys, "stderr", log)
    monkeypatch.setattr(progress, "LOG_INTERVAL_S", 3600.0)
    with progress.progress_bar(total=2000, desc="seq", unit="frame") as bar:
        assert bar.mininterval == 3600.0 and bar.ascii  # a log: plain, at most one line per interval
        for _ in range(2000):
            bar.update(1)
    text = log.getvalue()
    assert "2000/2000" in text and len(text) < 1000, len(text)


def test_disabled_shows_nothing(monkeypatch):
    log = io.StringIO()
    monkeypatch.setattr(progress.sys, "stderr", log)
    for _ in progress.progress_bar(range(10), enabled=False):
        time.sleep(0)
    assert log.getvalue() == ""
