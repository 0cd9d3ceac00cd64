"""Progress lines: every Newton solve logs its label, reason, iterations and time to the
"groovefoil" logger, and run_full_width.progress shows them on rank 0's stdout only, for the
length of a run (serially and under mpirun -n 2)."""
import importlib.util
import logging
import sys
from pathlib import Path

from coarse import COARSE
from mpi4py import MPI

from solver.mesh import build_domain, geometry_params
from solver.nonlinear import SteadySolver
from solver.problem import TapeProblem
from solver.scene import load_scene

RUNS = Path(__file__).resolve().parents[1] / "runs"
SCENE = RUNS / "ch4_single_land_50_450.toml"


def _run_full_width():
    sys.path.insert(0, str(RUNS))
    spec = importlib.util.spec_from_file_location("run_full_width", RUNS / "run_full_width.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_solve_logs_its_label_reason_and_iterations(caplog):
    scene = load_scene(SCENE, ["operation.tape_speed=0", "roller.land_width=300 um",
                               "roller.groove_width=500 um", *COARSE])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    solver = SteadySolver(problem, prefix="progresstest_")
    try:
        with caplog.at_level(logging.INFO, logger="groovefoil"):
            info = solver.solve("the test's solve")
    finally:
        solver.destroy()
    lines = [r.getMessage() for r in caplog.records if r.name == "groovefoil"]
    assert lines == [f"the test's solve: {info.reason_name} after {info.newton_iterations} "
                     f"Newton iterations, {info.wall_time_s:.2f} s"]


def test_progress_shows_on_rank_0_only_and_is_undone_after(capsys):
    rfw, comm = _run_full_width(), MPI.COMM_WORLD
    logger = logging.getLogger("groovefoil")
    before = logger.level, logger.propagate, list(logger.handlers)
    for quiet in (False, True):
        with rfw.progress(comm, quiet):
            logger.info("a progress line")
        shown = capsys.readouterr().out
        assert shown == ("a progress line\n" if comm.rank == 0 and not quiet else "")
        assert (logger.level, logger.propagate, list(logger.handlers)) == before
