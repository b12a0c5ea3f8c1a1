"""The package's own exceptions.

Everything a user can get wrong (a file, a key, a cell) raises one of these with a
message that names the file, the place and what was expected. The CLI turns them into
one line on stderr and exit code 2; nothing below the CLI exits the process.
"""

from __future__ import annotations


class MCAError(Exception):
    """Base of every error the package raises on purpose."""


class InputError(MCAError, ValueError):
    """Bad input: a drive log, a config file, a map or a command-line value.

    ``str(err)`` is the one line shown to the user: ``file: place: problem (expected ...)``.
    """

    def __init__(self, source: str | None, place: str | None, problem: str):
        self.source = source
        self.place = place
        self.problem = problem
        parts = [p for p in (source, place, problem) if p]
        super().__init__(": ".join(parts))


class MCAWarning(UserWarning):
    """Something worth one line on stderr that does not stop the run (the CLI prints
    ``mca: warning: …``): a map derived for another simulator, a platform that can give only
    a token cue."""


class SolveError(MCAError):
    """The optimal cueing could not solve a window of a drive (names the drive and window)."""
