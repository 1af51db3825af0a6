"""Ctrl-C during CasADi calls: noticed, never mistaken for a failed solve.

CasADi's integrators, rootfinders and NLP solvers catch the KeyboardInterrupt that
Python raises on SIGINT and report it as a failure (IDAS raises a RuntimeError,
IPOPT returns ``NonIpopt_Exception_Thrown``). A caller that retries failures or writes
a failed run's diagnostics would then carry on as if nothing had been asked. Inside
:func:`interruptible` a SIGINT is also recorded, and :func:`check` (called after every
CasADi call whose failure is handled) turns the record back into a
``KeyboardInterrupt``.

Nothing is installed on import: :func:`interruptible` sets the handler for its
``with`` block only, in the main thread only, and restores the previous one.
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["interruptible", "check", "interrupted"]

_STATE = {"depth": 0, "hit": False}


def _handler(signum, frame):
    _STATE["hit"] = True
    raise KeyboardInterrupt


@contextlib.contextmanager
def interruptible():
    """Record SIGINT inside the block (nestable); the first Ctrl-C still raises."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    outer = _STATE["depth"] == 0
    previous = None
    if outer:
        previous = signal.getsignal(signal.SIGINT)
        if previous is not signal.default_int_handler:
            # SIGINT ignored (a background job) or handled by the host: leave it alone
            yield
            return
        _STATE["hit"] = False
        signal.signal(signal.SIGINT, _handler)
    _STATE["depth"] += 1
    try:
        yield
    finally:
        _STATE["depth"] -= 1
        if outer:
            signal.signal(signal.SIGINT, previous)


def interrupted() -> bool:
    """Whether a SIGINT arrived inside the current :func:`interruptible` block."""
    return _STATE["hit"]


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a SIGINT arrived (a CasADi call swallowed it)."""
    if _STATE["hit"]:
        raise KeyboardInterrupt
