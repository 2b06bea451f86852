"""SIGTERM handled like Ctrl-C: the same clean-up, exit 143 instead of 130.

Python runs a signal handler between bytecodes of the main thread, never in
the middle of a C call, so a signal that arrives during a GL call takes effect
when that call returns: the exception then unwinds through the `with` blocks
and `atomic_write`'s clean-up like a KeyboardInterrupt.
"""

from __future__ import annotations

import contextlib
import signal
import threading

EXIT_SIGINT, EXIT_SIGTERM = 130, 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is (a KeyboardInterrupt, so every clean-up runs)."""


def _raise_terminated(signum, frame):
    raise Terminated()


@contextlib.contextmanager
def sigterm_as_interrupt():
    """While inside, SIGTERM raises `Terminated` (main thread only; the old handler comes back)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def exit_code(exc: KeyboardInterrupt) -> int:
    return EXIT_SIGTERM if isinstance(exc, Terminated) else EXIT_SIGINT
