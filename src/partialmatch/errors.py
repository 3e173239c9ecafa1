"""The project's exception types.

Every problem with user input is raised as a :class:`PartialMatchError` subclass
whose message names the file (when there is one) and the problem, in one line.
The CLI turns these into ``error: ...`` and exit code 2.
"""

from __future__ import annotations

import os


class PartialMatchError(Exception):
    """Base class of all errors this library raises on purpose."""

    def __init__(self, problem: str, path: str | os.PathLike | None = None):
        self.problem = problem
        self.path = None if path is None else os.fspath(path)
        super().__init__(f"{self.path}: {problem}" if self.path else problem)


class MeshError(PartialMatchError):
    """A mesh file or array that cannot be used (unreadable, empty, NaN, bad indices, ...)."""


class CorrespondenceError(PartialMatchError):
    """A correspondence file that cannot be used or does not fit its meshes."""


class CheckpointError(PartialMatchError):
    """A model checkpoint that is missing, unreadable or incompatible."""


class DatasetError(PartialMatchError):
    """A data folder that does not have the expected layout."""


def run_script(main) -> None:
    """Exit with ``main()``'s code, turning this project's errors into one line
    ``error: ...`` on stderr and exit code 2, as the CLI does (for the scripts in
    ``benchmarks/``)."""
    import sys

    try:
        code = main()
    except PartialMatchError as e:
        print(f"error: {e}", file=sys.stderr)
        code = 2
    sys.exit(code)
