"""SIGTERM handled like Ctrl-C: a batch system's stop ends a render cleanly (workers stopped,
folder resumable, one line), with its own exit code (143 = 128 + SIGTERM) in the CLI."""

from __future__ import annotations

import contextlib
import signal
import threading


class Terminated(KeyboardInterrupt):
    """SIGTERM during a render, handled like Ctrl-C (the workers are stopped, the folder
    stays resumable); a KeyboardInterrupt, so that callers treating Ctrl-C handle it too."""


@contextlib.contextmanager
def sigterm_as_interrupt():
    """Within the block, SIGTERM raises Terminated in the main thread (a second one ends
    the process at once: the workers still end with it, see synth.render.parallel)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_sigterm(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)
