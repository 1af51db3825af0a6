"""The one error type of bad scenario input, and its one-line formatting."""

from __future__ import annotations

import difflib

__all__ = ["ScenarioError", "did_you_mean", "short_repr", "clean_loc"]


class ScenarioError(ValueError):
    """Bad scenario input; ``str(err)`` is the one line shown to the user."""


def did_you_mean(key: str, allowed) -> str:
    """Suffix suggesting the closest allowed key, or listing them all."""
    allowed = sorted(allowed)
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    if close:
        return f" (did you mean '{close[0]}'?)"
    return f" (allowed: {', '.join(allowed)})"


def short_repr(value, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (a long list stays one short line)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 4] + " ..."


def clean_loc(loc) -> list[str]:
    """A pydantic error location as key names.

    Type tags of unions (``literal[...]``, ``dict[...]``, ``function-...``) are left out.
    """
    out = []
    for part in loc:
        text = str(part)
        if "[" in text or text.startswith(("function-", "constrained-")):
            continue
        out.append(text)
    return out
