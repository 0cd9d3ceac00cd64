"""Continuation paths to the steady state: contact stiffness (rigid model), then speed, then
at full speed the contact compliance (soft asperities) and the film floor (a thin one).

Every step warm-starts from the last converged state, moved along its tangent in the logarithm
of the parameter (_predict). The speed grows geometrically (the film thickness grows like
U^(2/3), so equal ratios are equally hard); a failed step, or one that converges below vacuum,
is undone and retried closer, a successful one lengthens the next, so no scene needs hand
tuning. A path that cannot go on raises SolverError saying where it stopped.
"""
from __future__ import annotations

import math
import time
from typing import NamedTuple

from solver import compat, metrics
from solver.contact import PENALTY_DEPTHS
from solver.mesh import wrap_exit_size
from solver.retries import PATH_FLOOR_GROWTH  # the retry's step: the advice goes on from it
from solver.nonlinear import (DRY_PREFIX, ON_PLATEAU, VI_PREFIX, OutOfReach, SolveInfo,
                              SolverError, SteadySolver, log)

FIRST_SPEED = 1.0 / 16   # first continuation step, as a fraction of the scene's speeds
MIN_SPEED = 1e-5         # give up below this fraction
STEP_MAX_IT = 15         # Newton iterations per continuation step before it is retried
MAX_RATIO = 16.0         # largest speed ratio between continuation steps
STEP_RTOL = 1e-5         # intermediate states are only starting points: solve them loosely
PLATEAU_ACCEPT = 1e-3    # ... and one that stalls 1000 times below its start is one (nonlinear.PLATEAU)
# Asperity compliance P0 [Pa] of the dry and speed paths when the scene's is softer: with soft
# asperities the speed path fails (1e3 Pa at 0.2 of 6 m/s, DIVERGED_MAX_IT, with the wrap exit
# at 50 or 12.5 um) or crawls (100 Pa: no end after 52 minutes), while from the converged state
# at 1e5 Pa and full speed P0 comes down to 100 Pa in 3 steps of 3-4 Newton iterations each
# (runs/recorded/stress_test_part3.txt).
STIFF_COMPLIANCE = 1e5
COMPLIANCE_RATIO = 10.0  # largest P0 ratio between compliance steps
# Film floor [m] of the speed path when the scene's is thinner (the default of
# numerics.path_film_floor); below it the floor comes down at full speed by at most FLOOR_RATIO a
# step. On the (250, 250) um full width at its 2 um mesh the speed path at 2.5 nm stalled at 0.16 of the speed (467 s); see docs/performance.md, "The film
# floor's continuation", for what the path does there and on the default scene.
FLOOR_START = 10e-9
FLOOR_RATIO = 2.0
# A speed path that gives up with the stall test (a try stopped once its residual falls by less
# than a factor 2 over 3 Newton iterations, nonlinear.STALL_WINDOW) before it has reached
# FIRST_SPEED, at lift-off, goes on once from its last converged state without it: each try then
# runs to STEP_MAX_IT, as before the stall test (c166f51). Where the tape lifts off a smooth
# roller at low tension per width (the classical foil bearing's 40 mm tape at 0.35 N,
# runs/verify_foil_bearing.py), the first Newton steps of each speed step creep (1.953e-4 ->
# 1.939e-4 over 3 iterations) before they converge; stopped there, every try failed and the
# path gave up at 0.0004 of the speed. Without the test it reaches 6 m/s (239 Newton
# iterations, 55 s). Not further up the ramp: there the stalls are the wrap exit's spike, which
# more iterations do not get through (the full width at 10 m/s and 0.1 N ran 9 minutes without
# the test before it was stopped, against 176 s to its failure with it). The stall test stays
# first: it is what keeps the paths that do converge short (single-land table: 951 -> 699).


def solve(problem, scene, start_fraction: float = 0.0, loose: bool = False) -> SolveInfo:
    """Dry contact at rest, then (with air) up to the scene's speed; from rest, where the speed
    path runs at another P0 (soft asperities: STIFF_COMPLIANCE) or film floor (a thin one:
    numerics.path_film_floor), these then come down to the scene's at full speed.

    ``start_fraction`` > 0 is a warm start: the problem's state is taken as converged at that
    fraction of the scene's speeds (e.g. the previous speed of a sweep over V, after
    ``problem.retarget(scene)``: start_fraction = V_previous / V), the dry solve is skipped and
    the speed ramp begins there. 0 (the default) starts from rest as before. ``loose``: the
    final state is a starting point too (a coarse mesh's, solver.sequencing), solved to
    STEP_RTOL like the intermediate ones. Every state the path accepts with air, the final one
    included, is above vacuum (check_pressure): one below is undone like a failed step."""
    n = scene.numerics
    if problem.rigid and n.rigid_vi and problem.with_air:
        raise ValueError("numerics.rigid_vi = true: the VI is available for dry contact only "
                         "(speed 0); use the penalty rigid model with air")
    if not 0.0 <= start_fraction <= 1.0 or (start_fraction > 0 and not problem.with_air):
        raise ValueError(f"start_fraction = {start_fraction:g}: must be in [0, 1], and 0 without air")
    steps, rejected, solver = [], [], None
    soft = (problem.with_air and not problem.rigid and start_fraction == 0.0
            and scene.contact.compliance < STIFF_COMPLIANCE)
    thin = problem.with_air and start_fraction == 0.0 and thin_floor(scene)
    if soft:
        problem.set_compliance(STIFF_COMPLIANCE)
    if thin:
        problem.set_film_floor(scene.numerics.path_film_floor)
    try:
        if start_fraction == 0.0:
            problem.set_speed(0.0)
            steps = dry(problem, n, final=not problem.with_air and not loose)
        if problem.with_air:
            solver = SteadySolver(problem, rtol=n.rtol, max_it=n.max_it, reuse=n.jacobian_reuse)
            steps += _speed(problem, solver, scene, start_fraction, rejected,
                            final=not (soft or thin or loose), at=_start_settings(scene, soft, thin))
        if soft:
            steps += _compliance(problem, solver, scene.contact.compliance, rejected,
                                 final=not (thin or loose))
        if thin:
            steps += film_floor_path(problem, solver, scene.air.film_floor, rejected, final=not loose)
    finally:
        problem.set_compliance(scene.contact.compliance)  # also after a failure
        problem.set_film_floor(scene.air.film_floor)
        if solver is not None:
            solver.destroy()
    return path_info(steps, rejected)


def path_info(steps: list[SolveInfo], rejected: list[SolveInfo]) -> SolveInfo:
    """One SolveInfo for a path: the last step's reason, the iterations, time and reused
    factorisations of every try (the ``rejected`` ones too: work done, though undone), and the
    steps after the first as continuation steps."""
    last, tried = steps[-1], steps + rejected
    return SolveInfo(True, last.reason, last.reason_name,
                     sum(s.newton_iterations for s in tried), sum(s.linear_iterations for s in tried),
                     sum(s.wall_time_s for s in tried), continuation_steps=len(steps) - 1,
                     rejected_steps=len(rejected),
                     reused_jacobians=sum(s.reused_jacobians for s in tried))


def thin_floor(scene) -> bool:
    """Whether the scene moves with a film floor below numerics.path_film_floor: its path then
    runs at that floor and takes the floor down at full speed (film_floor_path)."""
    moving = scene.operation.tape_speed + scene.roller_speed > 0
    return moving and scene.air.film_floor < scene.numerics.path_film_floor


def _start_settings(scene, soft: bool, thin: bool) -> str:
    """The settings the speed path runs under instead of the scene's, for its messages."""
    at = [f"P0 = {STIFF_COMPLIANCE:g} Pa (the stiff start for the scene's contact.compliance = "
          f"{scene.contact.compliance:g} Pa)"] if soft else []
    at += [f"a film floor of {scene.numerics.path_film_floor * 1e9:g} nm (the start for the "
           f"scene's air.film_floor = {scene.air.film_floor * 1e9:g} nm)"] if thin else []
    return "".join(f" at {a}" if i == 0 else f" and {a}" for i, a in enumerate(at))


def dry(problem, n, final: bool) -> list[SolveInfo]:
    """The dry contact at rest from the problem's current deflection, by Newton with LDL^T
    (options prefix DRY_PREFIX). With air it is solved on the deflection alone
    (:meth:`TapeProblem.deflection_problem`: at rest the air pressure is ambient, so pressure
    unknowns would only cost factorisation time) and carried back with the ambient pressure."""
    target = problem.deflection_problem()
    if problem.with_air:
        problem.sync()
        target.u.interpolate(problem.w)
    solver = SteadySolver(target, rtol=n.rtol, max_it=n.max_it, prefix=DRY_PREFIX, symmetric=True,
                          reuse=n.jacobian_reuse)
    try:
        steps = _dry(target, solver, n, final)
    finally:
        solver.destroy()
    if problem.with_air:
        problem.take_deflection(target)
        problem.set_penalty_depth(target.c["delta"].value)  # the rigid law's depth reached
    return steps


def _dry(problem, solver, n, final: bool) -> list[SolveInfo]:
    rtol = None if final else STEP_RTOL
    if not problem.rigid:
        return [solver.solve("dry contact at rest", rtol=rtol)]
    steps = []
    for depth in PENALTY_DEPTHS[:-1]:
        problem.set_penalty_depth(depth)
        steps.append(solver.solve(f"rigid contact, penalty step delta = {depth:g} m", rtol=1e-6))
    problem.set_penalty_depth(PENALTY_DEPTHS[-1])
    steps.append(solver.solve(f"rigid contact, penalty step delta = {PENALTY_DEPTHS[-1]:g} m",
                              rtol=rtol))
    if n.rigid_vi:
        vi = SteadySolver(problem, rtol=n.rtol, max_it=n.max_it, prefix=VI_PREFIX, vi=True)
        try:
            steps.append(vi.solve("rigid contact, variational inequality"))
        finally:
            vi.destroy()
    return steps


def _speed(problem, solver, scene, start: float = 0.0, rejected: list | None = None,
           final: bool = True, at: str = "") -> list[SolveInfo]:
    """Geometric ramp of the speed: fractions FIRST_SPEED, then up to MAX_RATIO times the last
    converged one, up to 1 (from ``start`` > 0, a converged state at that fraction, the first
    try goes straight to 1 when within MAX_RATIO); a failed step is undone and retried with the
    square root of the ratio it tried (or, before the first success from rest, with a quarter of
    the fraction), and so is one that converges below vacuum (a state on another branch than the
    physical one). Each step after the first starts from a prediction (_step). The failed
    tries are appended to ``rejected`` (their Newton and linear iterations and wall time: work
    done, though undone).
    ``final`` False: the state at full speed is a starting point too (solved to STEP_RTOL);
    ``at`` is added to the message of a stall (under which other settings the path ran).
    A path that gives up below FIRST_SPEED goes on once from there without the stall test.
    A step accepted on a plateau (nonlinear.PLATEAU) is provisional: if the try after it
    fails, the path goes back to the state before it and retries that step shorter, as a
    failed one (the foil bearing's R 15 mm, 0.7 N, 4 m/s: a jump 0.033 -> 0.31 of the speed
    accepted on a plateau, from which every step stalled down to 0.313)."""
    rejected = [] if rejected is None else rejected
    speed = scene.operation.tape_speed + scene.roller_speed
    state = compat.petsc_vec(problem.u).copy()
    done = start
    ratio, target = _first_try(done)
    steps, tangent, stall, before = [], None, True, None
    while True:
        problem.set_speed(target)
        try:
            steps.append(_step(problem, solver, state, rejected, tangent, done, target,
                               f"steady solve at {target:.4g} of the scene's speed",
                               rtol=None if target >= 1.0 and final else STEP_RTOL, stall=stall))
        except SolverError as err:
            if before is not None:  # back before the plateau's step, which counts as failed
                done, target = before.done, before.target
                rejected.append(steps.pop())
                before.state.copy(state)
                before.state.destroy()
                _restore(problem, state)
                _destroy(tangent)
                tangent, before = before.tangent, None  # that state's, as an ordinary retry keeps it
                log.info("  the step to %.4g of the speed, accepted on a plateau, undone too: "
                         "on from %.4g", target, done)
            if done == 0.0:
                target /= 4
            else:  # the ratio tried, which is less than ``ratio`` where the target was capped at 1
                ratio = (target / done) ** 0.5
                target = min(1.0, done * ratio)
            gave_up = target < MIN_SPEED or ratio < 1.01
            if gave_up and stall and done < FIRST_SPEED:
                stall = False
                log.info("  the speed path gave up at %.4g of the scene's speed; on from there "
                         "without the stall test (each try up to %d Newton iterations)", done,
                         STEP_MAX_IT)
                ratio, target = _first_try(done)
                continue
            if gave_up:
                exit_um = wrap_exit_size(problem.scene) * 1e6
                again = "" if stall else ", with the stall test and then without it"
                why = (f"speed continuation{at} stopped at Vt + Vr = {done * speed:.4g} m/s of "
                       f"{speed:.4g} m/s{again}: {err.diagnosis}")
                raise SolverError(
                    f"{why} Try a finer wrap exit, numerics.h_wrap_exit = {exit_um / 2:g} um (now "
                    f"{exit_um:g} um: at high speed and low tension the exit's pressure spike stops "
                    f"the ramp; the full width at 10 m/s and 0.1 N converges with 12.5 um and stalls "
                    f"with 25 um), a finer mesh at the land edges (numerics.h_land_edge) and the "
                    f"wrap lines, or -{solver.prefix}snes_monitor to watch it.", why,
                    finer_exit=True) from None
            continue
        _forget(before)
        before = None
        if steps[-1].reason_name == ON_PLATEAU:
            before, tangent = _Provisional(done, target, state.copy(), tangent), None
        compat.petsc_vec(problem.u).copy(state)
        done = target
        if done >= 1.0:
            break
        _destroy(tangent)
        tangent = solver.tangent(problem.set_speed, done)
        ratio = min(ratio**1.5, MAX_RATIO)
        target = min(1.0, done * ratio)
    _destroy(tangent)
    _forget(before)
    problem.sync()
    return steps


class _Provisional(NamedTuple):
    """What _speed keeps of the state before a step accepted on a plateau: its fraction
    ``done``, the step's ``target``, and the ``state`` and ``tangent`` at ``done``."""
    done: float
    target: float
    state: object
    tangent: object


def _forget(before: _Provisional | None) -> None:
    """Free the state and tangent that a provisional (plateau) step of _speed kept."""
    if before is not None:
        before.state.destroy()
        _destroy(before.tangent)


def _first_try(done: float) -> tuple[float, float]:
    """(ratio, target) of a ramp's first try from the converged fraction ``done``: FIRST_SPEED
    from rest, else up to MAX_RATIO times ``done``, capped at 1."""
    if done == 0.0:
        return MAX_RATIO, FIRST_SPEED
    ratio = min(MAX_RATIO, 1.0 / done)
    return ratio, min(1.0, done * ratio)


def _step(problem, solver, state, rejected: list, tangent, done: float, target: float,
          what: str, rtol: float | None, stall: bool = True) -> SolveInfo:
    """One continuation step to ``target`` (the parameter already set) from ``done``'s converged
    ``state``: from the prediction (_predict) where one is made, and if Newton fails from it, from
    the state alone (a prediction can lead Newton astray where the state alone converges: 4 of
    20 such retries over the single-land stress table and the Ch. 4 scenes), before the path
    shortens its step. A prediction that converges below vacuum is not retried from the state
    alone (none of 14 such retries there and on the default sizes times 0.707 reached a physical
    state: 10 went below vacuum too, 4 failed in Newton). Each failed try is in ``rejected``;
    the last one's SolverError is raised."""
    if _predict(problem, solver, tangent, done, target):
        try:
            return _try(problem, solver, state, rejected, what, rtol, stall)
        except BelowVacuum:
            raise
        except SolverError:
            pass  # _try has put the state back
    return _try(problem, solver, state, rejected, what, rtol, stall)


def _try(problem, solver, state, rejected: list, what: str, rtol: float | None,
         stall: bool = True) -> SolveInfo:
    """One continuation step from the problem's current state, the parameter already set: Newton
    (stopped early if it stalls), then the vacuum check (a state below vacuum is not on the
    physical branch). On a SolverError the try goes into ``rejected``, the converged ``state``
    is put back, and the error is raised again for the path to shorten its step."""
    start_try = time.perf_counter()
    try:
        info = solver.solve(what, max_it=STEP_MAX_IT, stall=stall, rtol=rtol,
                            accept=PLATEAU_ACCEPT if rtol == STEP_RTOL else 0.0)
        check_pressure(problem)
    except SolverError as err:
        rejected.append(_rejected(solver, start_try))
        _restore(problem, state)
        log.info("  undone (%s); a shorter step follows", err.diagnosis)
        raise
    return info


def _predict(problem, solver, tangent, done: float, target: float) -> bool:
    """The continuation's predictor, at the target's parameter: u += ln(target / done) t with t
    = du/d(ln parameter), the tangent at the last converged state (SteadySolver.tangent),
    unless the residual there is larger than at the state alone, which is then kept. True if
    the prediction was made. In the logarithm because the paths step
    geometrically: on the default scene's coarse level, the first speed jump 1/16 -> 1 took 5
    Newton iterations from the prediction and stalled from the state alone; linear in the
    speed fraction, the prediction overshoots and the jump fails as well."""
    if tangent is None:  # the first step, or no tangent (its linear solve failed)
        return False
    log_ratio = math.log(target / done)
    u = compat.petsc_vec(problem.u)
    alone = solver.residual_norm()
    u.axpy(log_ratio, tangent)
    problem.u.x.scatter_forward()
    if solver.residual_norm() <= alone:
        return True
    u.axpy(-log_ratio, tangent)
    problem.u.x.scatter_forward()
    return False


def _destroy(vec) -> None:
    if vec is not None:
        vec.destroy()


def _other_remedies(exit_m: float, floor_m: float, path_m: float) -> str:
    """The compliance path's advice beside a stiffer P0, from the envelope sample (runs/recorded/
    stress_test_random.txt). Its stop is often the wrap exit's pressure spike rather than the
    soft contact: halving the exit cells took a single-land cell from 13.7 kPa to its goal of
    590 Pa, a full width at 9.3 m/s from 100 kPa (no step at all) to its 30 kPa, another from
    75 to 2.1 kPa of 140 Pa, and the default full width at 100 Pa only from 32.7 to 21.7 kPa
    (the edge contact stops it there). On a 55 um land at 1 m/s it is the floored film where the
    tape rests on the asperities: 45.5 kPa of 35 kPa at 10 nm, converged at 40 nm. Or the paths
    at a thicker floor that then comes down (numerics.path_film_floor): the default full width at
    P0 = 100 Pa, which stops at 32.7 kPa, converges at a 40 nm floor from a 160 nm path (not from
    a 40 nm one: 1166 Pa), and a 3 um tape at 7.1 m/s (P0 420 Pa) at its 10 nm from a 40 nm path
    (tests/test_stress.py). Those are 4 and 16 times the larger of the two floors."""
    thick, grow = max(floor_m, path_m), PATH_FLOOR_GROWTH
    return (f", or a finer wrap exit (numerics.h_wrap_exit: this mesh's exit cells are "
            f"{exit_m * 1e6:g} um), where the exit's pressure spike can stop the path before the "
            f"soft contact does, or a larger air.film_floor (now {floor_m * 1e9:g} nm), where the "
            f"tape rests on the asperities (it moves the figures there: README, Film floor), or "
            f"run the paths at a thicker film floor that then comes down to the scene's at full "
            f"speed (numerics.path_film_floor = {grow * thick * 1e9:g} to {grow**2 * thick * 1e9:g} nm; "
            f"now {path_m * 1e9:g} nm)")


def _compliance(problem, solver, goal: float, rejected: list, final: bool = True) -> list[SolveInfo]:
    """At full speed, P0 from STIFF_COMPLIANCE down to ``goal`` [Pa] (_descend, steps of up to
    COMPLIANCE_RATIO). ``final`` False: the state at the goal is solved to STEP_RTOL too."""
    remedies = _other_remedies(wrap_exit_size(problem.scene), problem.scene.air.film_floor,
                               problem.scene.numerics.path_film_floor)

    def out_of_reach(done, err):
        # err's own advice (a finer mesh) does not hold here (finer land edges stop the path
        # sooner): its diagnosis, and the finer exit and the larger floor alone
        return (f"compliance continuation at full speed stopped at P0 = {done:.4g} Pa of {goal:.4g} "
                f"Pa: {err.diagnosis} Softer asperities than P0 = {done:.4g} Pa are out of reach of "
                f"this scene on this mesh (on the full width the outermost lands' edge contact, where "
                f"the air film sits at its floor, stops the path, and finer land edges stop it "
                f"sooner: README, stress test). Use a stiffer contact.compliance{remedies} "
                f"(-{solver.prefix}snes_monitor shows the Newton steps).")
    return _descend(problem, solver, problem.set_compliance, STIFF_COMPLIANCE, goal, COMPLIANCE_RATIO,
                    lambda value: f"P0 = {value:.4g} Pa", out_of_reach, rejected, final,
                    finer_exit=True, thicker_path=True)


def film_floor_path(problem, solver, goal: float, rejected: list, final: bool = True) -> list[SolveInfo]:
    """At full speed, the film floor from numerics.path_film_floor (FLOOR_START by default) down
    to ``goal`` [m] (_descend, steps of up to FLOOR_RATIO). ``final`` False: the state at the goal is solved to STEP_RTOL too."""
    def out_of_reach(done, err):
        return (f"film-floor continuation at full speed stopped at air.film_floor = {done * 1e9:.4g} "
                f"nm of {goal * 1e9:.4g} nm: {err.diagnosis} Floors below {done * 1e9:.4g} nm are "
                f"out of reach of this scene on this mesh: where the tape rests on the asperities "
                f"the floored film carries the flow past the contact spot, and the thinner it is the "
                f"deeper the suction there (README, Film floor). Use a larger air.film_floor "
                f"(-{solver.prefix}snes_monitor shows the Newton steps).")
    return _descend(problem, solver, problem.set_film_floor, problem.scene.numerics.path_film_floor,
                    goal, FLOOR_RATIO, lambda value: f"film floor = {value * 1e9:.4g} nm", out_of_reach, rejected, final)


def _descend(problem, solver, set_value, start: float, goal: float, max_ratio: float, label,
             out_of_reach, rejected: list, final: bool, finer_exit: bool = False,
             thicker_path: bool = False) -> list[SolveInfo]:
    """At full speed, a parameter (``set_value``) from ``start``, where the speed path ran, down to
    ``goal`` geometrically: steps of up to ``max_ratio``, a failed one (or one below vacuum) undone
    and retried with the square root of the ratio it tried; predicted in the parameter's logarithm
    like the speed path's steps (_step). ``label(value)`` names a step; a path that cannot go on
    raises OutOfReach with ``out_of_reach(done, err)`` (and ``finer_exit``, ``thicker_path``:
    SolverError's).
    ``final`` False: the state at the goal is solved to STEP_RTOL too."""
    state = compat.petsc_vec(problem.u).copy()
    done, ratio, steps = start, max_ratio, []
    tangent = solver.tangent(set_value, done)  # at full speed, just converged
    while done > goal:
        target = max(goal, done / ratio)
        set_value(target)
        try:
            steps.append(_step(problem, solver, state, rejected, tangent, done, target,
                               f"steady solve at {label(target)}",
                               rtol=None if target <= goal and final else STEP_RTOL))
        except SolverError as err:
            ratio = (done / target) ** 0.5  # the ratio tried (less than ``ratio`` at the goal)
            if ratio < 1.01:
                raise OutOfReach(out_of_reach(done, err), finer_exit=finer_exit,
                                 thicker_path=thicker_path) from None
            continue
        compat.petsc_vec(problem.u).copy(state)
        done = target
        ratio = min(ratio**1.5, max_ratio)
        _destroy(tangent)
        tangent = solver.tangent(set_value, done) if done > goal else None
    _destroy(tangent)
    problem.sync()
    return steps


def _rejected(solver, start_try: float) -> SolveInfo:
    """A failed continuation try: its reason, iterations and wall time (work done, though undone)."""
    snes = solver.snes
    return SolveInfo(False, snes.getConvergedReason(), "rejected continuation step",
                     snes.getIterationNumber(), snes.getLinearSolveIterations(),
                     time.perf_counter() - start_try, reused_jacobians=solver.reused)


def _restore(problem, state) -> None:
    """Put the last converged ``state`` back into the problem's unknown (and its w, p)."""
    state.copy(compat.petsc_vec(problem.u))
    problem.u.x.scatter_forward()
    problem.sync()


class BelowVacuum(SolverError):
    """A converged state whose air pressure falls to vacuum somewhere (check_pressure)."""


def check_pressure(problem) -> None:
    """Raise BelowVacuum if the converged air pressure falls to vacuum (p <= 0) anywhere: the
    density p / pa and the slip length lam_a pa / p have no meaning there, so the state is not
    a solution of the physics, however small its residual. Seen at the wrap exit, where the
    sub-ambient dip of an under-resolved exit grows into an oscillation (runs/recorded/flying_height.txt)."""
    low = metrics.air_pressure_extremes(problem)["min"]
    if low["p_Pa"] <= 0.0:
        x, y = low["point_m"]
        t = problem.domain.tags
        near = 0.1 * (t.wrap_end - t.wrap_start)
        at_exit = abs(x - t.wrap_end) < near
        where = (" at the wrap exit" if at_exit else
                 " at the wrap entry" if abs(x - t.wrap_start) < near else "")
        message = (
            f"the converged air pressure is {low['p_Pa']:.4g} Pa <= 0 at (x, y) = ({x * 1e3:.4g}, "
            f"{y * 1e3:.4g}) mm{where}: not a physical state (an unresolved pressure spike). Refine "
            f"the mesh along x there (numerics.h_wrap_exit = {wrap_exit_size(problem.scene) * 1e6:g} "
            f"um now, numerics.h_wrap_line at the entry; try half of it), or lower the speed or "
            f"raise the tension. Past a land where the tape rests on the asperities the suction "
            f"is set by the film floor (air.film_floor = {problem.scene.air.film_floor * 1e9:g} nm "
            f"now): a larger one lifts it, a change of the model (README, Film floor).")
        raise BelowVacuum(message, finer_exit=at_exit)
