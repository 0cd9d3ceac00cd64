"""PETSc SNES for the steady problem: options prefix, defaults, failure reporting.

Defaults live in one dict per solver kind; anything given on the command line under the prefix
(``-steady_snes_monitor``, ``-steady_ksp_type gmres`` ...) overrides them.
"""
from __future__ import annotations

import collections
import logging
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from dolfinx.fem import petsc as fem_petsc
from petsc4py import PETSc

from solver import compat
from solver.scene import Numerics
from solver.sparsity import jacobian_matrix

# Progress of the solves (each Newton solve's label, reason, iterations and time): INFO records
# on every rank; a run script shows them by a handler on rank 0 (runs/run_full_width.progress)
log = logging.getLogger("groovefoil")

PREFIX = "steady_"
NEWTON_DEFAULTS = {
    "snes_type": "newtonls",
    "snes_linesearch_type": "bt",
    "snes_rtol": 1e-9,
    "snes_atol": 1e-30,
    "snes_stol": 1e-12,
    "snes_max_it": 50,
    # solver.reduced.DropDiagonalRows drops the rows that hold only a diagonal entry (the
    # Dirichlet dofs: the known groove and edge pressures, the supports) with their columns and
    # factorises the rest with MUMPS: the mixed space's pattern couples every pressure dof to w,
    # so LU on the full matrix pays for the known pressures too. It is PCREDISTRIBUTE without
    # the rebalancing of rows over the ranks, whose submatrix extraction took 0.13 s a Newton
    # step on the default scene on 2 ranks (docs/performance.md).
    "ksp_type": "preonly",
    "pc_type": "python",
    "pc_python_type": "solver.reduced.DropDiagonalRows",
    "reduced_ksp_type": "preonly",
    "reduced_pc_type": "lu",
    "reduced_pc_factor_mat_solver_type": "mumps",
    # No MUMPS scaling (ICNTL(8) = 0) instead of its choice for these matrices, the iterative row
    # and column scaling (7), which it redoes at every numeric factorisation and which scales
    # worse over ranks than the factorisation (0.1 s of each 0.6 s factorisation of the default
    # mesh on 2 ranks). The unknowns are scaled already (solver.problem's docstring). Default job,
    # 5 alternating rounds: 10.63 -> 10.13 s on 2 ranks; the stress tables and the Ch. 4 figures
    # as before (docs/performance.md, Linear solvers). MUMPS's diagonal scaling (1) is not offered
    # for a matrix distributed over ranks: it uses none there.
    "reduced_mat_mumps_icntl_8": 0,
}
VI_DEFAULTS = {**{k: v for k, v in NEWTON_DEFAULTS.items()
                  if not k.startswith(("reduced_", "pc_python_"))},
               "snes_type": "vinewtonrsls", "snes_linesearch_type": "basic",
               "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}
VI_PREFIX = "rigid_"
# The dry contact at rest (the deflection alone: every path starts with it, and a scene at rest
# is nothing else) has a symmetric Jacobian (plate, membrane, contact stiffness; the supports'
# rows and columns eliminated): MUMPS LDL^T, 3.9e9 operations per factorisation on the
# sequencing's coarse mesh, against 1.8e10 for the LU of the (w, p) system it replaced there.
DRY_PREFIX = "dry_"
DRY_DEFAULTS = {**NEWTON_DEFAULTS, "reduced_pc_type": "cholesky"}


# A continuation step whose residual norm fell by less than STALL_FACTOR over STALL_WINDOW Newton
# iterations is stopped (SNES reason DIVERGED_DTOL) and retried closer: such a step creeps under
# a line search that cuts the step to a few percent (seen at the wrap entry's land corners with
# 5 um edges, 3.45e-5 -> 3.45e-5 over ten iterations) and the rest of its STEP_MAX_IT
# iterations would be lost anyway.
STALL_WINDOW = 3
STALL_FACTOR = 0.5
STALLED = PETSc.SNES.ConvergedReason.DIVERGED_DTOL
# A solve that starts where the residual norm is already at most the solver's own rtol (the
# path's final tolerance, numerics.rtol) times the largest initial norm of its earlier converged
# solves (the path's scale: the continuation steps share one solver) has converged before any
# Newton step: the state would pass the final solve's test against the path's scale, and its own
# initial norm is rounding, which no relative tolerance can be met against. A compliance step of
# a tape that does not touch the lands (P0 changes nothing) started at 5.3e-17, crept to 4.8e-17
# and stalled; the path shrank the step to nothing and gave up (runs/recorded/
# stress_test_part10.txt). A stall below the same bound is convergence too; a stall on a plateau
# above it (the full width's soft asperities at 2e-10) is still a stall. (PETSc's code
# CONVERGED_FNORM_ABS; reported as CONVERGED_ON_PATH.)
CONVERGED_ON_PATH = PETSc.SNES.ConvergedReason.CONVERGED_FNORM_ABS
ON_PATH, ON_PLATEAU = "CONVERGED_ON_PATH", "CONVERGED_ON_PLATEAU"  # the names they are reported by
# A loose solve (an intermediate state, a starting point: ``accept`` > 0) that stalls on a
# plateau at most ``accept`` times its initial residual norm is taken as converged there
# (PETSc's code CONVERGED_ITS, reported as CONVERGED_ON_PLATEAU): Newton has found the state that plateau stands for, and what
# follows solves from it. On (500, 300) um at 0.707 of the default sizes the coarse level's full
# speed plateaus at 6e-9 - 1.5e-8 from 1e-5 - 2e-4 (its STEP_RTOL target: 1e-10 - 2e-9); retried
# closer every time, the path gave up at 0.95 of the speed and the direct path took 116 s.
PLATEAU = PETSc.SNES.ConvergedReason.CONVERGED_ITS
TANGENT_EPS = 1e-6  # relative step of the forward difference of the residual in a parameter
# Chord steps (numerics.jacobian_reuse, default REUSE_START): a Newton step whose residual norm
# fell by at least a factor 1 / REUSE_START makes the next step reuse its Jacobian's
# factorisation instead of assembling and factorising a new one, and the reuse goes on while each
# chord step still cuts the norm by 1 / REUSE_KEEP; the step after the first that does not gets a
# new Jacobian. Near the solution a chord step with the Jacobian of iterate j contracts the
# residual by about C |u_j - u*| (Newton: r_{k+1} ~ C r_k^2), so a factor 1 / REUSE_START from
# iterate j promises a chord rate of that order; a chord step costs a residual and a triangular
# solve, a tenth of a factorisation. The convergence test stays the residual's: the answer is as
# converged as with Newton steps alone. REUSE_KEEP is well below STALL_FACTOR ** (1 /
# STALL_WINDOW), so chord steps never look like a stall. The default scene's final Newton on the
# fine mesh: 4 steps and 4 factorisations -> 6 steps and 2 (docs/performance.md).
REUSE_START = 1e-2
REUSE_KEEP = 0.1


class SolverError(RuntimeError):
    """A nonlinear solve that did not converge (the message says why and what to try).

    ``diagnosis`` is the why alone, for a caller that gives its own advice (default: the
    whole message). ``finer_exit``: a failure that finer wrap-exit cells have been seen to cure
    (the speed and compliance paths' give-ups, a state below vacuum at the wrap exit), which
    solver.pipeline.solve_steady retries on a mesh with them (numerics.exit_refinements).
    ``thicker_path``: a failure that paths at a thicker film floor have been seen to cure (the
    compliance path's give-up), retried so (numerics.path_floor_retries)."""

    def __init__(self, message: str, diagnosis: str | None = None, finer_exit: bool = False,
                 thicker_path: bool = False):
        super().__init__(message)
        self.diagnosis = message if diagnosis is None else diagnosis
        self.finer_exit = finer_exit
        self.thicker_path = thicker_path


class OutOfReach(SolverError):
    """A continuation that gave up short of the scene's value of a parameter: the scene lies
    beyond what the path reaches (on a finer mesh, too, where that was measured)."""


@dataclass
class SolveInfo:
    converged: bool
    reason: int
    reason_name: str
    newton_iterations: int
    linear_iterations: int
    wall_time_s: float
    continuation_steps: int = 0
    rejected_steps: int = 0  # continuation tries undone; their iterations and time are counted
    coarse_newton_iterations: int = 0  # of them on a coarse mesh first (solver.sequencing)
    reused_jacobians: int = 0  # Newton steps that reused a factorisation (chord steps)


def reason_name(reason: int, kind=PETSc.SNES) -> str:
    """The name of a converged reason of ``kind`` (PETSc.SNES, PETSc.KSP or PETSc.TS)."""
    names = {v: k for k, v in vars(kind.ConvergedReason).items() if isinstance(v, int)}
    return names.get(reason, str(reason))


def set_default_options(prefix: str, defaults: dict) -> list[str]:
    """Put ``defaults`` into the PETSc options database unless the user already set them;
    the keys put there."""
    opts, put = PETSc.Options(), []
    for key, value in defaults.items():
        if not opts.hasName(prefix + key):
            opts[prefix + key] = value
            put.append(key)
    return put


# The defaults that a prefix's live solvers (SteadySolver, TransientSolver) put into the options
# database, and how many of them live: the last one's destroy() takes those defaults out again
# (the user's own options stay). So the database does not fill with every prefix a process makes
# (PETSc 3.18 holds 512 options; the test suite reached that), and a later solver under the same
# prefix gets its own defaults (its rtol, its step bounds) instead of the last one's.
_HELD_DEFAULTS: dict[str, list] = {}
# How many solvers each prefix has had in this process: an option under a prefix no solver was
# made for reached nothing, which solver.petsc_check.unmade_options tells after a run.
MADE: collections.Counter = collections.Counter()


def hold_default_options(prefix: str, defaults: dict) -> None:
    """set_default_options for one more live solver under ``prefix`` (none if one lives).

    The options database holds one value a name, so solvers that live at the same time under
    one prefix must ask for the same defaults: a second one that asks for others (another rtol,
    another kind) is a ValueError naming the option, not a solver that quietly reads the first
    one's. The user's own options are not compared: they are what every solver there reads."""
    held = _HELD_DEFAULTS.get(prefix)
    if held is None:
        _HELD_DEFAULTS[prefix] = [set_default_options(prefix, defaults), 1]
        return
    opts = PETSc.Options()
    # a list, not a set: every rank names the same option first
    for key in [*defaults, *(k for k in held[0] if k not in defaults)]:
        if key not in held[0] and opts.hasName(prefix + key):
            continue  # the user's own option: every solver under the prefix reads it
        wanted = _option_text(defaults[key]) if key in defaults else "(no default)"
        theirs = opts.getString(prefix + key) if key in held[0] else "(not set)"
        if wanted != theirs:
            raise ValueError(f"-{prefix}{key}: a solver under the prefix {prefix!r} asks for "
                             f"{wanted!r} while another one there, still live, put {theirs!r}; "
                             f"give it its own prefix or destroy() the other first")
    held[1] += 1


def _option_text(value) -> str:
    """``value`` as PETSc's options database stores it (petsc4py's conversion)."""
    return ("true" if value else "false") if isinstance(value, bool) else str(value)


def release_default_options(prefix: str) -> None:
    """One solver under ``prefix`` is gone; the last takes the defaults out."""
    held = _HELD_DEFAULTS.get(prefix)
    if held is None:
        return
    held[1] -= 1
    if held[1] == 0:
        opts = PETSc.Options()
        for key in held[0]:
            opts.delValue(prefix + key)
        del _HELD_DEFAULTS[prefix]


@contextmanager
def holding_default_options(prefix: str, defaults: dict):
    """hold_default_options for a solver's constructor, the block being the rest of it: if the
    block raises (a form that fails to compile, a matrix that cannot be made), the hold is given
    back, so that a solver that never came to be does not keep its defaults in the database."""
    hold_default_options(prefix, defaults)
    try:
        yield
    except BaseException:
        release_default_options(prefix)
        raise
    MADE[prefix] += 1


def lift(b, jacobians, bcs, x, work) -> None:
    """Newton's lifting of the Dirichlet values into the residual ``b``: b += J (g - x) over the
    Dirichlet columns, for each Jacobian form in ``jacobians``. It is zero, and skipped, when
    ``x`` already takes the values g there (every iterate after the first, and every start that
    honours the BCs): on the default scene the lifting visits every groove cell (their pressures
    are all Dirichlet dofs) and cost as much as a third of a matrix assembly per residual.
    ``work`` is a vector of b's layout."""
    with work.localForm() as local:
        local.set(0.0)
    fem_petsc.set_bc(work, bcs, x, 1.0)  # g - x on the owned Dirichlet rows, 0 elsewhere
    if work.norm(PETSc.NormType.NORM_INFINITY) == 0.0:
        return
    for a in jacobians:
        fem_petsc.apply_lifting(b, [a], [bcs], [x], -1.0)


class SteadySolver:
    """Newton (or, with ``vi``, VI Newton) on a problem with ``residual``, ``jacobian``, ``bcs``,
    unknown ``w`` and, for a VI, ``bounds(vec)``."""

    def __init__(self, problem, rtol: float = 1e-9, max_it: int = 50, prefix: str = PREFIX,
                 vi: bool = False, symmetric: bool = False, reuse: float = REUSE_START):
        """``symmetric``: the Jacobian is symmetric (the dry contact: DRY_DEFAULTS, LDL^T);
        ``reuse``: the chord steps' REUSE_START (0: none; never for a VI, whose active set
        changes)."""
        self.problem, self.prefix = problem, prefix
        comm = problem.domain.comm
        kind = VI_DEFAULTS if vi else DRY_DEFAULTS if symmetric else NEWTON_DEFAULTS
        with holding_default_options(prefix, dict(kind, snes_rtol=rtol, snes_max_it=max_it)):
            self.b = fem_petsc.create_vector(problem.residual)
            self.B = jacobian_matrix(problem)  # the couplings the Jacobian can fill (sparsity)
            self._bending_key = None
            self.A = self._bending_matrix().duplicate()  # the same structure, for the sum
            if symmetric:
                for option in (PETSc.Mat.Option.SYMMETRIC, PETSc.Mat.Option.SYMMETRY_ETERNAL):
                    self.A.setOption(option, True)
            self.x = self.b.duplicate()
            self._offset = self.b.duplicate()
            self._state = self.b.duplicate()  # the problem's state, for residual_norm
            snes = PETSc.SNES().create(comm)
            snes.setOptionsPrefix(prefix)
            snes.setFunction(self._F, self.b)
            snes.setJacobian(self._J, self.A)
            if vi:
                snes.setType("vinewtonrsls")
                snes.setVariableBounds(*problem.bounds(self.x))
            snes.setFromOptions()
            self.snes = snes
            self._history: list[float] = []
            self._stall, self._accept = False, 0.0
            self._scale = 0.0  # the largest initial residual norm of the converged solves so far
            self._reuse = 0.0 if vi else reuse
            self._chord = False  # the last step reused a factorisation
            self._verdict = None  # the name of this solver's own convergence test that passed
            self.reused = 0  # steps of the current (or last) solve that reused a factorisation
            self._path_rtol = snes.getTolerances()[0]  # numerics.rtol, or -<prefix>snes_rtol
            if not vi:
                snes.setConvergenceTest(self._converged)
        self._released = False

    def _update(self, x):
        u = compat.petsc_vec(self.problem.u)
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        x.copy(u)
        self.problem.u.x.scatter_forward()

    def _F(self, snes, x, b):
        self._update(x)
        p = self.problem
        with b.localForm() as b_local:
            b_local.set(0.0)
        fem_petsc.assemble_vector(b, p.residual)
        lift(b, (p.jacobian_state, p.jacobian_bending), p.bcs, x, self._offset)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem_petsc.set_bc(b, p.bcs, x, -1.0)

    def _converged(self, snes, it, norms):
        """SNES's default test (relative and absolute residual, step, iteration limit; not its
        divergence tolerance, which the backtracking line search never comes near) plus, on a
        continuation step (``stall``), the stall test of STALL_WINDOW and STALL_FACTOR, and
        the path's scale at the start and at a stall (CONVERGED_ON_PATH)."""
        xnorm, ynorm, fnorm = norms
        rtol, atol, stol, max_it = snes.getTolerances()
        reasons = PETSc.SNES.ConvergedReason
        if it == 0:
            self._history, self._chord, self._verdict = [], False, None
        self._history.append(fnorm)
        if fnorm != fnorm:
            return reasons.DIVERGED_FNORM_NAN
        if fnorm <= atol:
            return reasons.CONVERGED_FNORM_ABS
        on_path = fnorm <= min(rtol, self._path_rtol) * self._scale
        if it == 0 and on_path:
            return self._own(CONVERGED_ON_PATH, ON_PATH)
        if it > 0 and fnorm <= rtol * self._history[0]:
            return reasons.CONVERGED_FNORM_RELATIVE
        if it > 0 and ynorm <= stol * xnorm:
            return reasons.CONVERGED_SNORM_RELATIVE
        if it >= max_it:
            return reasons.DIVERGED_MAX_IT
        if (self._stall and it >= STALL_WINDOW
                and fnorm > STALL_FACTOR * self._history[it - STALL_WINDOW]):
            if on_path:
                return self._own(CONVERGED_ON_PATH, ON_PATH)
            if fnorm <= self._accept * self._history[0]:
                return self._own(PLATEAU, ON_PLATEAU)
            return STALLED
        return reasons.ITERATING

    def _own(self, reason, name: str):
        """One of this solver's own tests passed: PETSc's ``reason`` code, ``name`` reported
        (PETSc's name of that code would say atol, or the iteration limit)."""
        self._verdict = name
        return reason

    def _J(self, snes, x, A, P):
        h = self._history
        self._chord = (self._reuse > 0 and len(h) >= 2
                       and h[-1] <= (REUSE_KEEP if self._chord else self._reuse) * h[-2])
        if self._chord:
            self.reused += 1  # A unchanged: the PC keeps its factorisation (PCSetUp sees the state)
            return
        self._assemble_jacobian(x, A)

    def _assemble_jacobian(self, x, A) -> None:
        """The Jacobian at ``x`` into ``A`` (its state changes: the next linear solve factorises)."""
        self._update(x)
        A.zeroEntries()
        fem_petsc.assemble_matrix(A, self.problem.jacobian_state, self.problem.bcs)
        A.assemble()
        A.axpy(1.0, self._bending_matrix(), structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)

    def _bending_matrix(self):
        """The bending Jacobian (zero diagonal on the Dirichlet rows), assembled again only when
        its constants changed (a retarget). It and the Jacobian matrix, its duplicate, share
        solver.sparsity's structure (SAME_NONZERO_PATTERN for the sum); the pressure blocks of
        its facet kernels, zeros outside that structure, are skipped (the state part, cells
        alone, needs no skip)."""
        key = self.problem.bending_constants()
        if key != self._bending_key:
            self.B.zeroEntries()
            fem_petsc.assemble_matrix(self.B, self.problem.jacobian_bending, self.problem.bcs,
                                      diagonal=0.0)
            self.B.assemble()
            self._bending_key = key
        return self.B

    def residual_norm(self) -> float:
        """||F|| at the problem's current state (the norm SNES monitors)."""
        compat.petsc_vec(self.problem.u).copy(self._state)
        self._F(None, self._state, self.b)
        return self.b.norm()

    def tangent(self, set_parameter, value: float) -> PETSc.Vec | None:
        """du/d(ln value) at the problem's state, a converged solve's, where ``set_parameter``
        sets the parameter (a speed fraction, a compliance) to ``value`` > 0: the solution of
        J t = -dF/d(ln value), with dF a forward difference of relative step TANGENT_EPS and J
        the factorisation of the solve just converged (its last Newton step's, so no new one),
        or, where that step was a chord step, a new one at the converged state: the reused one
        is the Jacobian of an earlier iterate, which put a tangent 0.8 % off in a test.
        A continuation predicts its next state from it. None where the linear solve failed."""
        x, df, t = self.x.duplicate(), self.b.duplicate(), self.x.duplicate()
        compat.petsc_vec(self.problem.u).copy(x)
        if self._chord:
            self._assemble_jacobian(x, self.A)
            self._chord = False
        self._F(None, x, df)
        df.scale(-1.0)
        set_parameter(value * (1.0 + TANGENT_EPS))
        try:
            self._F(None, x, self.b)
        finally:
            set_parameter(value)
        df.axpy(1.0, self.b)
        df.scale(-1.0 / TANGENT_EPS)  # -dF/d(ln value), ln(1 + eps) = eps to O(eps^2)
        ksp = self.snes.getKSP()
        ksp.solve(df, t)
        self._update(x)
        good = ksp.getConvergedReason() > 0 and np.isfinite(t.norm())
        for v in (x, df):
            v.destroy()
        if not good:
            t.destroy()
        return t if good else None

    def destroy(self) -> None:
        """Free the PETSc objects (the factorisation, both matrices) now: the SNES holds this
        solver's callbacks, a reference cycle that Python's collector does not see into. The
        defaults it put under its prefix go too, with the last solver there (_HELD_DEFAULTS)."""
        for obj in (self.snes, self.A, self.B, self.b, self.x, self._offset, self._state):
            obj.destroy()
        if not self._released:
            self._released = True
            release_default_options(self.prefix)

    def solve(self, what: str = "steady solve", rtol: float | None = None,
              max_it: int | None = None, stall: bool = False, accept: float = 0.0) -> SolveInfo:
        """Solve from the problem's current state; raise SolverError if SNES fails.

        ``rtol`` and ``max_it`` change the tolerances for this solve only; ``stall`` stops it
        early when the residual stalls (continuation steps, which are retried closer), unless
        it stalls at most ``accept`` times its initial norm (PLATEAU: converged)."""
        saved = self.snes.getTolerances()
        self.snes.setTolerances(rtol=rtol or saved[0], max_it=max_it or saved[3])
        self._stall, self._accept, self.reused = stall, accept, 0
        try:
            return self._solve(what)
        finally:
            self.snes.setTolerances(*saved)
            self._stall = False

    def _reduced(self):
        """The linear solve's solver.reduced.DropDiagonalRows context, or None (another PC)."""
        pc = self.snes.getKSP().getPC()
        context = pc.getPythonContext() if pc.getType() == "python" else None
        return context if hasattr(context, "failed") else None

    def _linear_failure(self) -> str:
        """The inner linear solve's failure, if any."""
        context = self._reduced()
        reason = getattr(context, "failed", 0)
        if reason >= 0:
            return ""
        detail = f" ({context.detail})" if context.detail else ""
        return (f" The linear solve failed first: KSP reason {reason} "
                f"({reason_name(reason, PETSc.KSP)}) under -{self.prefix}reduced_{detail}.")

    def _solve(self, what: str) -> SolveInfo:
        if self._reduced() is not None:
            self._reduced().clear_failure()
        compat.petsc_vec(self.problem.u).copy(self.x)
        start = time.perf_counter()
        self.snes.solve(None, self.x)
        wall = time.perf_counter() - start
        self._update(self.x)
        self.problem.sync()
        reason = self.snes.getConvergedReason()
        name = self._verdict if reason > 0 and self._verdict else reason_name(reason)
        info = SolveInfo(reason > 0, reason, name, self.snes.getIterationNumber(),
                         self.snes.getLinearSolveIterations(), wall, reused_jacobians=self.reused)
        log.info("%s: %s after %d Newton iterations, %.2f s", what, info.reason_name,
                 info.newton_iterations, wall)
        if info.converged and self._history:
            self._scale = max(self._scale, self._history[0])
        if reason == STALLED and self._stall:
            h = self._history
            why = (f"{what} stalled: the residual norm went {h[-1 - STALL_WINDOW]:.3g} -> "
                   f"{h[-1]:.3g} over the last {STALL_WINDOW} of {info.newton_iterations} Newton "
                   f"iterations (less than a factor {1 / STALL_FACTOR:g}).")
            raise SolverError(
                f"{why}{self._penalty_hint()} Try -{self.prefix}snes_monitor to watch it, or a "
                f"finer mesh at the land edges (numerics.h_land_edge) and the wrap lines.", why)
        if not info.converged:
            why = (f"{what} did not converge: SNES reason {reason} ({info.reason_name}) after "
                   f"{info.newton_iterations} Newton iterations.{self._linear_failure()}")
            raise SolverError(
                f"{why}{self._penalty_hint()} Try -{self.prefix}snes_monitor to watch it, more "
                f"iterations (numerics.max_it), a stiffer contact.compliance, or a finer mesh at "
                f"the land edges (numerics.h_land_edge).", why)
        return info

    def _penalty_hint(self) -> str:
        """What to say of a failed solve whose interior penalty is below the default: the C0-IP
        plate is stable only above a bound that grows with the degree and the cells' shape (on
        the test mesh the dry contact at rest converged with 2 and diverged with 1)."""
        penalty, default = self.problem.scene.numerics.penalty, Numerics().penalty
        if penalty >= default:
            return ""
        return (f" numerics.penalty = {penalty:g} is below its default {default:g}: the C0 "
                f"interior-penalty plate is stable only above a bound that grows with the degree "
                f"and the cells' shape, so try the default first.")
