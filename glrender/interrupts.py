"""SIGTERM handled like Ctrl-C: the same clean-up, exit 143 instead of 130.

Python runs a signal handler between bytecodes of the main thread, so a
signal that arrives during a plain GL call takes effect when that call
returns: the exception then unwinds through the `with` blocks and
`atomic_write`'s clean-up like a KeyboardInterrupt.

Some moderngl calls run Python code from C, though: creating a program calls
moderngl's Python helpers (``make_uniform``, ``make_attribute``) for each
member and does not check their result, so a KeyboardInterrupt raised inside
one of them crashed the process (SIGINT during shader compilation: a
segfault in about 1 of 12 trials). `interrupts_deferred()` holds SIGINT and
SIGTERM back around such calls (their handlers only note the signal) and
delivers them, to the handlers that were in place, once the call is done.
Importing numpy is another: its C code imports Python modules and turns an
interrupt there into an ImportError (exit 1 with a traceback).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from typing import NoReturn

EXIT_SIGINT, EXIT_SIGTERM = 130, 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is (a KeyboardInterrupt, so every clean-up runs)."""


def _raise_terminated(signum, frame):
    raise Terminated()


@contextlib.contextmanager
def sigterm_as_interrupt():
    """While inside, SIGTERM raises `Terminated` and SIGINT KeyboardInterrupt (main thread only;
    the old handlers come back)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)


def _exit_quietly(signum, frame):
    os._exit(EXIT_SIGTERM if signum == signal.SIGTERM else EXIT_SIGINT)


def exit_quietly_on_signals() -> None:
    """Until `sigterm_as_interrupt`: SIGINT and SIGTERM end the process at once with 130 / 143
    (the program's start-up, importing and parsing arguments: nothing to clean up yet)."""
    for signum in _DEFERRED:
        signal.signal(signum, _exit_quietly)


def exit_code(exc: KeyboardInterrupt) -> int:
    return EXIT_SIGTERM if isinstance(exc, Terminated) else EXIT_SIGINT


def exit_program(code: int) -> NoReturn:
    """End the process with `code` now that its work and clean-up are done: later signals are
    ignored, the output flushed, and the interpreter's teardown skipped. (Python turns an exit
    after a KeyboardInterrupt raised in exec'd code, as dataclasses and lazy imports run, into
    death by SIGINT whatever the code; and a signal during teardown would kill it by the default
    action.)"""
    for signum in _DEFERRED:
        signal.signal(signum, signal.SIG_IGN)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe or file: nothing more can reach it
            stream.flush()
    os._exit(code)


_DEFERRED = (signal.SIGINT, signal.SIGTERM)
_deferring = threading.local()


@contextlib.contextmanager
def interrupts_deferred():
    """While inside, SIGINT and SIGTERM are noted, not acted on; on leaving, the handlers in place
    before get them (a KeyboardInterrupt, `Terminated`, the default action). Main thread only
    (elsewhere Python runs no signal handlers); nested blocks defer to the outermost."""
    if threading.current_thread() is not threading.main_thread() or getattr(_deferring, "active", False):
        yield
        return
    pending: list[int] = []
    previous = {signum: signal.signal(signum, lambda signum, frame: pending.append(signum)) for signum in _DEFERRED}
    _deferring.active = True
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _deferring.active = False
        for signum in dict.fromkeys(pending):
            _deliver(signum, previous[signum])


def _deliver(signum: int, handler) -> None:
    """Act on a deferred signal as `handler` (now reinstalled) would have."""
    if callable(handler):
        handler(signum, None)
    elif handler == signal.SIG_DFL:
        os.kill(os.getpid(), signum)
