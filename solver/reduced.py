"""A preconditioner that drops the rows holding only a diagonal entry (the Dirichlet rows: the
known groove and edge pressures, the supports) with their columns and solves the rest with an
inner KSP (options prefix ``<prefix>reduced_``), every rank keeping its own rows.

PETSc's PCREDISTRIBUTE does the same and also rebalances the remaining rows over the ranks;
moving even a few hundred rows sends its submatrix extraction down PETSc's general path at
every Newton step. Here the kept rows stay where they are, so the extraction is local.
Selected through the options database (``-<prefix>pc_type python -<prefix>pc_python_type
solver.reduced.DropDiagonalRows``), it leaves every other ``-<prefix>pc_type`` available.
"""
from __future__ import annotations

import numpy as np
from petsc4py import PETSc


def diagonal_only_rows(P: PETSc.Mat) -> np.ndarray:
    """Local indices of the owned rows whose only nonzero value is on the diagonal."""
    indptr, _, vals = P.getValuesCSR()
    nonzero = np.concatenate(([0], np.cumsum(vals != 0.0, dtype=np.int64)))
    per_row = nonzero[indptr[1:]] - nonzero[indptr[:-1]]  # nonzero values in each row
    diagonal = P.getDiagonal()
    off_diagonal = per_row - (diagonal.array_r != 0.0)
    diagonal.destroy()
    return np.flatnonzero(off_diagonal == 0)


class DropDiagonalRows:
    """petsc4py python PC context (see the module docstring)."""

    def __init__(self):
        self.ksp = self.sub = self.kept = self.scatter = None
        self.b = self.x = self.work = None  # the reduced system's vectors, b's layout for A x
        self.failed = 0  # the inner KSP's reason where it failed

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
        reason = self.ksp.getConvergedReason()
        if reason < 0:  # petsc4py cannot set a PC's failed reason: the step becomes NaN, the
            self.failed = reason  # SNES stops on it and SteadySolver names this reason
            self.x.set(np.nan)
        self.scatter.scatter(self.x, x, PETSc.InsertMode.INSERT, PETSc.ScatterMode.REVERSE)

    def view(self, pc: PETSc.PC, viewer: PETSc.Viewer) -> None:
        dropped = self.sub.comm.tompi4py().allreduce(len(self.dropped)) if self.sub else 0
        viewer.printfASCII(f"  DropDiagonalRows: {dropped} rows dropped, inner KSP:\n")
        if self.ksp is not None:
            self.ksp.view(viewer)

    def destroy(self, pc: PETSc.PC) -> None:
        for obj in (self.ksp, self.sub, self.kept, self.scatter, self.b, self.x, self.work):
            if obj is not None:
                obj.destroy()
