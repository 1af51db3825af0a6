"""The one error type of bad scenario input, and its one-line formatting."""

from __future__ import annotations

import difflib

__all__ = ["ScenarioError", "did_you_mean", "short_repr", "clean_loc", "validation_line",
           "validate_table"]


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


def validation_line(err, section: str = "", allowed=None) -> str:
    """One line for the first error of a pydantic ``ValidationError`` of table ``section``.

    ``allowed`` gives the keys suggested for an unknown key: the allowed names, or a
    callable of the error's location returning them (nested tables); None suggests
    nothing. A missing key and a bad value name the key and, for a value, what it got.
    """
    e = err.errors()[0]
    key = ".".join(([section] if section else []) + clean_loc(e["loc"]))
    if e["type"] == "extra_forbidden":
        names = allowed(e["loc"]) if callable(allowed) else allowed
        hint = "" if names is None else did_you_mean(str(e["loc"][-1]), names)
        return f"{key}: unknown key{hint}"
    if e["type"] == "missing":
        return f"{key}: missing required key"
    return f"{key}: {e['msg']}, got {short_repr(e.get('input'))}"


def validate_table(model, raw, src, section: str):
    """Table ``section`` of file ``src`` validated by the pydantic ``model``.

    Raises the one-line :class:`ScenarioError` naming the offending key if it fails.
    """
    import pydantic

    try:
        return model.model_validate(raw)
    except pydantic.ValidationError as err:
        raise ScenarioError(f"{src}: {validation_line(err, section, model.model_fields)}") \
            from None
