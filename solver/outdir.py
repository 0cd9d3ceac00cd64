"""The output directory, made and tried for writing before anything is solved.

A run that cannot write its results (a read-only or missing file system, a file in the way)
stops at once with exit status 2 and the directory named, not with a traceback after the
solve. Plain Python (no dolfinx), so the post-processing CLI uses it too.
"""
from __future__ import annotations

import tempfile
from pathlib import Path


class OutputDirError(ValueError):
    """The output directory cannot be made or written (bad input: exit status 2)."""


def make_writable(path: Path, comm=None, what: str = "--out") -> None:
    """Make ``path`` (with its parents) and write and delete a file in it, on rank 0 of
    ``comm`` (serially if None); OutputDirError on every rank if that fails. ``what`` names
    the option or key that gave the directory."""
    problem = None
    if comm is None or comm.rank == 0:
        try:
            path.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=path):
                pass
        except OSError as err:
            why = {FileExistsError: "a file of that name is in the way",
                   NotADirectoryError: "a file is in the way on its path"}.get(
                type(err), err.strerror or str(err))
            problem = f"{what} = {str(path)!r}: cannot write there ({why})"
    if comm is not None:
        problem = comm.bcast(problem, root=0)
    if problem:
        raise OutputDirError(problem)
