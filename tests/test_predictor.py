"""The continuations' predictor: SteadySolver.tangent is du/d(ln parameter) at a converged
state, and a step predicted from it starts nearer the next state than the state alone."""
import math
import sys
from pathlib import Path

import pytest
from mpi4py import MPI

from solver import compat, continuation
from solver.mesh import build_domain, geometry_params
from solver.nonlinear import SteadySolver
from solver.pipeline import solve_steady, summary
from solver.problem import TapeProblem
from solver.scene import load_scene

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "runs" / "benchmarks"))
import stress_test  # noqa: E402
from test_stress import COARSE, _StandIn  # noqa: E402


def _converged(problem, solver, set_parameter, value):
    set_parameter(value)
    solver.solve(f"at {value:g}", rtol=1e-12)
    return compat.petsc_vec(problem.u).copy()


@pytest.mark.parametrize("parameter, value, far, closer", [
    ("speed", 0.25, 2.0, 0.25), ("compliance", 1e6, 2.0, 0.25),
    # 0.81 measured: where the film sits at its floor moves with the floor, and the state with it
    ("film floor", 10e-9, 0.5, 0.9),
])
def test_tangent_is_the_derivative_of_the_converged_state(parameter, value, far, closer):
    """(u(v (1 + d)) - u(v)) / ln(1 + d) -> the tangent at v as d -> 0, at first order in d
    (d = 1e-2 and 1e-3: the difference shrinks with d, at least fivefold); and predicting u(far v), the
    path's next step, by u(v) + ln(far) t is at least 1 / closer times closer to it than u(v)
    alone."""
    scene = load_scene(None, COARSE)
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    continuation.solve(problem, scene)  # a converged state at full speed to start from
    solver = SteadySolver(problem)
    setter = {"speed": problem.set_speed, "compliance": problem.set_compliance,
              "film floor": problem.set_film_floor}[parameter]
    try:
        base = _converged(problem, solver, setter, value)
        tangent = solver.tangent(setter, value)
        assert tangent is not None and tangent.norm() > 0
        errors = []
        for d in (1e-2, 1e-3):
            near = _converged(problem, solver, setter, value * (1 + d))
            near.axpy(-1.0, base)
            near.scale(1 / math.log1p(d))
            near.axpy(-1.0, tangent)
            errors.append(near.norm() / tangent.norm())
            _converged(problem, solver, setter, value)
        assert errors[1] < 2e-3 and errors[1] < 0.2 * errors[0], errors
        step = _converged(problem, solver, setter, far * value)
        step.axpy(-1.0, base)
        alone = step.norm()
        step.axpy(-math.log(far), tangent)
        assert step.norm() < closer * alone, (step.norm(), alone)
    finally:
        solver.destroy()


@pytest.mark.slow
@pytest.mark.parametrize("overrides, traction, flying_nm", [
    (("roller.land_width=300 um", "roller.groove_width=300 um"), 0.0059, 1918.1),
    (("air.compressible=false",), 0.0235, 2239.9),
], ids=["(300, 300) um", "incompressible"])
def test_once_converged_below_vacuum_now_reaches_the_physical_state(overrides, traction, flying_nm):
    """Regression: on the stress test's own (default) mesh of the single-land cell, these two
    cases converged to a state with vacuum at the wrap exit (-2.1e5 and -4.1e4 Pa), which the
    check refused, when the speed path started each step from the last state alone. From the
    predicted state the path reaches the physical one: the figures that a wrap exit refined to
    25 and 12 um gave for (300, 300) um (runs/recorded/stress_test_rerun.txt: 0.0059, 1918.1
    nm), and those of the stress table for the incompressible film."""
    scene = load_scene(stress_test.SINGLE_LAND, [*stress_test.BASE, *overrides])
    figures = summary(solve_steady(scene, MPI.COMM_WORLD))
    assert figures["converged"] and figures["air_pressure_min_Pa"] > 0.5 * 101.3e3
    assert figures["traction_ratio"] == pytest.approx(traction, rel=2e-2)
    assert figures["flying_height_m"] * 1e9 == pytest.approx(flying_nm, rel=1e-3)


class _Path(_StandIn):
    """A stand-in for SteadySolver that records each try's target and whether it starts from
    the predicted state, failing every predicted try (tangent: ones; residual_norm: always
    lower at the prediction, so the prediction is made)."""

    def __init__(self, problem):
        self.problem, self.tries, self.norms = problem, [], iter(range(1000, 0, -1))
        self.accepted = compat.petsc_vec(problem.u).copy()

    def residual_norm(self):
        return float(next(self.norms))

    def tangent(self, set_parameter, value):
        t = self.accepted.duplicate()
        t.set(1.0)
        return t

    def solve(self, what, **_):
        from solver.nonlinear import SolveInfo, SolverError
        u = compat.petsc_vec(self.problem.u).copy()
        u.axpy(-1.0, self.accepted)
        predicted = u.norm() > 0
        self.tries.append((what.split(" at ")[1], predicted))
        if predicted:
            raise SolverError("stalled (test)", "stalled (test)")
        compat.petsc_vec(self.problem.u).copy(self.accepted)
        return SolveInfo(True, 3, "CONVERGED_FNORM_RELATIVE", 3, 3, 0.0)


@pytest.mark.parametrize("path", ["speed", "compliance", "film floor"])
def test_a_predicted_try_that_fails_is_tried_again_from_the_state_alone(path):
    """Every predicted try fails here: each is tried again at the same target from the last
    converged state, before any step is shortened (the path is the one without a predictor)."""
    scene = load_scene(None, COARSE + ["contact.compliance=1e3 Pa"])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    solver, rejected = _Path(problem), []
    if path == "speed":
        steps = continuation._speed(problem, solver, scene, rejected=rejected)
        targets = [f"{s} of the scene's speed" for s in ("0.0625", "1", "1")]
        predicted = [False, True, False]  # the first step from rest has no tangent
    elif path == "compliance":  # from the speed path's converged state, whose tangent the first step uses
        steps = continuation._compliance(problem, solver, 1e3, rejected)
        targets = ["P0 = 1e+04 Pa"] * 2 + ["P0 = 1000 Pa"] * 2
        predicted = [True, False] * 2
    else:
        steps = continuation.film_floor_path(problem, solver, 2.5e-9, rejected)
        targets = ["film floor = 5 nm"] * 2 + ["film floor = 2.5 nm"] * 2
        predicted = [True, False] * 2
    assert solver.tries == list(zip(targets, predicted))
    assert len(steps) == 2 and len(rejected) == predicted.count(True)


def test_a_converged_step_below_vacuum_is_rejected_and_retried_closer(monkeypatch):
    """A continuation step that converges to a state below vacuum is on another branch than
    the physical one (seen on the (500, 300) um full width's coarse level: a predicted jump to
    1/2 of the speed converged with p = -4.3e5 Pa at the wrap exit, and the scene's mesh then
    converged below vacuum too): it is undone like a failed one and the path goes on closer."""
    scene = load_scene(None, COARSE)
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    solver, rejected = _Path(problem), []
    solver.tangent = lambda *_: None  # no prediction: every try converges
    calls = []

    def check(problem):
        from solver.nonlinear import SolverError
        calls.append(1)
        if len(calls) == 1:
            raise SolverError("the converged air pressure is -1 Pa <= 0 (test)")
    monkeypatch.setattr(continuation, "check_pressure", check)
    steps = continuation._speed(problem, solver, scene, rejected=rejected)
    assert [t for t, _ in solver.tries] == [f"{s} of the scene's speed"
                                            for s in ("0.0625", "0.01562", "0.25", "1")]
    assert len(steps) == 3 and len(rejected) == 1


class _Converging(_Path):
    """The stand-in whose every try converges (at the state it starts from), recording targets."""

    def solve(self, what, **_):
        from solver.nonlinear import SolveInfo
        self.tries.append(what.split(" at ")[1].split(" of ")[0])
        return SolveInfo(True, 3, "CONVERGED_FNORM_RELATIVE", 3, 3, 0.0)


@pytest.mark.parametrize("vacuum", [True, False])
def test_a_prediction_that_converges_below_vacuum_is_not_tried_again_from_the_state(
        monkeypatch, vacuum):
    """The predicted jump 1/16 -> 1 converges below vacuum (as on the coarse level of the
    default sizes times 0.707): the path shortens its step to 1/4 at once, with no try from the
    state alone at 1. Any other failure of a predicted try is still tried again from it."""
    from solver.nonlinear import SolverError
    scene = load_scene(None, COARSE)
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    solver, rejected, calls, predictions = _Converging(problem), [], [], []

    def check(problem):
        calls.append(1)
        if len(calls) == 2:  # the second converged try: the predicted one at full speed
            if vacuum:
                raise continuation.BelowVacuum("the converged air pressure is -1 Pa <= 0 (test)")
            raise SolverError("some other failure (test)")
    predict = continuation._predict
    monkeypatch.setattr(continuation, "check_pressure", check)
    monkeypatch.setattr(continuation, "_predict",
                        lambda *args: predictions.append(predict(*args)) or predictions[-1])
    steps = continuation._speed(problem, solver, scene, rejected=rejected)
    if vacuum:
        assert solver.tries == ["0.0625", "1", "0.25", "1"]
        assert predictions == [False, True, True, True]
    else:
        assert solver.tries == ["0.0625", "1", "1"]  # the second 1 from the state alone
        assert predictions == [False, True]
    assert len(rejected) == 1 and len(steps) == len(solver.tries) - 1


class _Scripted(_Path):
    """The stand-in whose tries at a target converge, stall or plateau as ``script`` says: a
    list of (target, outcome) consumed in order where the target matches, else converge. A
    converged try leaves the state filled with its target (a stall leaves it moved), and each
    try records the state it started from (``starts``)."""

    def __init__(self, problem, script):
        super().__init__(problem)
        self.script, self.starts = list(script), []

    def solve(self, what, **_):
        from solver.nonlinear import SolveInfo, SolverError
        target = what.split(" at ")[1].split(" of ")[0]
        self.tries.append(target)
        u = self.problem.u
        self.starts.append(MPI.COMM_WORLD.allreduce(float(u.x.array.max(initial=-1e300)), op=MPI.MAX))
        outcome = self.script.pop(0)[1] if self.script and self.script[0][0] == target else "ok"
        u.x.array[:] = -1.0 if outcome == "stall" else float(target)
        u.x.scatter_forward()
        if outcome == "stall":
            raise SolverError("stalled (test)", "stalled (test)")
        return SolveInfo(True, 4, "CONVERGED_ON_PLATEAU" if outcome == "plateau"
                         else "CONVERGED_FNORM_RELATIVE", 3, 3, 0.0)


@pytest.mark.parametrize("after", ["stall", "ok"])
def test_a_failure_after_a_plateau_step_undoes_that_step_too(after):
    """A step accepted on a plateau is provisional: when the try after it fails, the path goes
    back to the state before it and retries that step at the square root of its ratio (the
    foil bearing's R 15 mm triple: from a jump 0.033 -> 0.31 accepted on a plateau every step
    stalled, down to 0.313). Where the try after it converges, the plateau state stands."""
    scene = load_scene(None, COARSE)
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    script = [("1", "stall"), ("0.25", "plateau"), ("1", after)]
    solver, rejected = _Scripted(problem, script), []
    solver.tangent = lambda *_: None  # no prediction: one try per target
    steps = continuation._speed(problem, solver, scene, rejected=rejected)
    if after == "stall":  # back to 1/16, then 1/16 * sqrt(4) = 1/8; before, 0.25 * sqrt(4) = 0.5
        assert solver.tries[:5] == ["0.0625", "1", "0.25", "1", "0.125"]
        assert solver.starts[4] == pytest.approx(0.0625)  # from 1/16's state, not 1/4's
        assert len(rejected) == 3  # the two stalls and the plateau step undone
    else:
        assert solver.tries == ["0.0625", "1", "0.25", "1"]
        assert len(steps) == 3 and len(rejected) == 1
    assert solver.tries[-1] == "1"
