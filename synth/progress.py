"""Progress bars that suit both a terminal and a log file.

On a terminal: a tqdm bar redrawn as usual. When stderr is not a terminal (a batch job, CI,
`2> log`), tqdm's redraws would fill the log (about 80 kB for 2000 frames), so the bar then
writes a plain line at most every LOG_INTERVAL_S seconds (and at the end).
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from typing import Any

from tqdm import tqdm

LOG_INTERVAL_S = 30.0


def progress_bar(iterable: Iterable | None = None, *, total: int | None = None, desc: str = "",
                 unit: str = "it", enabled: bool = True, initial: int = 0, **kw: Any) -> tqdm:
    """A tqdm bar over `iterable` (or updated by hand with `total`), sparse when stderr is
    not a terminal; `enabled=False` shows nothing."""
    stream = sys.stderr
    tty = bool(getattr(stream, "isatty", lambda: False)())
    options: dict[str, Any] = {"dynamic_ncols": True} if tty else {
        "mininterval": LOG_INTERVAL_S, "maxinterval": LOG_INTERVAL_S, "ncols": 100, "ascii": True}
    return tqdm(iterable, total=total, desc=desc, unit=unit, disable=not enabled, initial=initial, file=stream,
                **options, **kw)
