"""Chord steps (numerics.jacobian_reuse, solver.nonlinear.REUSE_START / REUSE_KEEP): a Newton
step that cut the residual enough makes the next steps reuse its factorisation; the answer is
the one Newton's steps reach, and a reused step factorises nothing."""
import numpy as np
import pytest
from coarse import COARSE
from mpi4py import MPI
from test_stress import _solve, stress_test

from solver.mesh import build_domain, geometry_params
from solver.nonlinear import REUSE_KEEP, REUSE_START, SteadySolver
from solver.problem import TapeProblem
from solver.scene import load_scene

FIGURES = ("traction_ratio", "flying_height_m", "air_overpressure_over_bwp_centre",
           "contact_pressure_max_over_bwp")


@pytest.fixture(scope="module")
def with_and_without():
    return {reuse: _solve([f"numerics.jacobian_reuse={reuse}"])[1] for reuse in (REUSE_START, 0.0)}


def test_chord_steps_reach_the_answer_of_newton_steps(with_and_without):
    """The whole path (dry contact, speed continuation, sequencing) with and without reuse: both
    converge to the same figures (to the residual tolerance), with fewer factorisations."""
    chord, newton = with_and_without[REUSE_START], with_and_without[0.0]
    assert chord["converged"] and newton["converged"]
    assert newton["solver"]["reused_jacobians"] == 0
    assert chord["solver"]["reused_jacobians"] > 0
    fresh = chord["solver"]["newton_iterations"] - chord["solver"]["reused_jacobians"]
    assert fresh < newton["solver"]["newton_iterations"]
    for key in FIGURES:
        assert chord[key] == pytest.approx(newton[key], rel=1e-7, abs=1e-12), key
    assert chord["force_balance_residual"] < 1e-9


def _factor_matrix(solver):
    return solver._reduced().ksp.getPC().getFactorMatrix()


@pytest.mark.parametrize("reuse", [REUSE_START, 0.1, 0.3], ids=["default", "0.1", "0.3"])
def test_a_step_reuses_the_factorisation_exactly_when_the_rule_says(reuse):
    """The dry contact at rest from a flat start (LDL^T): at every step, the factorisation's state
    (PETSc's object state of the factor matrix, raised by each numeric factorisation) stays the
    same exactly when the last step cut the norm by 1 / reuse (after a new Jacobian) or by
    1 / REUSE_KEEP (after a chord step), and the count of reused steps is the solver's."""
    scene = load_scene(stress_test.SINGLE_LAND,
                       [*stress_test.BASE, *COARSE, "operation.tape_speed=0 m/s"])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    solver = SteadySolver(problem, rtol=1e-10, prefix="chordtest_", symmetric=True, reuse=reuse)
    norms, states = [], []

    def monitor(snes, it, fnorm):
        norms.append(fnorm)
        states.append(_factor_matrix(solver).stateGet() if it > 0 else None)

    solver.snes.setMonitor(monitor)
    try:
        info = solver.solve("the dry contact from a flat start")
    finally:
        solver.destroy()
    assert info.converged
    chord, expected = False, []
    for k in range(1, len(norms) - 1):  # the step from iterate k, after the monitor at k
        chord = norms[k] <= (REUSE_KEEP if chord else reuse) * norms[k - 1]
        expected.append(chord)
    reused = [states[k + 1] == states[k] for k in range(1, len(norms) - 1)]
    assert reused == expected
    assert info.reused_jacobians == sum(expected)
    assert sum(expected) > 0  # the rule is exercised (1, 5 and 5 reused steps of 11, 14, 14)
    assert np.isfinite(norms[-1]) and norms[-1] <= 1e-10 * norms[0]


def test_transient_chord_steps_take_the_same_steps_to_the_same_state():
    """The transient's Newton (TSALPHA2's SNES) with chord steps and without (reuse 0): the
    narrow scene's first 20 us from the dry contact at rest at full speed, with the benchmark's
    loose step tolerances and Newton to snes_rtol alone (path_rtol 0). The same accepted and
    rejected steps to the same state (to the Newton tolerance), fewer factorisations with
    them."""
    from test_transient import loose_options, narrow_transient_pair
    chord, newton, diff = narrow_transient_pair(
        ["transient.final_time=20 us", "transient.speed_schedule="],
        [(loose_options(path_rtol=0.0), {"reuse": REUSE_START}),
         (loose_options(path_rtol=0.0), {"reuse": 0.0})])
    print(f"chord: {chord.newton_iterations} Newton its, {chord.reused_jacobians} reused, "
          f"{chord.steps} steps; Newton alone: {newton.newton_iterations}; state difference "
          f"{diff:.1e}")
    assert (chord.steps, chord.rejected_steps) == (newton.steps, newton.rejected_steps)
    assert chord.time_s == pytest.approx(newton.time_s, rel=1e-12)
    assert diff < 1e-6
    assert newton.reused_jacobians == 0 and chord.reused_jacobians > 0
    assert chord.newton_iterations - chord.reused_jacobians < newton.newton_iterations


def test_transient_path_tolerance_leaves_the_states_and_saves_iterations():
    """A step's Newton also stops at PATH_RTOL times the path's scale (solver.transient):
    on fixed steps (the same times either way) through the first 0.5 ms of the narrow scene's
    speed ramp from the dry contact, the states with it and without (-<prefix>path_rtol 0)
    agree to a tenth of the TS's relative tolerance (1e-3; measured: 2.2e-5 of max|u|, 0.26 nm
    of w against the TS's 1 nm), with fewer Newton iterations (56 against 178)."""
    from test_transient import narrow_transient_pair

    from solver.transient import PATH_RTOL
    path, strict, diff = narrow_transient_pair(
        ["transient.final_time=0.5 ms", "transient.dt_initial=10 us", "transient.dt_max=10 us"],
        [({"ts_adapt_type": "none", "path_rtol": PATH_RTOL}, {}),
         ({"ts_adapt_type": "none", "path_rtol": 0.0}, {})])
    print(f"path tolerance: {path.newton_iterations} Newton its, without: "
          f"{strict.newton_iterations}, {path.steps} steps; state difference {diff:.1e}")
    assert path.steps == strict.steps == 50 and path.rejected_steps == strict.rejected_steps == 0
    assert diff < 1e-4
    assert path.newton_iterations < strict.newton_iterations
