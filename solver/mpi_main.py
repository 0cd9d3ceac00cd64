"""Entry point of the MPI scripts in runs/ (an uncaught error on one rank aborts them all), and
rank 0's work whose error every rank raises."""
from __future__ import annotations

import pickle
import sys
import traceback
from typing import Any, Callable


def run(main: Callable[[], int | None]) -> None:
    """Exit with ``main()``'s status; on an exception print it and abort COMM_WORLD (status 4),
    so the other ranks do not wait forever in a collective call."""
    try:
        sys.exit(main())
    except Exception:
        from mpi4py import MPI
        traceback.print_exc()
        MPI.COMM_WORLD.Abort(4)


def on_root(comm, fn: Callable[..., Any], *args) -> Any:
    """``fn(*args)`` on rank 0 of ``comm``, its result broadcast to every rank. An exception
    there is raised on every rank (the same one; a RuntimeError with its type and message where
    it does not pickle), so that no rank waits in a collective call for one that stopped."""
    result = error = None
    if comm.rank == 0:
        try:
            result = fn(*args)
        except Exception as err:  # noqa: BLE001 - raised again below, on every rank
            error = err
            try:
                pickle.dumps(err)
            except Exception:  # noqa: BLE001
                error = RuntimeError(f"{type(err).__name__}: {err}")
    error, result = comm.bcast((error, result), root=0)
    if error is not None:
        raise error
    return result
