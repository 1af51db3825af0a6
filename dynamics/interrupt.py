"""Ctrl-C and SIGTERM during CasADi calls: noticed, never mistaken for a failed solve.

CasADi's integrators, rootfinders and NLP solvers catch the KeyboardInterrupt that
Python raises on SIGINT and report it as a failure (IDAS raises a RuntimeError,
IPOPT returns ``NonIpopt_Exception_Thrown``). A caller that retries failures or writes
a failed run's diagnostics would then carry on as if nothing had been asked. Inside
:func:`interruptible` a SIGINT is also recorded, and :func:`check` (called after every
CasADi call whose failure is handled) turns the record back into a
``KeyboardInterrupt``.

SIGTERM (what ``timeout``, a batch scheduler or ``kill`` sends) is treated the same
way, as :class:`Terminated` (a ``KeyboardInterrupt``), so that every clean-up that a
Ctrl-C runs (staging folders, worker processes) runs for it too.

Nothing is installed on import: :func:`interruptible` sets the handlers for its
``with`` block only, in the main thread only, and restores the previous ones.
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["interruptible", "check", "interrupted", "terminated", "Terminated"]

_STATE = {"depth": 0, "hit": False, "signal": None}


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
    """Record SIGINT inside the block (nestable); the first Ctrl-C still raises."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    outer = _STATE["depth"] == 0
    previous = previous_term = None
    if outer:
        previous = signal.getsignal(signal.SIGINT)
        if previous is not signal.default_int_handler:
            # SIGINT ignored (a background job) or handled by the host: leave it alone
            yield
            return
        _STATE["hit"], _STATE["signal"] = False, None
        signal.signal(signal.SIGINT, _handler)
        previous_term = signal.getsignal(signal.SIGTERM)
        if previous_term is signal.SIG_DFL:  # a host's own SIGTERM handler stays
            signal.signal(signal.SIGTERM, _handler)
    _STATE["depth"] += 1
    try:
        yield
    finally:
        _STATE["depth"] -= 1
        if outer:
            signal.signal(signal.SIGINT, previous)
            if previous_term is signal.SIG_DFL:
                signal.signal(signal.SIGTERM, previous_term)


def interrupted() -> bool:
    """Whether a SIGINT or SIGTERM arrived inside the current :func:`interruptible` block."""
    return _STATE["hit"]


def terminated() -> bool:
    """Whether the signal that arrived was SIGTERM."""
    return _STATE["signal"] == signal.SIGTERM


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a signal arrived that a CasADi call swallowed.

    ``Terminated`` (a ``KeyboardInterrupt``) for SIGTERM.
    """
    if _STATE["hit"]:
        raise _exception()
