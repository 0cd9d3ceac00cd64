"""Under mpirun every rank runs the whole suite: give each rank its own pytest tmp directory,
so that two ranks never create or clean the same one. Every test must destroy() the solvers it
makes: one left live keeps its defaults in PETSc's options database, and a later solver under
its prefix that asks for others is refused (solver.nonlinear.hold_default_options)."""
import os
import tempfile

import pytest


def pytest_configure(config):
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    if comm.size > 1 and not config.option.basetemp:
        config.option.basetemp = os.path.join(tempfile.gettempdir(), f"groovefoil-pytest-rank{comm.rank}")


@pytest.fixture(autouse=True)
def _solvers_destroyed():
    """Fail a test that leaves a SteadySolver or TransientSolver live (its prefix's defaults
    still held)."""
    from solver import nonlinear

    def live():
        return {prefix: held[1] for prefix, held in nonlinear._HELD_DEFAULTS.items()}
    before = live()
    yield
    after = live()
    if after != before:
        pytest.fail(f"the test left solvers live (prefix: count) {before} -> {after}: "
                    f"destroy() them")
