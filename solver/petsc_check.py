"""The command line's PETSc options, tried under every solver's prefix before anything is solved.

A misspelt type (``-steady_ksp_type gmress``) or a value that is not a number
(``-steady_snes_rtol 1e-8x``) is bad input: the run scripts refuse it at once with exit status 2,
naming the prefix, the options given under it and PETSc's own message, instead of a PETSc error
and an MPI abort in the middle of the run. Each prefix's objects are made bare (a SNES and the
inner KSP of ``solver.reduced`` for the steady solvers, a TS and its inner KSP for the transient
one) and read their options; nothing is solved. Options that are read only when a matrix is
factorised (``-steady_reduced_mat_mumps_icntl_*``) are not tried here.
"""
from __future__ import annotations

import re

from petsc4py import PETSc

from solver.nonlinear import DRY_PREFIX, VI_PREFIX
from solver.nonlinear import PREFIX as STEADY_PREFIX
from solver.transient import PREFIX as TRANSIENT_PREFIX
from solver.transient import own_options

REASONS = {62: "a wrong argument", 63: "a value out of range or not a number",
           75: "arguments that do not go together", 86: "an unknown type (misspelt, or a package "
           "this PETSc was built without)", 95: "bad input"}
# each prefix's outer solver; every one has solver.reduced's inner KSP under <prefix>reduced_
SOLVERS = ((STEADY_PREFIX, PETSc.SNES), (DRY_PREFIX, PETSc.SNES), (VI_PREFIX, PETSc.SNES),
           (TRANSIENT_PREFIX, PETSc.TS))


def _read(comm, prefix: str, outer) -> None:
    """Let a bare ``outer`` (PETSc.SNES or PETSc.TS) under ``prefix`` and the inner KSP under
    ``prefix + "reduced_"`` read their options (and the transient solver its own ones)."""
    if prefix == TRANSIENT_PREFIX:
        own_options(prefix)
    objects = [outer().create(comm), PETSc.KSP().create(comm)]
    try:
        for obj, its_prefix in zip(objects, (prefix, prefix + "reduced_")):
            obj.setOptionsPrefix(its_prefix)
            obj.setFromOptions()
    finally:
        for obj in objects:
            obj.destroy()


def _message(err: PETSc.Error) -> str:
    """PETSc's last words in ``err`` (its most particular line that is not a traceback frame),
    or its code."""
    lines = [re.sub(r"^\[\d+\]\s*", "", line).strip() for line in str(err).splitlines()[1:]]
    words = [line for line in lines if line and not re.search(r"\(\) at |^See https", line)]
    return words[-1] if words else f"error code {err.ierr}"


def check_solver_options(comm) -> None:
    """Raise ValueError if PETSc refuses the options given under a solver's prefix (collective:
    every rank reads the same options and fails alike)."""
    given = PETSc.Options().getAll()
    for prefix, outer in SOLVERS:
        mine = sorted(key for key in given if key.startswith(prefix))
        if not mine:
            continue
        try:
            _read(comm, prefix, outer)
        except PETSc.Error as err:
            listed = " ".join(f"-{key} {given[key]}".rstrip() for key in mine)
            reason = REASONS.get(err.ierr, f"PETSc error {err.ierr}")
            raise ValueError(f"PETSc refused the options under -{prefix} ({listed}): {reason}. "
                             f"PETSc said: {_message(err)}. Add -help to see what each option "
                             f"takes.") from None
