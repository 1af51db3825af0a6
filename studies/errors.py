"""The errors of a study's machinery that a user can act on (one line each)."""

from __future__ import annotations

__all__ = ["StudyError"]


class StudyError(RuntimeError):
    """A store or a cluster the study cannot use, said in one line.

    Attributes
    ----------
    status : int
        The command line's exit status for it: 2 for bad input (a file in ``--out``
        that is no study database, an address that is no scheduler address), 1 for a
        run that could not go on (a read-only database, a scheduler that does not
        answer).
    """

    def __init__(self, message: str, status: int = 1):
        super().__init__(message)
        self.status = status
