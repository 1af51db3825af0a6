"""The one error type of bad scenario input, and its one-line formatting."""

from __future__ import annotations

import difflib

__all__ = ["ScenarioError", "did_you_mean"]


class ScenarioError(ValueError):
    """Bad scenario input; ``str(err)`` is the one line shown to the user."""


def did_you_mean(key: str, allowed) -> str:
    """Suffix suggesting the closest allowed key, or listing them all."""
    allowed = sorted(allowed)
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    if close:
        return f" (did you mean '{close[0]}'?)"
    return f" (allowed: {', '.join(allowed)})"
