"""``atvsteer reproduce``: see :mod:`scenarios.reproduce`."""

from .reproduce import cmd_reproduce

__all__ = ["cmd_reproduce"]
