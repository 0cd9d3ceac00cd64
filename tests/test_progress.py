"""Progress lines: every Newton solve logs its label, reason, iterations and time to the
"groovefoil" logger, and run_full_width.progress shows them on rank 0's stdout only, for the
length of a run (serially and under mpirun -n 2)."""
import importlib.util
import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest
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


BUILD = """
from mpi4py import MPI
import ufl
from dolfinx import fem, mesh
from solver import compat  # what every solver module imports
m = mesh.create_unit_square(MPI.COMM_SELF, 2, 2)
V = compat.functionspace(m, "Lagrange", 3)
u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
fem.form(ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx)
print("built")
"""


@pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="starts its own Python process")
def test_building_a_new_form_prints_nothing(tmp_path):
    """A form built for the first time (an empty cache, as on a fresh machine) prints none of
    the C build's progress: on Debian 12 a first run printed 68 'INFO:root:...gcc ...' lines."""
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path), PYTHONPATH=str(RUNS.parent))
    proc = subprocess.run([sys.executable, "-c", BUILD], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip() == "built"
    assert "INFO" not in proc.stderr and "build_ext" not in proc.stderr and "gcc" not in proc.stderr
    assert list(tmp_path.rglob("libffcx_forms_*.so"))  # it was built, not found in a cache


@pytest.mark.parametrize("name, level, path, shown", [
    ("root", logging.INFO, "/x/setuptools/_distutils/spawn.py", False),
    ("root", logging.DEBUG, "/usr/lib/python3.11/distutils/dist.py", False),
    ("root", logging.WARNING, "/x/setuptools/_distutils/spawn.py", True),
    ("root", logging.INFO, "/home/user/my_script.py", True),
    ("groovefoil", logging.INFO, "/x/setuptools/_distutils/spawn.py", True)])
def test_the_build_filter_drops_distutils_progress_only(name, level, path, shown):
    from solver.compat import QuietBuild
    record = logging.LogRecord(name, level, path, 1, "msg", None, None)
    assert QuietBuild().filter(record) is shown
    assert any(isinstance(f, QuietBuild) for f in logging.getLogger().filters)
