"""The command line's PETSc options, tried under every solver's prefix before anything is solved.

A misspelt type (``-steady_ksp_type gmress``) or a value that is not a number
(``-steady_snes_rtol 1e-8x``) is bad input: the run scripts refuse it at once with exit status 2,
naming the prefix, the options given under it and PETSc's own message, instead of a PETSc error
and an MPI abort in the middle of the run. Each prefix's objects are made bare (a SNES and the
inner KSP of ``solver.reduced`` for the steady solvers, a TS and its inner KSP for the transient
one) and read their options; nothing is solved. MUMPS's options, which PETSc reads only as it
factorises (``-steady_reduced_mat_mumps_icntl_7 99``), are tried on an identity matrix.

Every SNES, KSP, PC and TS groovefoil makes has one of the prefixes in SOLVERS, so an option of
theirs given with no prefix (``-snes_monitor``) or another one (``-stedy_snes_monitor``) reaches
nothing: it is refused too, with the prefixes it could go under. A misspelt name under a right
prefix (``-steady_snes_monitr``) PETSc cannot tell from one read later; ``unread_options``
lists, after a run, the options under a solver's prefix that no solver read, and
``unmade_options`` those under a prefix the run made no solver for (``-rigid_snes_monitor`` on
a scene with the asperity law), which the check before the run counts as read.
"""
from __future__ import annotations

import ctypes
import difflib
import functools
import os
import re

from petsc4py import PETSc

from solver.nonlinear import DRY_PREFIX, MADE, VI_PREFIX
from solver.nonlinear import PREFIX as STEADY_PREFIX
from solver.transient import PREFIX as TRANSIENT_PREFIX
from solver.transient import own_options

REASONS = {62: "a wrong argument", 63: "a value out of range or not a number",
           75: "arguments that do not go together", 86: "an unknown type (misspelt, or a package "
           "this PETSc was built without)", 95: "bad input"}
# each prefix's outer solver; every one has solver.reduced's inner KSP under <prefix>reduced_
SOLVERS = ((STEADY_PREFIX, PETSc.SNES), (DRY_PREFIX, PETSc.SNES), (VI_PREFIX, PETSc.SNES),
           (TRANSIENT_PREFIX, PETSc.TS))
PREFIXES = tuple(prefix for prefix, _ in SOLVERS)
ROLES = {STEADY_PREFIX: "the steady solve", DRY_PREFIX: "the dry contact at rest",
         VI_PREFIX: "the rigid model's VI", TRANSIENT_PREFIX: "time stepping"}
# an option of a solver object: its type's name (or MUMPS's / SuperLU_dist's) at the start of the
# option or after an underscore; what comes before is the object's prefix
SOLVER_OPTION = re.compile(r"(?<![^_])(?:snes|ksp|pc|ts|mat_mumps|mat_superlu_dist)_")
MUMPS_NUMBER = re.compile(r"(?<![^_])mat_mumps_(icntl|cntl)_\d+$")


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


def _refused(what: str, prefix: str, start: str, err: PETSc.Error, tail: str = "") -> ValueError:
    """The ValueError for PETSc's refusal ``err`` of the ``what`` under ``prefix``: the options
    in the database whose names begin with ``start``, PETSc's reason and last words."""
    given = PETSc.Options().getAll()
    listed = " ".join(f"-{key} {given[key]}".rstrip() for key in sorted(given)
                      if key.startswith(start))
    reason = REASONS.get(err.ierr, f"PETSc error {err.ierr}")
    return ValueError(f"PETSc refused the {what} under -{prefix} ({listed}): {reason}. "
                      f"PETSc said: {_message(err)}.{tail}")


def option_names(petsc_args) -> list[str]:
    """The option names, without their dash, among a command line's PETSc words."""
    return [word[1:] for word in petsc_args if re.match(r"-[A-Za-z]", word)]


def _factor_prefix(prefix: str, rest: str) -> str:
    """Where option ``rest`` goes for the solver under ``prefix``: MUMPS's options under the
    inner KSP's prefix (solver.reduced), but the rigid VI's own (it factorises its matrix)."""
    return prefix + ("reduced_" if rest.startswith("mat_") and prefix != VI_PREFIX else "")


def _misplaced(name: str) -> str | None:
    """Why the solver object's option ``name`` reaches no solver, or None if it may."""
    found = SOLVER_OPTION.search(name)
    if found is None or name.startswith(PREFIXES):
        return None
    stem, rest = name[:found.start()], name[found.start():]
    if not stem:
        kinds = [TRANSIENT_PREFIX] if rest.startswith("ts_") else list(ROLES)
        return (f"-{name} has no prefix, and each solver reads its options under its own: "
                + ", ".join(f"-{_factor_prefix(prefix, rest)}{rest if i == 0 else ''} for "
                            f"{ROLES[prefix]}" for i, prefix in enumerate(kinds)))
    first = stem.split("_")[0] + "_"
    close = difflib.get_close_matches(first, PREFIXES, n=1, cutoff=0.6)
    guess = f" (-{close[0]}{name[len(first):]}?)" if close else ""
    return (f"-{name}: no solver reads options under -{stem}; the prefixes are "
            + ", ".join(f"-{prefix}" for prefix in PREFIXES) + guess)


def _check_names(names) -> None:
    """Refuse the solver objects' options that reach no solver, and MUMPS's ICNTL / CNTL values
    that are not numbers (read here as MUMPS's factorisation would read them)."""
    opts = PETSc.Options()
    wrong = [why for why in map(_misplaced, names) if why]
    for name in filter(MUMPS_NUMBER.search, names):
        integer = MUMPS_NUMBER.search(name).group(1) == "icntl"
        try:
            opts.getInt(name) if integer else opts.getReal(name)
        except PETSc.Error:
            wrong.append(f"-{name} {opts.getString(name, '')}".rstrip() + ": not "
                         + ("an integer" if integer else "a number"))
    if wrong:
        raise ValueError("PETSc options refused: " + "; ".join(wrong))


def _factorise_tiny(comm, prefix: str) -> None:
    """Factorise an identity, a row per rank, with MUMPS under the factor's ``prefix``, so that
    PETSc reads (and range-checks) the MUMPS options given there; MUMPS's own output is off
    meanwhile (ICNTL(1)-(4) = 0; the user's values put back after)."""
    opts = PETSc.Options()
    quiet = [f"{prefix}mat_mumps_icntl_{i}" for i in (1, 2, 3, 4)]
    kept = {name: opts.getString(name) for name in quiet if opts.hasName(name)}
    A = PETSc.Mat().createAIJ(((1, None), (1, None)), nnz=(1, 0), comm=comm)
    ksp = PETSc.KSP().create(comm)
    try:
        for name in quiet:
            opts[name] = 0
        row = A.getOwnershipRange()[0]
        A.setValue(row, row, 1.0)
        A.assemble()
        ksp.setOptionsPrefix(prefix)
        ksp.setOperators(A)
        ksp.setType("preonly")
        ksp.getPC().setType("lu")
        ksp.getPC().setFactorSolverType("mumps")
        ksp.setUp()
    finally:
        ksp.destroy()
        A.destroy()
        for name in quiet:
            opts.delValue(name)
        for name, value in kept.items():
            opts[name] = value


def _try_mumps(comm, names) -> None:
    """Refuse MUMPS options that PETSc refuses as it factorises (a value out of range)."""
    prefixes = sorted({name[:MUMPS_NUMBER.search(name).start()]
                       for name in filter(MUMPS_NUMBER.search, names)})
    for prefix in prefixes:
        stage = _stage()  # -log_view shows this factorisation apart from the run's
        stage.push()
        try:
            _factorise_tiny(comm, prefix)
        except PETSc.Error as err:
            raise _refused("MUMPS options", prefix, prefix + "mat_mumps_", err) from None
        finally:
            stage.pop()


@functools.cache
def _stage() -> PETSc.Log.Stage:
    return PETSc.Log.Stage("groovefoil: MUMPS options tried")


def check_solver_options(comm, petsc_args=()) -> None:
    """Raise ValueError if the command line's ``petsc_args`` give a solver object's option that
    reaches no solver, or if PETSc refuses the options given under a solver's prefix
    (collective: every rank reads the same options and fails alike)."""
    names = option_names(petsc_args)
    _check_names(names)
    _try_mumps(comm, names)
    given = PETSc.Options().getAll()
    for prefix, outer in SOLVERS:
        if not any(key.startswith(prefix) for key in given):
            continue
        try:
            _read(comm, prefix, outer)
        except PETSc.Error as err:
            raise _refused("options", prefix, prefix, err,
                           " Add -help to see what each option takes.") from None


def _petsc_library():
    """The PETSc library this process runs (ctypes), for what petsc4py does not wrap, or None."""
    with open("/proc/self/maps") as maps:
        for line in maps:
            fields = line.split()
            if len(fields) >= 6 and os.path.basename(fields[-1]).startswith("libpetsc"):
                return ctypes.CDLL(fields[-1])
    return None


def unread_options(petsc_args, comm, prefixes=PREFIXES) -> list[str]:
    """The options of ``petsc_args`` under one of ``prefixes`` that no rank has read so far
    (PETSc's PetscOptionsUsed; collective): after check_solver_options and a run, the misspelt
    names. Empty where the PETSc library cannot be found."""
    lib = _petsc_library()
    names = [name for name in option_names(petsc_args) if name.startswith(tuple(prefixes))]
    used = ctypes.c_int(0)  # PetscBool
    unread = [lib is not None and lib.PetscOptionsUsed(None, name.encode(), ctypes.byref(used)) == 0
              and not used.value for name in names]
    ranks = comm.allgather(unread)
    return [name for i, name in enumerate(names) if all(flags[i] for flags in ranks)]


def unmade_options(petsc_args, comm, prefixes=PREFIXES) -> dict[str, list[str]]:
    """{prefix: the options of ``petsc_args`` under it} for each of ``prefixes`` under which
    no rank of ``comm`` has made a solver in this process (collective), in ``prefixes``' order."""
    made = set().union(*comm.allgather({prefix for prefix in prefixes if MADE[prefix]}))
    names = option_names(petsc_args)
    unmade = {prefix: [name for name in names if name.startswith(prefix)]
              for prefix in prefixes if prefix not in made}
    return {prefix: found for prefix, found in unmade.items() if found}
