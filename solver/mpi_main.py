"""Entry point of the MPI scripts in runs/: an uncaught error on one rank aborts them all."""
from __future__ import annotations

import sys
import traceback
from typing import Callable


def run(main: Callable[[], int | None]) -> None:
    """Exit with ``main()``'s status; on an exception print it and abort COMM_WORLD (status 4),
    so the other ranks do not wait forever in a collective call."""
    try:
        sys.exit(main())
    except Exception:
        from mpi4py import MPI
        traceback.print_exc()
        MPI.COMM_WORLD.Abort(4)
