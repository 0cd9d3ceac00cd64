"""Stress cases of the operating envelope (runs/benchmarks/stress_test.py) on small meshes:
every case is a valid scene, and the envelope's hardest corners converge to sensible figures;
and the continuation's and the solver's own rules they rely on (the stall and plateau tests, the
path's scale, the compliance and film-floor paths, their give-up messages, capped targets)."""
import math
import sys
from pathlib import Path

import pytest
from coarse import COARSE
from mpi4py import MPI
from petsc4py import PETSc

from solver.mesh import geometry_params
from solver.pipeline import solve_steady, summary
from solver.scene import load_scene

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "runs" / "benchmarks"))
import stress_test  # noqa: E402

ALL_CASES = stress_test.sweep_cases() + stress_test.corner_cases() + stress_test.full_width_cases()


@pytest.mark.parametrize("case", ALL_CASES, ids=lambda c: c.name)
def test_every_stress_case_is_a_valid_scene(case):
    """The envelope's values pass the scene and geometry validation (no case fails on input)."""
    scene = load_scene(case.scene, case.all_overrides())
    geometry_params(scene)


@pytest.mark.parametrize("n, seed", [(12, 1), (40, 2)])
def test_random_cases_cover_the_envelope_and_are_valid_scenes(n, seed):
    """--random: one value in each of n strata of every parameter's range (a Latin hypercube),
    so both ends are sampled; both slip models equally often; reproducible from the seed; every
    case a valid scene, within the envelope after rounding."""
    import numpy as np
    values, slips = stress_test.envelope_sample(n, seed)
    for key, (lo, hi, log) in stress_test.ENVELOPE.items():
        t = np.log(values[key] / lo) / np.log(hi / lo) if log else (values[key] - lo) / (hi - lo)
        assert sorted(np.floor(n * t).astype(int)) == list(range(n)), key
    assert sorted(slips) == sorted(np.resize(stress_test.SLIPS, n))
    cases = stress_test.random_cases(n, seed)
    assert [c.overrides for c in cases] == [c.overrides for c in stress_test.random_cases(n, seed)]
    assert len({c.name for c in cases}) == n
    for case in cases:
        scene = load_scene(case.scene, case.all_overrides())
        geometry_params(scene)
        assert 0 <= scene.operation.tape_speed <= 10 and 0.1 <= scene.operation.tension <= 1
        assert 2.95e-6 <= scene.tape.thickness <= 12e-6 and 1e2 <= scene.contact.compliance <= 1e7
        assert 5e-6 <= scene.numerics.h_land_edge <= 60e-6
        assert 1 / 12.5 <= scene.roller.land_width / scene.roller.groove_width <= 12.5


def test_only_picks_a_random_case_by_its_number_and_set_comes_last():
    """--only "random 2:#3" picks that case of --random's sample; --set is added to every case,
    after its own overrides (so it wins)."""
    args, _ = stress_test.parse_args(["--random", "5", "--seed", "2", "--only", "random 2:#3",
                                      "--set", "numerics.h_wrap_exit=25 um"])
    (case,) = stress_test.select(args)
    assert case.name == stress_test.random_cases(5, 2)[3].name
    assert case.overrides == stress_test.random_cases(5, 2)[3].overrides + ("numerics.h_wrap_exit=25 um",)
    args, _ = stress_test.parse_args(["--quick", "--set", "air.slip=none"])
    assert all(c.overrides[-1] == "air.slip=none" for c in stress_test.select(args))
    with pytest.raises(SystemExit, match="names no case"):
        stress_test.select(stress_test.parse_args(["--random", "5", "--only", "random 1:#9"])[0])


@pytest.mark.parametrize("argv, message", [(["--random", "-1"], "--random -1: the number of cases must be >= 0"),
                                           (["--random", "4", "--quick"], "--quick with --random 4")])
def test_contradictory_or_negative_sample_arguments_are_refused_with_exit_2(capsys, argv, message):
    with pytest.raises(SystemExit) as err:
        stress_test.parse_args(argv)
    assert err.value.code == 2 and message in capsys.readouterr().err


def test_a_malformed_set_is_refused_before_any_case(capsys):
    """A bare 12.5 is 12.5 m: refused with the key named (on rank 0, which prints), exit 2."""
    assert stress_test.main(["--quick", "--set", "numerics.h_wrap_exit=12.5"]) == 2
    if MPI.COMM_WORLD.rank == 0:
        assert "numerics.h_wrap_exit" in capsys.readouterr().err


def test_case_names_are_unique():
    names = [c.name for c in ALL_CASES]
    assert len(names) == len(set(names))


def _solve(overrides):
    scene = load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *COARSE, *overrides])
    return scene, summary(solve_steady(scene, MPI.COMM_WORLD))


@pytest.mark.slow
@pytest.mark.parametrize("overrides", [
    ("operation.tape_speed=10 m/s", "operation.tension=0.1 N"),
    ("operation.tape_speed=10 m/s", "tape.thickness=3 um"),
    ("roller.land_width=600 um", "roller.groove_width=50 um", "operation.tension=1 N",
     "numerics.h_land_edge=20 um"),  # at most half the 50 um groove
], ids=["10 m/s, 0.1 N", "10 m/s, 3 um", "(600, 50) um, 1 N"])
def test_envelope_corner_converges(overrides):
    """Envelope corners on the single-land cell: converged, forces balance, the tape flies
    (0.3-10 um: a foil bearing at these speeds and tensions) and the traction ratio is in [0, 1]."""
    scene, figures = _solve(overrides)
    assert figures["converged"]
    assert figures["force_balance_residual"] < 1e-6
    assert 0.0 <= figures["traction_ratio"] <= 1.0
    assert 0.3e-6 < figures["flying_height_m"] < 10e-6


@pytest.mark.slow
def test_once_converged_below_vacuum_now_reaches_the_physical_state():
    """Regression: the base cell at 2 m/s on the default mesh "converged" (recorded as such,
    traction 0.2422) to a state with p = -5e5 Pa at the land edge of the wrap exit (3.0 cells of
    h_wrap_line per exit length); that state was then refused with the vacuum message
    (test_air covers the refusal). Since the continuation stops stalled steps early and no
    longer retries a capped target, the same mesh reaches the physical state on both releases
    (p_min 91 kPa, traction 0.24169), the one the exit line at 12 um gives (0.24173)."""
    speed = ["operation.tape_speed=2 m/s"]
    coarse = summary(solve_steady(load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *speed]),
                                  MPI.COMM_WORLD))
    fine = load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *speed, "numerics.h_wrap_exit=12 um"])
    figures = summary(solve_steady(fine, MPI.COMM_WORLD))
    for f in (coarse, figures):
        assert f["converged"] and f["air_pressure_min_Pa"] > 0.5 * 101.3e3
    assert figures["mesh"]["wrap_exit_cells"] > 10
    assert figures["traction_ratio"] == pytest.approx(0.2417, rel=2e-3)
    assert coarse["traction_ratio"] == pytest.approx(figures["traction_ratio"], rel=1e-3)


@pytest.mark.slow
def test_soft_asperities_converge_through_the_compliance_continuation(monkeypatch):
    """Regression: P0 = 100 Pa (the tables' value) at 6 m/s ran over an hour in the speed
    continuation without an end, and 1e3 Pa failed at 0.2 of the speed. The speed path now runs
    at solver.continuation.STIFF_COMPLIANCE and P0 comes down at full speed. At 1e4 Pa, where
    the plain speed path also converges, both paths reach the same state (to the solver
    tolerance), and P0 is the scene's again afterwards."""
    from solver import continuation
    soft = ["contact.compliance=100 Pa"]
    scene, figures = _solve(soft)
    assert figures["converged"] and figures["solver"]["continuation_steps"] >= 3
    assert figures["force_balance_residual"] < 1e-6 and figures["air_pressure_min_Pa"] > 0
    assert 0.3e-6 < figures["flying_height_m"] < 10e-6
    assert 0.0 < figures["traction_ratio"] < 1e-3  # soft asperities carry little at speed
    _, via_compliance = _solve(["contact.compliance=1e4 Pa"])
    monkeypatch.setattr(continuation, "STIFF_COMPLIANCE", 1e4)  # the plain speed path
    _, direct = _solve(["contact.compliance=1e4 Pa"])
    for key in ("traction_ratio", "flying_height_m", "min_land_clearance_m"):
        assert via_compliance[key] == pytest.approx(direct[key], rel=1e-5, abs=1e-12), key


# runs/recorded/stress_test_random.txt, seed 1, case 7: every parameter off the base at once
RANDOM_SOFT = ("roller.land_width=120 um", "roller.groove_width=530 um", "operation.tape_speed=3.9 m/s",
               "operation.tension=0.2 N", "tape.thickness=7.9 um", "numerics.h_land_edge=11 um",
               "contact.compliance=590 Pa", "air.slip=ambient")


@pytest.mark.slow
def test_compliance_path_stopped_by_a_coarse_wrap_exit_says_so_and_an_exit_refinement_converges():
    """Regression: with this scene file's 50 um wrap exit the compliance path stops at 13.7 kPa
    of 590 Pa, and the message named only a stiffer compliance; it now names a finer wrap exit
    too. By default (numerics.exit_refinements = 1) the solve goes again from rest with 25 um
    exit cells and converges, to the state of a scene that asks for 25 um itself."""
    from solver.nonlinear import OutOfReach
    scene = load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *RANDOM_SOFT, "numerics.exit_refinements=0",
                                                "numerics.path_floor_retries=0"])
    with pytest.raises(OutOfReach, match=r"(?s)stopped at P0 = .*finer wrap exit \(numerics.h_wrap_exit: "
                                          r"this mesh's exit cells are 50 um.*larger air.film_floor "
                                          r"\(now 10 nm\)") as err:
        solve_steady(scene, MPI.COMM_WORLD)
    assert err.value.finer_exit and "tries before" not in str(err.value)
    refined = summary(solve_steady(load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *RANDOM_SOFT]),
                                   MPI.COMM_WORLD))
    assert refined["converged"] and refined["solver"]["exit_refinements"] == 1
    assert refined["solver"]["failed_tries"] == 1 and refined["solver"]["path_floor_retries"] == 0
    assert refined["scene"]["numerics"]["h_wrap_exit"] == pytest.approx(25e-6, rel=1e-12)
    assert refined["mesh"]["h_wrap_exit_m"] == pytest.approx(25e-6, rel=1e-12)
    assert refined["force_balance_residual"] < 1e-6
    assert 0.0 < refined["traction_ratio"] < 1e-2 and 0.1e-6 < refined["flying_height_m"] < 1e-6
    scene = load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *RANDOM_SOFT, "numerics.h_wrap_exit=25 um"])
    asked = summary(solve_steady(scene, MPI.COMM_WORLD))
    assert asked["solver"]["exit_refinements"] == 0
    # the same state to solver tolerance; not always the same Newton count (38 and 39 on 2 ranks on
    # Debian 13: the halved 50 um and the scene's "25 um" differ in the last bit)
    for key in ("traction_ratio", "flying_height_m", "min_land_clearance_m", "air_overpressure_max_over_bwp"):
        assert refined[key] == pytest.approx(asked[key], rel=1e-7, abs=1e-15), key


@pytest.mark.slow
def test_compliance_path_stopped_by_the_floored_film_converges_with_a_larger_floor():
    """The envelope sample's seed 5, case 10: a 55 um land at 1 m/s stops at 45.5 kPa of 35 kPa
    at the 10 nm film floor (a finer exit does not help); at 40 nm, the message's third remedy,
    it converges."""
    land = ("roller.land_width=55 um", "roller.groove_width=665 um", "operation.tape_speed=1 m/s",
            "operation.tension=0.56 N", "tape.thickness=5.6 um", "numerics.h_land_edge=7.9 um",
            "contact.compliance=35000 Pa", "air.slip=ambient")
    scene = load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *land, "air.film_floor=40 nm"])
    figures = summary(solve_steady(scene, MPI.COMM_WORLD))
    assert figures["converged"] and figures["force_balance_residual"] < 1e-6
    assert 0.3 < figures["traction_ratio"] < 0.6


# runs/recorded/stress_test_random.txt, seed 8, case 11: a 3 um tape at 7.1 m/s on soft asperities
RANDOM_THIN_SOFT = ("roller.land_width=490 um", "roller.groove_width=125 um", "operation.tape_speed=7.1 m/s",
                    "operation.tension=0.7 N", "tape.thickness=3 um", "numerics.h_land_edge=12 um",
                    "contact.compliance=420 Pa", "air.slip=ambient")


@pytest.mark.slow
def test_compliance_path_at_a_thicker_path_floor_reaches_the_scenes_floor():
    """The third sample's seed 8, case 11: its compliance path at the 10 nm floor stops at 6.2 kPa
    of 420 Pa (4.7 kPa with 25 um exit cells) and the message names numerics.path_film_floor; with
    the paths at 40 nm, the floor then coming down at full speed, it converges at the scene's
    10 nm (traction 0.1254, not the 0.1358 of a 40 nm floor). By default (numerics.path_floor_retries
    = 1) the failed solve is tried so by itself, to the state of a scene that asks for a 40 nm path."""
    from solver.nonlinear import OutOfReach
    case = [*stress_test.BASE, *RANDOM_THIN_SOFT, "numerics.exit_refinements=0"]
    with pytest.raises(OutOfReach, match=r"numerics\.path_film_floor = 40 to 160 nm; now 10 nm\)") as err:
        solve_steady(load_scene(stress_test.SINGLE_LAND, [*case, "numerics.path_floor_retries=0"]), MPI.COMM_WORLD)
    assert err.value.thicker_path and "tries before" not in str(err.value)
    retried = summary(solve_steady(load_scene(stress_test.SINGLE_LAND, case), MPI.COMM_WORLD))
    assert retried["converged"] and retried["solver"]["path_floor_retries"] == 1
    assert retried["solver"]["exit_refinements"] == 0 and retried["solver"]["failed_tries"] == 1
    assert retried["scene"]["numerics"]["path_film_floor"] == pytest.approx(40e-9, rel=1e-12)
    assert retried["scene"]["air"]["film_floor"] == pytest.approx(10e-9, rel=1e-12)
    asked = summary(solve_steady(load_scene(stress_test.SINGLE_LAND, [*case, "numerics.path_film_floor=40 nm"]),
                                 MPI.COMM_WORLD))
    assert asked["converged"] and asked["solver"]["path_floor_retries"] == 0
    assert asked["force_balance_residual"] < 1e-6
    assert asked["traction_ratio"] == pytest.approx(0.1254, abs=2e-3)
    for key in ("traction_ratio", "flying_height_m", "min_land_clearance_m", "air_overpressure_max_over_bwp"):
        assert retried[key] == pytest.approx(asked[key], rel=1e-7, abs=1e-15), key


def test_compliance_continuation_failure_names_the_step_and_restores_p0(monkeypatch):
    """A compliance step that cannot converge: SolverError naming the P0 reached, and the
    problem's P0 back at the scene's value."""
    from solver import continuation
    from solver.mesh import build_domain
    from solver.nonlinear import SolverError
    from solver.problem import TapeProblem
    scene = load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *COARSE,
                                                "contact.compliance=100 Pa", "operation.tape_speed=1 m/s"])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()

    def failing(problem, solver, goal, rejected, final=True):
        problem.set_compliance(3e3)
        raise SolverError("compliance continuation at full speed stopped at P0 = 3e+03 Pa")
    monkeypatch.setattr(continuation, "_compliance", failing)
    with pytest.raises(SolverError, match=r"stopped at P0 = 3e\+03 Pa"):
        continuation.solve(problem, scene)
    assert problem.c["P0"].value == pytest.approx(100.0)


@pytest.mark.slow
@pytest.mark.parametrize("floor_nm", [5.0, 2.5])
def test_thin_film_floor_comes_down_at_full_speed(floor_nm):
    """A film floor below numerics.path_film_floor (default solver.continuation.FLOOR_START): the
    speed path runs at that floor and the floor comes down at full speed in halvings (one step
    per halving). Where the plain speed path at the scene's floor also converges, both reach the
    same state to the solver tolerance, and the floor is the scene's again afterwards."""
    from solver import continuation
    from solver.scene import Numerics
    assert Numerics().path_film_floor == continuation.FLOOR_START
    thin = [f"air.film_floor={floor_nm} nm"]
    _, via_floor = _solve(thin)
    halvings = round(math.log2(continuation.FLOOR_START / (floor_nm * 1e-9)))
    assert via_floor["converged"] and via_floor["solver"]["continuation_steps"] >= 1 + halvings
    _, direct = _solve([*thin, f"numerics.path_film_floor={floor_nm} nm"])  # the plain speed path
    assert direct["solver"]["continuation_steps"] == via_floor["solver"]["continuation_steps"] - halvings
    for key in ("traction_ratio", "flying_height_m", "min_land_clearance_m",
                "air_overpressure_over_bwp_centre"):
        assert via_floor[key] == pytest.approx(direct[key], rel=1e-6, abs=1e-12), key


def test_floor_continuation_failure_names_the_step_and_restores_the_floor(monkeypatch):
    """A floor step that cannot converge: the path's SolverError, and the problem's film floor
    (and P0) back at the scene's values."""
    from solver import continuation
    from solver.mesh import build_domain
    from solver.nonlinear import SolverError
    from solver.problem import TapeProblem
    scene = load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *COARSE, "air.film_floor=2 nm",
                                                "contact.compliance=100 Pa", "operation.tape_speed=1 m/s"])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    order = []

    def compliance(problem, solver, goal, rejected, final=True):
        order.append(("compliance", final, float(problem.c["h_floor"].value)))
        return []

    def failing(problem, solver, goal, rejected, final=True):
        order.append(("floor", final, goal))
        problem.set_film_floor(5e-9)
        raise SolverError("film-floor continuation at full speed stopped at air.film_floor = 5 nm")
    monkeypatch.setattr(continuation, "_compliance", compliance)
    monkeypatch.setattr(continuation, "film_floor_path", failing)
    with pytest.raises(SolverError, match=r"stopped at air\.film_floor = 5 nm"):
        continuation.solve(problem, scene)
    # P0 first, at the start floor and loose; then the floor, to the final tolerance
    assert order == [("compliance", False, pytest.approx(continuation.FLOOR_START)),
                     ("floor", True, pytest.approx(2e-9))]
    assert problem.c["h_floor"].value == pytest.approx(2e-9)
    assert problem.c["P0"].value == pytest.approx(100.0)


class _StandIn:
    """The part of SteadySolver a continuation path reads after a failed try: its prefix, the
    steps that reused a factorisation (``reused``) and, through ``snes``, the reason and the
    iteration counts (``iterations`` each); it has no factorisation, so no tangent for the
    predictor."""
    prefix = "steady_"
    iterations = 3
    reused = 0

    def tangent(self, set_parameter, value):
        return None

    @property
    def snes(self):
        return self

    def getConvergedReason(self):
        return -5

    def getIterationNumber(self):
        return self.iterations

    def getLinearSolveIterations(self):
        return self.iterations


class _FailingSolver(_StandIn):
    """A stand-in for SteadySolver whose every solve fails (for the paths' give-up messages)."""
    iterations = 4

    def __init__(self):
        self.tries = 0

    def solve(self, what, **_):
        from solver.nonlinear import SolverError
        self.tries += 1
        why = f"{what} stalled (test)."
        raise SolverError(f"{why} Try a finer mesh.", why)


@pytest.mark.parametrize("path, override, goal, message", [
    ("compliance", "contact.compliance=100 Pa", 100.0,
     r"stopped at P0 = 1e\+05 Pa of 100 Pa: .* stalled \(test\)\. Softer asperities than P0 = "
     r"1e\+05 Pa are out of reach .* stiffer contact\.compliance"),
    ("film floor", "air.film_floor=2 nm", 2e-9,
     r"stopped at air\.film_floor = 10 nm of 2 nm: .* stalled \(test\)\. Floors below 10 nm are "
     r"out of reach .* larger air\.film_floor"),
])
def test_path_at_full_speed_that_gives_up_names_the_region_out_of_reach(path, override, goal, message):
    """The compliance and film-floor paths retry with shrinking ratios, then say which value they
    reached, that the rest is out of reach and what to do; the state is the last converged one."""
    from solver import compat, continuation
    from solver.mesh import build_domain
    from solver.nonlinear import SolverError
    from solver.problem import TapeProblem
    scene = load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *COARSE, override])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    before = compat.petsc_vec(problem.u).copy()
    solver = _FailingSolver()
    descend = continuation._compliance if path == "compliance" else continuation.film_floor_path
    with pytest.raises(SolverError, match=message) as err:
        descend(problem, solver, goal, [])
    assert solver.tries > 3  # retried closer before giving up
    assert "finer mesh" not in str(err.value)  # the stall's advice does not hold for these paths
    assert err.value.finer_exit == (path == "compliance")  # what solve_steady retries finer
    assert err.value.thicker_path == (path == "compliance")  # ... and with a thicker path
    diff = compat.petsc_vec(problem.u).copy()
    diff.axpy(-1.0, before)
    assert diff.norm() == 0.0


def test_speed_path_that_gives_up_names_the_wrap_exit():
    """The speed path's give-up says where it stopped and, first, what fixed the stalls measured
    at high speed and low tension: a finer wrap exit (half the present size)."""
    from solver import continuation
    from solver.mesh import build_domain, wrap_exit_size
    from solver.nonlinear import SolverError
    from solver.problem import TapeProblem
    scene = load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *COARSE])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    half = wrap_exit_size(scene) * 1e6 / 2
    with pytest.raises(SolverError, match=rf"stopped at Vt \+ Vr = 0 m/s of .* stalled \(test\)\. Try "
                       rf"a finer wrap exit, numerics\.h_wrap_exit = {half:g} um") as err:
        continuation._speed(problem, _FailingSolver(), scene, rejected=[])
    assert "Try a finer mesh" not in str(err.value)  # the step's own advice is replaced
    assert err.value.finer_exit and not err.value.thicker_path


@pytest.mark.parametrize("stall", [True, False], ids=["stall test on", "stall test off"])
def test_stall_test_stops_a_creeping_newton_step(stall):
    """A Newton iteration made to creep (the full step damped to 5 %: ||F|| falls about 5 % per
    iteration, like the line search's cut steps at the wrap entry with 5 um land edges): with the
    stall test (continuation steps) it stops after STALL_WINDOW iterations with the stall message;
    without it, it runs to the iteration limit."""
    from petsc4py import PETSc

    from solver.mesh import build_domain
    from solver.nonlinear import STALL_WINDOW, SolverError, SteadySolver
    from solver.problem import TapeProblem
    scene = load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *COARSE])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    problem.set_speed(0.5)
    prefix = "stalltest_"
    opts = PETSc.Options()
    opts[prefix + "snes_linesearch_type"] = "basic"
    opts[prefix + "snes_linesearch_damping"] = 0.05
    try:
        solver = SteadySolver(problem, rtol=1e-9, max_it=8, prefix=prefix)
    finally:
        for key in ("snes_linesearch_type", "snes_linesearch_damping"):
            opts.delValue(prefix + key)
    message = "stalled" if stall else "DIVERGED_MAX_IT"
    try:
        with pytest.raises(SolverError, match=message):
            solver.solve("a creeping step", stall=stall)
        assert solver.snes.getIterationNumber() == (STALL_WINDOW if stall else 8)
    finally:
        solver.destroy()


@pytest.mark.parametrize("plateau, accept, expected", [
    (7e-8, 1e-3, "PLATEAU"),   # stalls 1400 times below its start: a starting point
    (2e-7, 1e-3, "STALLED"),   # stalls only 500 times below it
    (7e-8, 0.0, "STALLED"),    # a final solve (accept 0): a stall is a stall
])
def test_a_loose_step_that_plateaus_far_below_its_start_is_converged(plateau, accept, expected):
    """SteadySolver._converged on a residual history that falls 1e-4 -> 1e-7 and then creeps
    (less than a factor 2 over STALL_WINDOW iterations): with ``accept`` (a continuation step
    solved to STEP_RTOL) a plateau at most accept times the initial norm is converged
    (nonlinear.PLATEAU); above it, or with accept 0, it is the stall that retries closer."""
    from types import SimpleNamespace

    from solver import nonlinear
    norms = [1e-4, 1e-7, 0.95e-7 * plateau / 7e-8, 0.9e-7 * plateau / 7e-8, plateau]
    fake = SimpleNamespace(_history=[], _stall=True, _accept=accept, _path_rtol=1e-9, _scale=1.0,
                           _chord=False)
    fake._own = lambda reason, name: nonlinear.SteadySolver._own(fake, reason, name)
    snes = SimpleNamespace(getTolerances=lambda: (1e-5, 1e-50, 0.0, 15))
    reasons = [nonlinear.SteadySolver._converged(fake, snes, it, (1.0, 1.0, f)) for it, f in enumerate(norms)]
    assert reasons[:-1] == [PETSc.SNES.ConvergedReason.ITERATING] * (len(norms) - 1)
    assert reasons[-1] == getattr(nonlinear, expected)
    assert (reasons[-1] > 0) == (expected == "PLATEAU")
    assert fake._verdict == ("CONVERGED_ON_PLATEAU" if expected == "PLATEAU" else None)  # not _ITS


def test_only_loose_continuation_steps_accept_a_plateau(monkeypatch):
    """continuation._try asks the solver to accept a plateau (PLATEAU_ACCEPT) on the steps it
    solves to STEP_RTOL, the starting points, and never on a step to the final tolerance."""
    from solver import continuation
    calls = []

    class Recorder:
        def solve(self, what, **kwargs):
            calls.append(kwargs)
            return what
    monkeypatch.setattr(continuation, "check_pressure", lambda problem: None)
    continuation._try(None, Recorder(), None, [], "loose", continuation.STEP_RTOL)
    continuation._try(None, Recorder(), None, [], "final", None)
    assert [c["accept"] for c in calls] == [continuation.PLATEAU_ACCEPT, 0.0]
    assert calls[0]["rtol"] == continuation.STEP_RTOL and calls[1]["rtol"] is None


def test_a_solve_that_starts_converged_on_its_path_takes_no_newton_step():
    """Regression: a compliance step of a tape that does not touch the lands (10 m/s, 0.1 N,
    P0 100 Pa: P0 changes nothing) started at a residual norm of 5.3e-17, rounding, crept and
    stalled; the path shrank the step to nothing and gave up, on one machine and not on another.
    A solve that starts at most rtol times the path's scale (the largest initial norm of the
    solver's converged solves) from zero has converged before any Newton step; the solver's
    first solve, which has no scale yet, iterates."""
    from solver.continuation import STEP_RTOL
    from solver.mesh import build_domain
    from solver.nonlinear import SteadySolver
    from solver.problem import TapeProblem
    scene = load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *COARSE, "operation.tape_speed=0 m/s"])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    solver = SteadySolver(problem, rtol=1e-9, prefix="pathscale_", symmetric=True)
    try:
        first = solver.solve("the dry contact")
        again = solver.solve("the same state again", rtol=STEP_RTOL, stall=True)
    finally:
        solver.destroy()
    assert first.converged and first.newton_iterations > 0
    assert again.converged and again.newton_iterations == 0
    assert again.reason_name == "CONVERGED_ON_PATH"  # PETSc's code says atol: not what passed


class _ReachSolver(_StandIn):
    """A stand-in for SteadySolver on the speed path: a step converges when it raises the
    speed fraction by at most ``reach`` times the last converged one and, to the full speed,
    only from ``last`` or closer; it fails otherwise."""

    def __init__(self, problem, reach, last):
        self.problem, self.reach, self.last = problem, reach, last
        self.done, self.tried = 0.0, []

    def solve(self, what, **_):
        from solver.nonlinear import SolveInfo, SolverError
        fraction = self.problem.c["Vt"].value / self.problem.scene.operation.tape_speed
        ok = fraction <= self.reach * self.done and (fraction < 1.0 or self.done >= self.last)
        self.tried.append((round(fraction, 12), ok))
        if not ok:
            raise SolverError(f"{what}: too far")
        self.done = fraction
        return SolveInfo(True, 2, "CONVERGED_FNORM_RELATIVE", 3, 3, 0.0)


def test_speed_path_never_retries_the_same_capped_target():
    """Regression: a failed step whose target had been capped at the full speed was retried
    with the square root of the *uncapped* ratio, so the same full-speed target came back
    (three identical failed tries on the default scene with 5 um land edges, and in this model
    of it: 1, 1, 1 from 0.71). The retry now shrinks the ratio it tried: no failed try is
    repeated from the same state, and the path reaches the full speed."""
    from solver import continuation
    from solver.mesh import build_domain
    from solver.problem import TapeProblem
    scene = load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *COARSE])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    solver, rejected = _ReachSolver(problem, reach=16.0, last=0.9), []
    solver.done = 1 / 16  # the converged state the warm start begins from
    continuation._speed(problem, solver, scene, start=1 / 16, rejected=rejected)
    tried = solver.tried
    assert tried[-1] == (1.0, True)
    assert len(rejected) == sum(not ok for _, ok in tried)
    assert not any(a == b and not a[1] for a, b in zip(tried, tried[1:]))


PATH_CURES = {"exit and path": (True, True), "path": (False, True), "exit": (True, False)}


@pytest.mark.parametrize("retries", [0, 1, 2])
@pytest.mark.parametrize("cures", PATH_CURES)
def test_a_failure_that_a_thicker_path_cures_is_solved_again_with_one(monkeypatch, retries, cures):
    """solve_steady's second cure (numerics.path_floor_retries): after the exit's refinements, a
    failure on the scene's own mesh that says a thicker path cures it (thicker_path) is solved
    again on that mesh with the paths' floor 4 times the larger of numerics.path_film_floor and
    air.film_floor (20 nm here: 80 nm), then 4 times that, up to the setting's count. The last
    error says what every try before it met, keys and settings, and keeps its type and flags."""
    from solver import pipeline
    from solver.mesh import wrap_exit_size
    from solver.nonlinear import OutOfReach
    finer_exit, thicker_path = PATH_CURES[cures]
    tries = []

    def failing(scene, comm, start, spent):
        tries.append((wrap_exit_size(scene), scene.numerics.path_film_floor))
        raise OutOfReach(f"path stopped at {len(tries)}. Try something.", finer_exit=finer_exit,
                         thicker_path=thicker_path)
    monkeypatch.setattr(pipeline, "_solve_on_mesh", failing)
    scene = load_scene(stress_test.SINGLE_LAND, ["numerics.exit_refinements=1", f"numerics.path_floor_retries={retries}",
                                                "air.film_floor=20 nm"])
    with pytest.raises(OutOfReach) as err:
        pipeline.solve_steady(scene, MPI.COMM_WORLD)
    exit_um = wrap_exit_size(scene) * 1e6
    expected = [(exit_um, 10.0)] + [(exit_um / 2, 10.0)] * finer_exit + [(exit_um, 80.0), (exit_um, 320.0)][:retries * thicker_path]
    assert [(e * 1e6, p * 1e9) for e, p in tries] == pytest.approx(expected, rel=1e-12)
    assert (err.value.finer_exit, err.value.thicker_path) == (finer_exit, thicker_path)
    words = [f"with {e:g} um wrap-exit cells" + (f" and the paths' film floor at {p:g} nm" if p != 10.0 else "")
             + f", path stopped at {k + 1}" for k, (e, p) in enumerate(expected[:-1])]
    keys = [f"numerics.exit_refinements = {int(finer_exit)}"] * finer_exit
    keys += [f"numerics.path_floor_retries = {retries * thicker_path}"] * (retries * thicker_path > 0)
    assert str(err.value).startswith(f"path stopped at {len(expected)}. Try something.")
    tail = f" The tries before it ({', '.join(keys)}): " + "; ".join(words) + "."
    assert str(err.value).endswith(tail if words else "Try something.")


@pytest.mark.parametrize("path_floor, tried", [("10 nm", [10e-9, 10e-9, 40e-9]), ("300 nm", [300e-9, 300e-9])])
def test_a_thicker_path_is_tried_on_the_scenes_own_mesh_and_returned_with_its_count(monkeypatch, path_floor, tried):
    """After the exit's refinement (which fails here too), the thicker path's try that converges
    is the result: its scene the one solved (the scene's own wrap exit, numerics.path_film_floor
    40 nm), 1 path-floor retry, 0 exit refinements in it, 2 failed tries before it. A path whose
    4-fold floor would pass the film floor's limit (1 um) is not tried."""
    from solver import pipeline
    from solver.mesh import wrap_exit_size
    from solver.nonlinear import OutOfReach
    scene = load_scene(stress_test.SINGLE_LAND, [f"numerics.path_film_floor={path_floor}"])
    tries = []

    def fails_at_the_scenes_path(following, comm, start, spent):
        tries.append((wrap_exit_size(following), following.numerics.path_film_floor))
        if following.numerics.path_film_floor == scene.numerics.path_film_floor:
            raise OutOfReach("compliance path stopped (test).", finer_exit=True, thicker_path=True)
        return pipeline.SteadyResult(following, None, None, None, None, 1.0)
    monkeypatch.setattr(pipeline, "_solve_on_mesh", fails_at_the_scenes_path)
    exits = [wrap_exit_size(scene), wrap_exit_size(scene) / 2, wrap_exit_size(scene)]
    if len(tried) == 2:
        with pytest.raises(OutOfReach, match=r"^compliance path stopped \(test\)\. The tries before it "
                                             r"\(numerics\.exit_refinements = 1\): with 50 um"):
            pipeline.solve_steady(scene, MPI.COMM_WORLD)
        assert tries == pytest.approx(list(zip(exits, tried)), rel=1e-12)
        return
    result = pipeline.solve_steady(scene, MPI.COMM_WORLD)
    assert tries == pytest.approx(list(zip(exits, tried)), rel=1e-12)
    assert (result.exit_refinements, result.path_floor_retries, result.failed_tries) == (0, 1, 2)
    assert result.scene.numerics.path_film_floor == pytest.approx(40e-9, rel=1e-12)
    assert wrap_exit_size(result.scene) == wrap_exit_size(scene)
    assert result.scene.numerics.h_wrap_exit == scene.numerics.h_wrap_exit


@pytest.mark.parametrize("refinements", [0, 1, 2])
@pytest.mark.parametrize("finer_exit", [True, False], ids=["exit-bound", "other"])
def test_a_failure_that_a_finer_exit_cures_is_solved_again_with_half_the_exit(monkeypatch, refinements,
                                                                              finer_exit):
    """solve_steady's retry (numerics.exit_refinements): a try whose SolverError says a finer
    wrap exit cures it (finer_exit) is solved again with the exit's cells halved, up to the
    setting's count; any other failure is raised at once. The last error says what the tries
    before it met, and keeps its type and flag."""
    from solver import pipeline
    from solver.mesh import wrap_exit_size
    from solver.nonlinear import OutOfReach
    sizes = []

    def failing(scene, comm, start, spent):
        sizes.append(wrap_exit_size(scene))
        raise OutOfReach(f"path stopped at {len(sizes)}. Try something.", finer_exit=finer_exit)
    monkeypatch.setattr(pipeline, "_solve_on_mesh", failing)
    scene = load_scene(stress_test.SINGLE_LAND, [f"numerics.exit_refinements={refinements}"])
    with pytest.raises(OutOfReach) as err:
        pipeline.solve_steady(scene, MPI.COMM_WORLD)
    tries = 1 + refinements if finer_exit else 1
    first = wrap_exit_size(scene)
    assert sizes == pytest.approx([first / 2**k for k in range(tries)], rel=1e-12)
    assert err.value.finer_exit == finer_exit
    assert str(err.value).startswith(f"path stopped at {tries}. Try something.")
    for k in range(1, tries):
        assert f"with {first / 2**(k - 1) * 1e6:g} um wrap-exit cells, path stopped at {k}" in str(err.value)
    assert ("tries before" in str(err.value)) == (tries > 1)
    if tries > 1:
        assert str(err.value).endswith(f"(numerics.exit_refinements = {tries - 1}): " + "; ".join(
            f"with {first / 2**k * 1e6:g} um wrap-exit cells, path stopped at {k + 1}" for k in range(tries - 1)) + ".")
