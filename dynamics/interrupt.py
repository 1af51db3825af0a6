"""Ctrl-C and SIGTERM during CasADi calls: noticed, never mistaken for a failed solve.

CasADi's integrators, rootfinders and NLP solvers catch the KeyboardInterrupt that
Python raises on SIGINT and report it as a failure (IDAS raises a RuntimeError,
IPOPT returns ``NonIpopt_Exception_Thrown``). A caller that retries failures or writes
a failed run's diagnostics would then carry on as if nothing had been asked; a call can
also run the handler and return normally. Inside :func:`interruptible` a SIGINT is also
recorded, and :func:`check` (called after every CasADi call whose failure is handled,
and after every call of a long integration loop) turns the record back into a
``KeyboardInterrupt``.

SIGTERM (what ``timeout``, a batch scheduler or ``kill`` sends) is treated the same
way, as :class:`Terminated` (a ``KeyboardInterrupt``), so that every clean-up that a
Ctrl-C runs (staging folders, worker processes) runs for it too.

Nothing is installed on import: :func:`interruptible` sets the handlers for its
``with`` block only, in the main thread only, and restores the previous ones.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import tempfile
import threading
from typing import Any

__all__ = ["interruptible", "check", "interrupted", "terminated", "Terminated",
           "c_stderr_held"]

_STATE: dict[str, Any] = {"depth": 0, "hit": False, "signal": None}


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: stop as for a Ctrl-C (exit status 143 at the command line)."""


def _exception():
    return Terminated() if _STATE["signal"] == signal.SIGTERM else KeyboardInterrupt()


def _handler(signum, frame):
    _STATE["hit"] = True
    if _STATE["signal"] is None:
        _STATE["signal"] = signum
    raise _exception()


@contextlib.contextmanager
def interruptible():
    """Record SIGINT and SIGTERM inside the block (nestable); the first one still raises.

    A signal whose handler is not Python's default (SIGINT ignored in a background job,
    or either handled by a host) is left alone; the other one is still handled, so that
    a background job ended by SIGTERM cleans up too.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    outer = _STATE["depth"] == 0
    installed = {}
    if outer:
        wanted = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}
        for sig, default in wanted.items():
            previous = signal.getsignal(sig)
            if previous is default:
                installed[sig] = previous
        if not installed:
            yield
            return
        _STATE["hit"], _STATE["signal"] = False, None
        for sig in installed:
            signal.signal(sig, _handler)
    _STATE["depth"] += 1
    try:
        yield
    finally:
        _STATE["depth"] -= 1
        for sig, previous in installed.items():
            signal.signal(sig, previous)


def interrupted() -> bool:
    """Whether a SIGINT or SIGTERM arrived inside the current :func:`interruptible` block."""
    return bool(_STATE["hit"])


def terminated() -> bool:
    """Whether the signal that arrived was SIGTERM."""
    return _STATE["signal"] == signal.SIGTERM


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a signal arrived that a CasADi call swallowed.

    ``Terminated`` (a ``KeyboardInterrupt``) for SIGTERM.
    """
    if _STATE["hit"]:
        raise _exception()


_HELD: dict[str, Any] = {"file": None}


@contextlib.contextmanager
def c_stderr_held(keep_on_error: bool = True, drop: bool = False):
    """Hold what C code writes to stderr (file descriptor 2) during the block.

    When the block ends the held text is written out as it came, unless a signal
    arrived meanwhile (:func:`interrupted`): then it is dropped, so that an interrupt
    ends with the command's one line and not with what SUNDIALS printed about the
    evaluation that the signal broke. With ``keep_on_error=False`` it is dropped too
    when the block raises: for a call whose failure the caller handles and reports
    (CasADi prints a failed Radau step's inputs, which say nothing to a user); with
    ``drop`` always (a caller that classifies the failed runs it makes itself). Main
    thread only (the descriptor is the process's); elsewhere, and where stderr has no
    descriptor, it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (AttributeError, OSError, ValueError):
        yield
        return
    held = _HELD["file"]
    if held is None:
        held = _HELD["file"] = tempfile.TemporaryFile()
    held.seek(0)
    held.truncate()
    os.dup2(held.fileno(), 2)
    failed = False
    try:
        yield
    except BaseException:
        failed = True
        raise
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        if not _STATE["hit"] and not drop and not (failed and not keep_on_error):
            held.seek(0)
            text = held.read()
            if text:
                os.write(2, text)
