"""Transient runs: an implicit, adaptive PETSc TS on the monolithic (w, p) system of TapeProblem.

Method: generalized-alpha for second-order systems (PETSc TSALPHA2; Chung & Hulbert, J. Appl.
Mech. 60 (1993) 371) on the residual F(t, U, U_t, U_tt) = steady residual of
:class:`~solver.problem.TapeProblem` + rhoA (w_tt + 2 V w_xt) + the Reynolds squeeze term
12 mu d(rho h)/dt (:meth:`TapeProblem.transient_residual`; the transport term rhoA V^2 w_xx is
already in the steady effective tension). Why this one rather than BDF2 on (w, w_t, p):

* the tape is a hyperbolic structure (tension waves, 5 kHz first mode on the Table 4.1 span):
  generalized-alpha is second order, unconditionally stable, and its high-frequency damping is
  one parameter (rho_inf, ``-transient_ts_alpha_radius``, default 0.5) with third-order small
  damping of the resolved modes, where BDF2 damps resolved vibration more (its damping cannot
  be tuned);
* it works on the steady (w, p) space and Jacobian pattern as they are: no extra velocity field
  (BDF2 as a first-order system needs (w, w_t, p), 1.7x the unknowns of the LU factorisation,
  and new boundary conditions for w_t);
* PETSc starts it by itself (two backward-Euler half steps of the first step give U_tt(0),
  with an O(dt_1) error: keep the first step short, as ``transient.dt_initial`` = 10 ns does,
  or the method is first order; tests/test_transient.py) and estimates its local error by
  backward differences, so TSAdapt works from the first step.

The pressure has only a first time derivative (compressible film) or none (incompressible): the
Newmark relations then carry p_tt as an auxiliary variable. For m p_t + k p = 0 we computed the
spectral radius of this scheme: exp(-k dt / m) for resolved steps and rho_inf in the stiff limit,
so rho_inf must stay below 1 (at rho_inf = 1 a spurious mode of modulus 1 persists at every
step size). rho_inf = 0.5 damps the stiff contact and film modes by half per step.

Each step's Newton assembles the Jacobian as the steady solver does: the plate's bending part
once (it is linear and has no rates), the rest at every Newton iteration, and none at a chord
step (``numerics.jacobian_reuse``, :mod:`solver.nonlinear`'s rule, within one step: its shifts
do not change), where the factorisation of an earlier iteration of the same step is reused.

Defaults are in ``TS_DEFAULTS``; any of them, and any other TS/SNES/KSP option, can be given on
the command line under the prefix ``transient_`` (``-transient_ts_monitor``,
``-transient_ts_adapt_type none``, ``-transient_ts_rtol 1e-5``). The run stops at a steady state
(max|U_t| / max|U| of the scaled unknowns below ``transient.steady_tolerance`` [1/s] on
``STEADY_STEPS`` consecutive steps, counted once the speed and tension schedules have reached
their last point) or at ``transient.final_time``; a TS that fails raises
:class:`~solver.nonlinear.SolverError` with PETSc's reason, the time reached and what to try.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from dolfinx import fem
from dolfinx.fem import petsc as fem_petsc
from petsc4py import PETSc

from solver import compat
from solver.nonlinear import (NEWTON_DEFAULTS, REUSE_KEEP, SolverError, holding_default_options,
                              lift, reason_name, release_default_options)
from solver.problem import jacobian_parts
from solver.scene import Transient, schedule_value
from solver.sparsity import jacobian_matrix

PREFIX = "transient_"
TS_DEFAULTS = {
    "ts_type": "alpha2",
    "ts_alpha_radius": 0.5,
    "ts_adapt_type": "basic",
    "ts_rtol": 1e-3,          # local error per step, relative to the scaled unknowns (w in um,
    "ts_atol": 1e-3,          # p in BWP): 1 nm and 1e-3 BWP absolute
    "ts_max_snes_failures": -1,   # a failed Newton solve rejects the step and shortens it
    "ts_max_reject": 50,
    "ts_exact_final_time": "matchstep",
    **{k: v for k, v in NEWTON_DEFAULTS.items() if not k.startswith("snes_")},
    "snes_type": "newtonls",
    "snes_linesearch_type": "basic",
    "snes_rtol": 1e-8,
    "snes_atol": 1e-30,
    "snes_stol": 1e-10,       # relative Newton step: catches round-off stalls near steady state
    "snes_max_it": 12,
}
STEADY_STEPS = 3  # consecutive steps below the steady tolerance
# A step's Newton has also converged once its residual norm is below PATH_RTOL times the path's
# scale: the residual at the start state with the schedules' largest speed and tension (what the
# whole change must remove), or the largest initial residual norm of an accepted step if larger
# (-transient_path_rtol; 0: snes_rtol alone). A good prediction starts a step at 1e-3 of that
# scale or less, so snes_rtol = 1e-8 of the step's start asks for 1e-11 of the scale or less, and
# near the contact's and the film's switches Newton stalls above it, fails and shortens the step
# (the full width from rest: 7 of its 13 Newton failures were plateaus at 1e-11-5e-11 after
# starts of 1e-7). With 1e-6 (measured, tests/test_chord.py and README "Transient runs"): 1 Newton
# failure instead of 13 there and 159 s instead of 396 s; on fixed steps, the states within
# 2.2e-5 of max|u| (0.26 nm of w after 50 steps, against the TS's atol of 1 nm) and the traction
# history within 7e-6 of the strict Newton's.
PATH_RTOL = 1e-6
RESTART_STEP = 1e-4  # first step after a restart, as a fraction of the checkpoint's step
# the options the transient solver reads itself, under its prefix, with their defaults
OWN_OPTIONS = {"pressure_in_error": False, "predictor": True, "path_rtol": PATH_RTOL}


def own_options(prefix: str) -> dict:
    """OWN_OPTIONS as given under ``prefix`` (a bool default reads a bool, a number a real;
    PETSc.Error where the given text is neither)."""
    opts = PETSc.Options()
    read = {name: opts.getBool if isinstance(default, bool) else opts.getReal
            for name, default in OWN_OPTIONS.items()}
    return {name: read[name](prefix + name, default) for name, default in OWN_OPTIONS.items()}


@dataclass
class TransientInfo:
    """What a transient run did (times in s)."""
    converged: bool
    steady: bool
    reason: int
    reason_name: str
    time_s: float
    steps: int
    rejected_steps: int
    snes_failures: int
    newton_iterations: int
    linear_iterations: int
    dt_smallest_s: float
    dt_largest_s: float
    rate_per_s: float
    wall_time_s: float
    predicted_starts: int = 0  # Newton solves started from the prediction X0 + dt V0
    reused_jacobians: int = 0  # Newton steps that reused a factorisation (chord steps)


def set_next_step(ts: PETSc.TS, dt: float) -> None:
    """Set the next step [s] from a post-step hook, clipped at the final time: PETSc 3.22 clips
    the step to the final time before the hook runs (and stops with "bad hmax" on a step past
    it), 3.18 after."""
    remaining = ts.getMaxTime() - ts.getTime()
    if remaining > 0:
        ts.setTimeStep(min(dt, remaining))


class TransientSolver:
    """TSALPHA2 on a TapeProblem. ``observer(solver, t)`` is called after every accepted step
    (and once at the start) on every rank; the state is then in ``problem.u`` (synced) and
    ``u_t``."""

    def __init__(self, problem, settings: Transient, prefix: str = PREFIX,
                 observer: Callable | None = None, reuse: float | None = None):
        """``reuse``: the chord steps' start (None: the scene's numerics.jacobian_reuse)."""
        self.problem, self.settings, self.prefix, self.observer = problem, settings, prefix, observer
        own = own_options(prefix)
        self.pressure_in_error, self.predict = own["pressure_in_error"], own["predictor"]
        self.path_rtol = own["path_rtol"]
        # held before any PETSc object is made: refused if a live solver under the prefix asks
        # for other step bounds (the database holds one value a name, solver.nonlinear), and
        # given back if the rest of the constructor fails
        defaults = dict(TS_DEFAULTS, ts_adapt_dt_min=settings.dt_min,
                        ts_adapt_dt_max=settings.dt_max)
        with holding_default_options(prefix, defaults):
            self._scale, self._start_norm = 0.0, 0.0  # the path's scale; this solve's first norm
            self.predictions = [0, 0]  # Newton starts from the prediction / from TS's own guess
            W, mesh = problem.W, problem.domain.mesh
            self.u_t, self.u_tt = fem.Function(W), fem.Function(W)
            self.shift_v = fem.Constant(mesh, PETSc.ScalarType(0.0))
            self.shift_a = fem.Constant(mesh, PETSc.ScalarType(0.0))
            bending, rest = problem.transient_residual_parts(self.u_t, self.u_tt)
            self.F = fem.form(bending + rest)
            # As in SteadySolver: the plate's bending Jacobian is linear in w and has no rates, so
            # it is assembled once (again when its constants change) and added to the rest.
            rates = ((self.u_t, self.shift_v), (self.u_tt, self.shift_a))
            self.J_bending, self.J_state = jacobian_parts(bending, rest, problem.u, rates=rates)
            self.b = fem_petsc.create_vector(self.F)
            self.B = jacobian_matrix(problem)  # the couplings J can fill (solver.sparsity)
            self.A, self._bending_key = self.B.duplicate(), None
            self._reuse = problem.scene.numerics.jacobian_reuse if reuse is None else reuse
            self._history: list[float] = []  # residual norms of the current Newton solve
            self._chord, self.reused = False, 0
            self.X, self.V, self._offset = (self.b.duplicate() for _ in range(3))
            self._guess, self._guess_f = self.b.duplicate(), self.b.duplicate()
            self.t0, self.dt0, self._resume_dt = 0.0, settings.dt_initial, None
            self.ts = self._make_ts(problem.domain.comm)
            self._steady_count, self.rate = 0, np.inf
            self.dt_range = [np.inf, 0.0]
        self._released = False

    def _make_ts(self, comm) -> PETSc.TS:
        s = self.settings
        ts = PETSc.TS().create(comm)
        ts.setOptionsPrefix(self.prefix)
        ts.setI2Function(self._residual, self.b)
        ts.setI2Jacobian(self._jacobian, self.A, self.A)
        ts.setMaxTime(s.final_time)
        ts.setMaxSteps(10**8)
        ts.setErrorIfStepFails(False)
        ts.setPostStep(self._post_step)
        ts.setFromOptions()
        ts.getSNES().setMonitor(self._monitor)
        self._atol = ts.getSNES().getTolerances()[1]  # snes_atol, below the path's bound
        if self.predict:
            ts.getSNES().setInitialGuess(self._initial_guess)
        if self.problem.with_air and not self.pressure_in_error:
            ts.setTolerances(*self._structural_tolerances(ts))
        return ts

    def _structural_tolerances(self, ts) -> tuple[PETSc.Vec, PETSc.Vec]:
        """(rtol, atol) vectors: the TS tolerances on the deflection dofs, none on the pressure
        (so the pressure's auxiliary second derivative, a damped spurious Newmark mode for a
        first-order equation, does not drive the step size)."""
        rtol, atol = ts.getTolerances()
        rvec, avec = self.b.duplicate(), self.b.duplicate()
        rvec.set(rtol)
        avec.set(atol)
        n = self.problem.W.dofmap.index_map.size_local * self.problem.W.dofmap.index_map_bs
        p_owned = np.asarray(self.problem.p_map)
        p_owned = p_owned[p_owned < n]
        rvec.array[p_owned] = 0.0
        avec.array[p_owned] = 1e30
        return rvec, avec

    # -- state ----------------------------------------------------------------------------
    def set_state(self, u: np.ndarray | None = None, u_t: np.ndarray | None = None,
                  t: float = 0.0, dt: float | None = None) -> None:
        """Start from local arrays (owned + ghost values on W) of U and U_t at time t [s];
        None: rest (w = 0, w_t = 0, p = pa). ``dt`` (a restart's last step [s]): the run goes on
        with it after a first step of RESTART_STEP dt (PETSc re-derives U_tt from two
        backward-Euler half steps of the first step, an O(dt) error; a short one keeps the
        restarted run second order); None: the first step is transient.dt_initial."""
        for f, values in ((self.problem.u, u), (self.u_t, u_t)):
            f.x.array[:] = 0.0 if values is None else values
            f.x.scatter_forward()
        self.problem.sync()
        s = self.settings
        self.t0, self.dt0, self._resume_dt = t, s.dt_initial, None
        if dt is not None:
            self.dt0, self._resume_dt = max(RESTART_STEP * dt, s.dt_min), dt

    def _load(self, x, f: fem.Function) -> None:
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        x.copy(compat.petsc_vec(f))
        f.x.scatter_forward()

    def _set_time(self, t: float) -> None:
        s, p = self.settings, self.problem
        p.set_tension(schedule_value(s.tension_points, t))
        p.set_speed(schedule_value(s.speed_points, t))

    # -- PETSc callbacks ------------------------------------------------------------------
    def _residual(self, ts, t, x, xdot, xddot, b):
        self._set_time(t)
        self._assemble_residual(x, xdot, xddot, b)

    def _assemble_residual(self, x, xdot, xddot, b) -> None:
        for vec, f in ((x, self.problem.u), (xdot, self.u_t), (xddot, self.u_tt)):
            self._load(vec, f)
        bcs = self.problem.bcs
        with b.localForm() as b_local:
            b_local.set(0.0)
        fem_petsc.assemble_vector(b, self.F)
        lift(b, (self.J_state, self.J_bending), bcs, x, self._offset)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem_petsc.set_bc(b, bcs, x, -1.0)

    def _monitor(self, snes, it, fnorm) -> None:
        """Record this solve's residual norms (for the chord steps) and, at its start, set its
        absolute tolerance to PATH_RTOL times the path's scale (SNES's atol is read at every
        convergence test, this one's included)."""
        if it == 0:
            self._history, self._chord, self._start_norm = [], False, fnorm
            snes.setTolerances(atol=max(self.path_rtol * self._scale, self._atol))
        self._history.append(fnorm)

    def _jacobian(self, ts, t, x, xdot, xddot, shift_v, shift_a, A, P):
        """The Jacobian into ``A``, or, as SteadySolver's chord steps (numerics.jacobian_reuse),
        ``A`` left as it is after a Newton step of this solve that cut the residual norm
        1 / jacobian_reuse times, and after each chord step that cut it 1 / REUSE_KEEP times:
        the PC then keeps its factorisation. Within one TS step the shifts do not change."""
        h = self._history
        self._chord = (self._reuse > 0 and len(h) >= 2
                       and h[-1] <= (REUSE_KEEP if self._chord else self._reuse) * h[-2])
        if self._chord:
            self.reused += 1
            return
        self._set_time(t)
        for vec, f in ((x, self.problem.u), (xdot, self.u_t), (xddot, self.u_tt)):
            self._load(vec, f)
        self.shift_v.value, self.shift_a.value = shift_v, shift_a
        A.zeroEntries()
        fem_petsc.assemble_matrix(A, self.J_state, self.problem.bcs)
        A.assemble()
        A.axpy(1.0, self._bending_matrix(), structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)

    def _bending_matrix(self) -> PETSc.Mat:
        """The bending Jacobian (zero diagonal on the Dirichlet rows), assembled again only when
        its constants changed."""
        key = self.problem.bending_constants()
        if key != self._bending_key:
            self.B.zeroEntries()
            fem_petsc.assemble_matrix(self.B, self.J_bending, self.problem.bcs, diagonal=0.0)
            self.B.assemble()
            self._bending_key = key
        return self.B

    def _initial_guess(self, snes, x) -> None:
        """Newton's start for a step: the last accepted state moved along its rate,
        X0 + dt V0, where its residual is below that of TS's own guess in ``x`` (X0, which
        TSALPHA2 takes as it is; in a restart's second half step the first one's state).
        From 0.24 of the speed on, the full width's fastest pressure change sits past the
        wrap exit (runs/recorded/benchmark_transient.txt), and starting each step where the
        state stood made Newton fail there and the TS shorten the step."""
        ts = self.ts
        x0, v0 = ts.getSolution2()
        self._guess.waxpy(ts.getTimeStep(), v0, x0)
        snes.computeFunction(x, self._guess_f)
        own = self._guess_f.norm()
        snes.computeFunction(self._guess, self._guess_f)
        better = self._guess_f.norm() < own
        if better:
            self._guess.copy(x)
        self.predictions[0 if better else 1] += 1

    def _start_scale(self) -> float:
        """||F|| at the start state with the schedules' largest speed and tension fractions
        (no acceleration): the residual that the run's change of state must remove, the path's
        scale for PATH_RTOL (a run that starts at rest and ramps the speed up: the full
        start-up's; one that starts at its steady state: about zero, so snes_rtol decides)."""
        s, p = self.settings, self.problem
        p.set_tension(max((v for _, v in s.tension_points), default=1.0))
        p.set_speed(max((v for _, v in s.speed_points), default=1.0))
        self._guess.set(0.0)
        self._assemble_residual(self.X, self.V, self._guess, self._guess_f)
        return self._guess_f.norm()

    def _post_step(self, ts) -> None:
        """After an accepted step: the step's range, the state published, the observer, and
        the steady test, which counts only once both schedules have reached their last point
        (before, a state at rest or on a plateau is steady only until the schedule moves on).
        PETSc calls it after a failed step too (the last accepted state, the reason < 0):
        nothing to record then, and the failure must stand."""
        if ts.getConvergedReason() < 0:
            return
        self._scale = max(self._scale, self._start_norm)
        t = ts.getTime()
        dt = t - ts.getPrevTime()
        self.dt_range = [min(self.dt_range[0], dt), max(self.dt_range[1], dt)]
        if self._resume_dt is not None:
            set_next_step(ts, min(self._resume_dt, self.settings.dt_max))
            self._resume_dt = None
        x, v = ts.getSolution2()
        self._publish(x, v, t)
        scale = x.norm(PETSc.NormType.NORM_INFINITY)
        self.rate = v.norm(PETSc.NormType.NORM_INFINITY) / max(scale, 1e-300)
        settled = t >= self.schedule_end * (1 - 1e-12)
        self._steady_count = (self._steady_count + 1
                              if settled and self.rate < self.settings.steady_tolerance else 0)
        if self.observer is not None:
            self.observer(self, t)
        if self._steady_count >= STEADY_STEPS:
            ts.setConvergedReason(PETSc.TS.ConvergedReason.CONVERGED_USER)

    @property
    def schedule_end(self) -> float:
        """The last time point of the speed and tension schedules [s] (0 without any)."""
        s = self.settings
        return max((t for t, _ in s.speed_points + s.tension_points), default=0.0)

    def _publish(self, x, v, t: float) -> None:
        """Put the accepted state into problem.u (synced), u_t, and the schedules at t."""
        self._set_time(t)
        self._load(x, self.problem.u)
        self._load(v, self.u_t)
        self.problem.sync()

    def destroy(self) -> None:
        """Free the PETSc objects now (the TS holds this solver's callbacks, a reference cycle)
        and, with the last solver under its prefix, the defaults it put into the options
        database (the user's own options stay; solver.nonlinear.hold_default_options)."""
        for obj in (self.ts, self.A, self.B, self.b, self.X, self.V, self._offset, self._guess,
                    self._guess_f):
            obj.destroy()
        if not self._released:
            self._released = True
            release_default_options(self.prefix)

    # -- run ------------------------------------------------------------------------------
    def solve(self) -> TransientInfo:
        """Integrate from the current state to a steady state or the final time."""
        ts = self.ts
        compat.petsc_vec(self.problem.u).copy(self.X)
        compat.petsc_vec(self.u_t).copy(self.V)
        ts.setTime(self.t0)
        ts.setTimeStep(self.dt0)
        ts.setStepNumber(0)
        ts.setSolution2(self.X, self.V)
        self.reused = 0
        self._scale = max(self._scale, self._start_scale())
        self._set_time(self.t0)
        if self.observer is not None:
            self.observer(self, self.t0)
        start = time.perf_counter()
        if self.t0 < self.settings.final_time:
            ts.solve(self.X)
        wall = time.perf_counter() - start
        x, v = ts.getSolution2()
        self._publish(x, v, ts.getTime())
        return self._info(wall)

    def _info(self, wall: float) -> TransientInfo:
        ts = self.ts
        reason = ts.getConvergedReason()
        steady = reason == PETSc.TS.ConvergedReason.CONVERGED_USER
        info = TransientInfo(reason >= 0, steady, reason, reason_name(reason, PETSc.TS), ts.getTime(),
                             ts.getStepNumber(), ts.getStepRejections(), ts.getSNESFailures(),
                             ts.getSNESIterations(), ts.getKSPIterations(),
                             float(self.dt_range[0]), float(self.dt_range[1]), float(self.rate), wall,
                             self.predictions[0], self.reused)
        if not info.converged:
            raise SolverError(
                f"transient run failed: TS reason {reason} ({info.reason_name}) at t = "
                f"{info.time_s:.6g} s after {info.steps} steps ({info.rejected_steps} rejected, "
                f"{info.snes_failures} Newton failures, last dt = {ts.getTimeStep():.3g} s). Try "
                f"-{self.prefix}ts_monitor -{self.prefix}snes_converged_reason to watch it, a smaller "
                f"transient.dt_initial or transient.dt_min, more damping "
                f"(-{self.prefix}ts_alpha_radius 0.2), more rejections (-{self.prefix}ts_max_reject), "
                f"or restart from the last checkpoint (transient.initial_state).")
        return info
