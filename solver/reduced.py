"""A preconditioner that drops the rows holding only a diagonal entry (the Dirichlet rows: the
known groove and edge pressures, the supports) with their columns and solves the rest with an
inner KSP (options prefix ``<prefix>reduced_``), every rank keeping its own rows.

PETSc's PCREDISTRIBUTE does the same and also rebalances the remaining rows over the ranks;
moving even a few hundred rows sends its submatrix extraction down PETSc's general path at
every Newton step. Here the kept rows stay where they are, so the extraction is local.
Selected through the options database (``-<prefix>pc_type python -<prefix>pc_python_type
solver.reduced.DropDiagonalRows``), it leaves every other ``-<prefix>pc_type`` available.

A MUMPS factorisation that runs out of its workspace (INFOG(1) = -9 and the like: on 2 ranks
the work each rank takes is picked at run time from the ranks' loads, so the analysis's estimate
can fall short) is redone with ICNTL(14), the workspace's margin in percent, raised.
"""
from __future__ import annotations

import numpy as np
from petsc4py import PETSc


# MUMPS's errors for a work array or buffer estimated too small (its manual, INFO(1)); the
# remedy for each is a larger ICNTL(14).
MUMPS_WORKSPACE_ERRORS = (-8, -9, -11, -12, -14, -15, -17, -20)
WORKSPACE_RETRIES = 3


def mumps_infog(ksp: PETSc.KSP) -> tuple[int, int] | None:
    """MUMPS's INFOG(1) and INFOG(2) of the last factorisation of ``ksp``'s PC, or None where
    the PC is not a MUMPS factorisation."""
    pc = ksp.getPC()
    if pc.getType() not in ("lu", "cholesky") or pc.getFactorSolverType() != "mumps":
        return None
    F = pc.getFactorMatrix()
    return F.getMumpsInfog(1), F.getMumpsInfog(2)


def diagonal_only_rows(P: PETSc.Mat) -> np.ndarray:
    """Local indices of the owned rows whose only nonzero value is on the diagonal (stored
    zeros off it do not count).

    PETSc finds them: the rows of a copy of ``P`` with its diagonal set to zero whose values
    are all zero (MatFindZeroRows). Reading the rows into Python instead (MatGetRow row by row)
    took 2.2 s over the default job's three first set-ups on 1 rank, against 0.08 s."""
    B = P.duplicate(copy=True)
    B.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)  # a row without a diagonal
    zero = B.createVecLeft()
    zero.set(0.0)
    B.setDiagonal(zero)
    rows = B.findZeroRows()
    local = np.asarray(rows.getIndices(), dtype=np.int64) - P.getOwnershipRange()[0]
    for obj in (rows, zero, B):
        obj.destroy()
    return local


class DropDiagonalRows:
    """petsc4py python PC context (see the module docstring)."""

    def __init__(self):
        self.ksp = self.sub = self.kept = self.scatter = None
        self.b = self.x = self.work = None  # the reduced system's vectors, b's layout for A x
        self.clear_failure()
        self.retries = 0
        self.margin_given = None  # (option, its value before a retry raised it, or None)

    def clear_failure(self) -> None:
        """Forget the last failure (a new nonlinear solve begins)."""
        self.failed = 0  # the inner KSP's reason where it failed
        self.detail = ""  # what MUMPS said about it, if it was MUMPS

    def setUp(self, pc: PETSc.PC) -> None:
        _, P = pc.getOperators()
        if self.ksp is None:
            self._first_setup(pc, P)
        else:
            P.createSubMatrix(self.kept, self.kept, submat=self.sub)
            self.ksp.setOperators(self.sub)
        d = P.getDiagonal()
        self.inv_diag = 1.0 / d.array_r[self.dropped]
        d.destroy()
        self.ksp.setUp()

    def _first_setup(self, pc, P) -> None:
        r0, r1 = P.getOwnershipRange()
        self.dropped = diagonal_only_rows(P)
        keep = np.setdiff1d(np.arange(r1 - r0), self.dropped)
        self.kept = PETSc.IS().createGeneral((keep + r0).astype(PETSc.IntType), comm=P.comm)
        self.sub = P.createSubMatrix(self.kept, self.kept)
        known, symmetric = P.isSymmetricKnown()
        if known and symmetric:  # MUMPS LDL^T (the dry contact) asks for the flag
            for option in (PETSc.Mat.Option.SYMMETRIC, PETSc.Mat.Option.SYMMETRY_ETERNAL):
                self.sub.setOption(option, True)
        self.ksp = PETSc.KSP().create(P.comm)
        self.ksp.setOptionsPrefix((pc.getOptionsPrefix() or "") + "reduced_")
        self.ksp.setOperators(self.sub)
        self.ksp.setFromOptions()
        self.b, self.x = self.sub.createVecs()
        self.work = P.createVecRight()
        self.scatter = PETSc.Scatter().create(self.work, self.kept, self.b, None)

    def apply(self, pc: PETSc.PC, b: PETSc.Vec, x: PETSc.Vec) -> None:
        """x = the dropped rows' b / diagonal there, and the reduced system's solution for the
        rest (its right-hand side without the dropped columns' share)."""
        A, _ = pc.getOperators()
        x.set(0.0)
        x.array[self.dropped] = self.inv_diag * b.array_r[self.dropped]
        A.mult(x, self.work)
        self.work.aypx(-1.0, b)  # b - A x
        self.scatter.scatter(self.work, self.b, PETSc.InsertMode.INSERT, PETSc.ScatterMode.FORWARD)
        self.ksp.solve(self.b, self.x)
        while self.ksp.getConvergedReason() < 0 and self._more_workspace():
            self.ksp.solve(self.b, self.x)
        reason = self.ksp.getConvergedReason()
        if reason < 0:  # petsc4py cannot set a PC's failed reason: the step becomes NaN, the
            self.failed = reason  # SNES stops on it and SteadySolver names this reason
            info = mumps_infog(self.ksp)
            self.detail = (f"MUMPS INFOG(1) = {info[0]}, INFOG(2) = {info[1]}"
                           if info and info[0] < 0 else "")
            self.x.set(np.nan)
        self.scatter.scatter(self.x, x, PETSc.InsertMode.INSERT, PETSc.ScatterMode.REVERSE)

    def _more_workspace(self) -> bool:
        """After a MUMPS workspace error: raise ICNTL(14) (to at least 100 %, doubling it) in
        the options database (for this solver: put back as it was on destroy) and factorise
        again from scratch. False if it was not that error
        or WORKSPACE_RETRIES are spent."""
        info = mumps_infog(self.ksp)
        if info is None or info[0] not in MUMPS_WORKSPACE_ERRORS or self.retries >= WORKSPACE_RETRIES:
            return False
        self.retries += 1
        margin = max(2 * self.ksp.getPC().getFactorMatrix().getMumpsIcntl(14), 100)
        key, options = self.ksp.getOptionsPrefix() + "mat_mumps_icntl_14", PETSc.Options()
        if self.margin_given is None:
            self.margin_given = (key, options.getString(key) if options.hasName(key) else None)
        options[key] = margin
        PETSc.Sys.Print(f"MUMPS INFOG(1) = {info[0]} (workspace too small): factorising again "
                        f"with -{self.ksp.getOptionsPrefix()}mat_mumps_icntl_14 {margin}",
                        comm=self.sub.comm)
        self.ksp.reset()
        self.ksp.setOperators(self.sub)
        self.ksp.setFromOptions()
        self.ksp.setUp()
        return True

    def view(self, pc: PETSc.PC, viewer: PETSc.Viewer) -> None:
        dropped = self.sub.comm.tompi4py().allreduce(len(self.dropped)) if self.sub else 0
        viewer.printfASCII(f"  DropDiagonalRows: {dropped} rows dropped, inner KSP:\n")
        if self.ksp is not None:
            self.ksp.view(viewer)

    def destroy(self, pc: PETSc.PC) -> None:
        if self.margin_given is not None:  # the next solver under the prefix starts as given
            key, value = self.margin_given
            options = PETSc.Options()
            if value is not None:
                options[key] = value
            elif options.hasName(key):  # another solver under the prefix may have put it back
                options.delValue(key)
        for obj in (self.ksp, self.sub, self.kept, self.scatter, self.b, self.x, self.work):
            if obj is not None:
                obj.destroy()
