"""Under mpirun every rank runs the whole suite: give each rank its own pytest tmp directory,
so that two ranks never create or clean the same one."""
import os
import tempfile


def pytest_configure(config):
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    if comm.size > 1 and not config.option.basetemp:
        config.option.basetemp = os.path.join(tempfile.gettempdir(), f"groovefoil-pytest-rank{comm.rank}")
