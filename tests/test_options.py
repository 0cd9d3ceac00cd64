"""The solvers' defaults in PETSc's options database: put there under the solver's prefix while
it lives, taken out with the last solver under that prefix, the user's own options kept."""
from pathlib import Path

import pytest

from coarse import COARSE
from mpi4py import MPI
from petsc4py import PETSc

from solver.mesh import build_domain, geometry_params
from solver.nonlinear import NEWTON_DEFAULTS, SteadySolver
from solver.problem import TapeProblem
from solver.scene import load_scene

SCENE = Path(__file__).resolve().parents[1] / "runs" / "ch4_single_land_50_450.toml"
SMALL = ["roller.land_width=300 um", "roller.groove_width=500 um", *COARSE]


def _problem():
    scene = load_scene(SCENE, SMALL)
    return TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)


def test_defaults_go_with_the_last_solver_and_the_users_options_stay():
    prefix, opts = "optionstest_", PETSc.Options()
    opts[prefix + "snes_max_it"] = 7  # the user's
    problem = _problem()
    try:
        first = SteadySolver(problem, rtol=1e-7, prefix=prefix)
        second = SteadySolver(problem, rtol=1e-7, prefix=prefix)
        assert opts.getReal(prefix + "snes_rtol") == 1e-7
        assert first.snes.getTolerances()[3] == 7
        first.destroy()
        assert opts.hasName(prefix + "reduced_pc_type")  # the second still lives
        second.destroy()
        assert not any(opts.hasName(prefix + key) for key in NEWTON_DEFAULTS if key != "snes_max_it")
        assert not opts.hasName(prefix + "snes_rtol")
        assert opts.getInt(prefix + "snes_max_it") == 7
        third = SteadySolver(problem, rtol=1e-5, prefix=prefix)  # its own rtol, not the last one's
        assert third.snes.getTolerances()[0] == 1e-5
        third.destroy()
        third.destroy()  # twice is harmless
    finally:
        opts.delValue(prefix + "snes_max_it")


@pytest.mark.parametrize("second", [dict(rtol=1e-5), dict(rtol=1e-7, symmetric=True),
                                    dict(rtol=1e-7, max_it=20)],
                         ids=["other rtol", "other kind", "other max_it"])
def test_a_live_solver_under_the_same_prefix_with_other_defaults_is_refused(second):
    """Two live solvers under one prefix share the options database's one value a name: one that
    asks for other defaults than the live one put is refused with the option named, and the
    live one's defaults stay as they were."""
    prefix, opts = "optionsclash_", PETSc.Options()
    problem = _problem()
    first = SteadySolver(problem, rtol=1e-7, prefix=prefix)
    try:
        with pytest.raises(ValueError, match=rf"-{prefix}(snes_rtol|reduced_pc_type|snes_max_it)"):
            SteadySolver(problem, prefix=prefix, **second)
        assert opts.getReal(prefix + "snes_rtol") == 1e-7
        assert opts.getString(prefix + "reduced_pc_type") == "lu"
    finally:
        first.destroy()
    assert not opts.hasName(prefix + "snes_rtol")  # the refused one held nothing


def test_transient_solvers_hold_their_step_bounds_the_same_way():
    """TransientSolver puts its TS defaults (the scene's step bounds among them) through the
    same rule: a second live one under the prefix with another dt_max is refused, and once the
    first is destroyed, a new one reads its own dt_max, not the first one's (before, a second
    transient run in one process read the first run's bounds: solve_transient never destroyed
    its solver)."""
    import dataclasses

    from solver.transient import TransientSolver
    prefix, opts = "optionstransient_", PETSc.Options()
    problem = _problem()
    settings = problem.scene.transient
    other = dataclasses.replace(settings, dt_max=settings.dt_max / 2)
    first = TransientSolver(problem, settings, prefix=prefix)
    try:
        with pytest.raises(ValueError, match=rf"-{prefix}ts_adapt_dt_max"):
            TransientSolver(problem, other, prefix=prefix)
        assert opts.getReal(prefix + "ts_adapt_dt_max") == settings.dt_max
    finally:
        first.destroy()
    assert not opts.hasName(prefix + "ts_adapt_dt_max")
    second = TransientSolver(problem, other, prefix=prefix)
    try:
        assert opts.getReal(prefix + "ts_adapt_dt_max") == other.dt_max  # what its TS read
    finally:
        second.destroy()
    assert not opts.hasName(prefix + "ts_type")


@pytest.mark.parametrize("option, value, words", [
    ("steady_ksp_type", "gmress", ["-steady_", "-steady_ksp_type gmress", "unknown type", "gmress"]),
    ("dry_snes_rtol", "1e-8x", ["-dry_", "not a number", "1e-8x"]),
    ("steady_reduced_pc_type", "lux", ["-steady_reduced_pc_type lux", "unknown type"]),
    ("transient_ts_type", "alpha3", ["-transient_", "unknown type", "alpha3"]),
    ("transient_path_rtol", "small", ["-transient_path_rtol small", "not a number"]),
])
def test_bad_petsc_options_are_refused_before_any_solve(option, value, words):
    """solver.petsc_check: an unknown type or a malformed number under a solver's prefix is a
    ValueError naming the prefix, the option and PETSc's words, on every rank alike; the
    options that PETSc knows pass, and nothing is left held."""
    from solver.petsc_check import check_solver_options
    opts = PETSc.Options()
    opts["steady_snes_monitor"] = ""  # a good one beside it
    try:
        check_solver_options(MPI.COMM_WORLD)
        opts[option] = value
        with pytest.raises(ValueError) as err:
            check_solver_options(MPI.COMM_WORLD)
        for word in words:
            assert word in str(err.value)
    finally:
        opts.delValue(option)
        opts.delValue("steady_snes_monitor")
    check_solver_options(MPI.COMM_WORLD)


@pytest.mark.parametrize("args, words", [
    (["-snes_monitor"], ["-snes_monitor has no prefix", "-steady_snes_monitor for the steady solve",
                         "-dry_ for the dry contact at rest"]),
    (["-ts_max_steps", "5"], ["-ts_max_steps has no prefix", "-transient_ts_max_steps"]),
    (["-mat_mumps_icntl_4", "2"], ["-steady_reduced_mat_mumps_icntl_4 for the steady solve",
                                   "-rigid_ for the rigid model's VI"]),
    (["-stedy_snes_monitor"], ["under -stedy_;", "(-steady_snes_monitor?)"]),
    (["-transiet_reduced_ksp_type", "gmres"], ["under -transiet_reduced_;",
                                               "(-transient_reduced_ksp_type?)"]),
    (["-steady_reduced_mat_mumps_icntl_4", "x"], ["-steady_reduced_mat_mumps_icntl_4 x: not an integer"]),
    (["-steady_reduced_mat_mumps_icntl_7", "2.5"], ["-steady_reduced_mat_mumps_icntl_7 2.5: not an integer"]),
    (["-dry_reduced_mat_mumps_cntl_1", "small"], ["-dry_reduced_mat_mumps_cntl_1 small: not a number"]),
    (["-steady_reduced_mat_mumps_icntl_7", "99"], ["MUMPS options under -steady_reduced_",
                                                   "-steady_reduced_mat_mumps_icntl_7 99",
                                                   "out of range", "Valid values are"]),
])
def test_options_that_reach_no_solver_are_refused(args, words):
    """An option of a solver object with no prefix, or under one no solver has, reaches nothing:
    refused with where it could go; a MUMPS control whose value is not a number (read only at the
    first factorisation, an MPI abort there) is refused before any solve."""
    from solver.petsc_check import check_solver_options
    opts, good = PETSc.Options(), ["-steady_reduced_mat_mumps_icntl_14", "30", "-options_left",
                                   "-steady_reduced_sub_pc_type", "ilu", "-log_view"]
    opts.insertString(" ".join(good[:-1]))
    try:
        check_solver_options(MPI.COMM_WORLD, good)
        opts.insertString(" ".join(args))
        with pytest.raises(ValueError) as err:
            check_solver_options(MPI.COMM_WORLD, args + good)
        for word in words:
            assert word in str(err.value)
    finally:
        for name in (w[1:] for w in args + good if w.startswith("-")):
            opts.delValue(name)


def test_unread_options_are_the_misspelt_ones_under_a_solvers_prefix():
    """After the solvers have read their options, the command line's names under a solver's
    prefix that none read are listed, on every rank alike; PETSc's own options are not."""
    from solver.petsc_check import unread_options
    args = ["-unreadtest_snes_monitr", "-unreadtest_snes_max_it", "5", "-options_left"]
    opts = PETSc.Options()
    opts.insertString(" ".join(args))
    snes = PETSc.SNES().create(MPI.COMM_WORLD)
    try:
        snes.setOptionsPrefix("unreadtest_")
        assert unread_options(args, MPI.COMM_WORLD, prefixes=("unreadtest_",)) == [
            "unreadtest_snes_monitr", "unreadtest_snes_max_it"]
        snes.setFromOptions()
        assert snes.getTolerances()[3] == 5
        assert unread_options(args, MPI.COMM_WORLD, prefixes=("unreadtest_",)) == [
            "unreadtest_snes_monitr"]
    finally:
        snes.destroy()
        for name in ("unreadtest_snes_monitr", "unreadtest_snes_max_it", "options_left"):
            opts.delValue(name)


def test_unmade_options_are_those_under_a_prefix_no_rank_made_a_solver_for(monkeypatch):
    """Options under a prefix that no rank made a solver for are listed by prefix, on every rank
    alike; a prefix one rank made a solver for is not (the sweeps' groups make different ones)."""
    from solver import nonlinear
    from solver.petsc_check import unmade_options
    comm = MPI.COMM_WORLD
    for prefix in ("steady_", "dry_", "rigid_", "transient_"):
        monkeypatch.setitem(nonlinear.MADE, prefix, 0)
    monkeypatch.setitem(nonlinear.MADE, "dry_", 1)
    if comm.rank == comm.size - 1:
        monkeypatch.setitem(nonlinear.MADE, "rigid_", 1)  # on one rank only
    args = ["-rigid_snes_monitor", "-steady_ksp_view", "-transient_ts_max_steps", "3",
            "-steady_snes_monitor", "-dry_snes_monitor", "-options_left"]
    assert unmade_options(args, comm) == {
        "steady_": ["steady_ksp_view", "steady_snes_monitor"],
        "transient_": ["transient_ts_max_steps"]}


def test_a_made_solver_is_counted_under_its_prefix(monkeypatch):
    """A solver constructed under a prefix counts as made there; one whose constructor fails
    does not."""
    from solver import nonlinear
    monkeypatch.setitem(nonlinear.MADE, "madetest_", 0)
    with nonlinear.holding_default_options("madetest_", {"snes_max_it": 3}):
        pass
    assert nonlinear.MADE["madetest_"] == 1
    with pytest.raises(RuntimeError):
        with nonlinear.holding_default_options("madetest_", {"snes_max_it": 3}):
            raise RuntimeError("the constructor fails")
    assert nonlinear.MADE["madetest_"] == 1
    nonlinear.release_default_options("madetest_")


@pytest.mark.parametrize("kind", ["steady", "transient"])
def test_a_solver_whose_constructor_fails_holds_nothing(kind, monkeypatch):
    """A constructor that raises after taking its prefix's defaults (here: the Jacobian's matrix
    cannot be made) gives them back: nothing held, nothing left in the database, and a solver
    under the prefix with other defaults is not refused afterwards."""
    import dataclasses

    from solver import nonlinear, transient
    prefix, opts = f"optionsfail_{kind}_", PETSc.Options()
    problem = _problem()
    steps = problem.scene.transient

    def make(rtol, dt_max):
        if kind == "steady":
            return SteadySolver(problem, rtol=rtol, prefix=prefix)
        return transient.TransientSolver(problem, dataclasses.replace(steps, dt_max=dt_max),
                                         prefix=prefix)

    def broken(problem):
        raise RuntimeError("no matrix today")
    monkeypatch.setattr(nonlinear if kind == "steady" else transient, "jacobian_matrix", broken)
    with pytest.raises(RuntimeError, match="no matrix today"):
        make(1e-7, steps.dt_max)
    assert prefix not in nonlinear._HELD_DEFAULTS
    assert not any(key.startswith(prefix) for key in opts.getAll())
    monkeypatch.undo()
    other = make(1e-5, steps.dt_max / 3)
    try:
        if kind == "steady":
            assert other.snes.getTolerances()[0] == 1e-5
        else:
            assert opts.getReal(prefix + "ts_adapt_dt_max") == steps.dt_max / 3
    finally:
        other.destroy()
