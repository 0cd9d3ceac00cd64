#!/usr/bin/env python3
"""Linear solvers on the coupled (w, p) Newton system at a scene's converged state.

    python linear_solvers.py [SCENE.toml] [--ranks 1 2] [--set TABLE.KEY=VALUE ...]

For each rank count, one process group (``mpirun -n R``) solves the scene from rest, assembles
the Jacobian J at the converged state and solves J y = J u (u: the converged unknowns, so the
error of y is known) with each solver below, twice: the first time includes the symbolic
set-up (orderings, analysis, AMG hierarchy), the second is what a later Newton step pays
(numeric factorisation or set-up again on the same pattern, then the solve). Every solver
sees the system without its Dirichlet rows (the known groove and edge pressures, the
supports), as the default, solver.reduced.DropDiagonalRows, hands it to MUMPS; the time of
that reduction is printed apart. Krylov runs: right-preconditioned FGMRES, relative residual 1e-8, at most 100
iterations (no restart). Recorded output: runs/recorded/linear_solvers_default.txt.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve()
KRYLOV = "-{0}ksp_type fgmres -{0}ksp_rtol 1e-8 -{0}ksp_max_it 100 -{0}ksp_gmres_restart 100"
# MUMPS as the default's inner solve runs it: no scaling (solver.nonlinear.NEWTON_DEFAULTS)
MUMPS = "-{0}pc_factor_mat_solver_type mumps -{0}mat_mumps_icntl_8 0"
LU = "-{0}ksp_type preonly -{0}pc_type lu " + MUMPS
SUPERLU = "-{0}ksp_type preonly -{0}pc_type lu -{0}pc_factor_mat_solver_type superlu_dist"
BLOCKS = ("-{0}fieldsplit_w_ksp_type preonly -{0}fieldsplit_w_pc_type lu "
          + MUMPS.replace("{0}", "{0}fieldsplit_w_") + " -{0}fieldsplit_p_pc_type lu "
          + MUMPS.replace("{0}", "{0}fieldsplit_p_"))
# name -> (options with {0} for the prefix, split into the w and p fields)
DEFAULT = "MUMPS LU (the default's inner solve)"
SOLVERS = {
    DEFAULT: (LU, False),
    "MUMPS LU, MUMPS's own scaling (ICNTL(8) = 7, the default until 73d049d)": (
        LU.replace("icntl_8 0", "icntl_8 77"), False),
    "MUMPS LU, PORD ordering": (LU + " -{0}mat_mumps_icntl_7 4", False),
    "MUMPS LU, AMD ordering": (LU + " -{0}mat_mumps_icntl_7 0", False),
    "MUMPS LU, AMF ordering": (LU + " -{0}mat_mumps_icntl_7 2", False),
    "MUMPS LU, QAMD ordering": (LU + " -{0}mat_mumps_icntl_7 6", False),
    "MUMPS LU, METIS ordering (where MUMPS has it)": (LU + " -{0}mat_mumps_icntl_7 5", False),
    "MUMPS BLR LU, dropping 1e-10": (LU + " -{0}mat_mumps_icntl_35 2 -{0}mat_mumps_cntl_7 1e-10",
                                     False),
    "MUMPS BLR LU, dropping 1e-8": (LU + " -{0}mat_mumps_icntl_35 2 -{0}mat_mumps_cntl_7 1e-8",
                                    False),
    "SuperLU_dist LU, METIS ordering of A^T + A": (
        SUPERLU + " -{0}mat_superlu_dist_colperm METIS_AT_PLUS_A", False),
    "SuperLU_dist LU, ParMETIS ordering": (SUPERLU + " -{0}mat_superlu_dist_colperm PARMETIS",
                                           False),
    "fieldsplit Schur (full; S by GMRES, preconditioned by the Reynolds block)": (
        KRYLOV + " " + BLOCKS + " -{0}pc_fieldsplit_type schur -{0}pc_fieldsplit_schur_fact_type "
        "full -{0}pc_fieldsplit_schur_precondition a11 -{0}fieldsplit_p_ksp_type gmres "
        "-{0}fieldsplit_p_ksp_rtol 1e-9 -{0}fieldsplit_p_ksp_max_it 300 "
        "-{0}fieldsplit_p_ksp_converged_reason", True),
    "fieldsplit block Gauss-Seidel (w then p, LU blocks)": (
        KRYLOV + " " + BLOCKS + " -{0}pc_fieldsplit_type multiplicative "
        "-{0}fieldsplit_p_ksp_type preonly", True),
    "ASM(1) / ILU(1)": (KRYLOV + " -{0}pc_type asm -{0}pc_asm_overlap 1 -{0}sub_pc_type ilu "
                        "-{0}sub_pc_factor_levels 1", False),
    "ASM(1) / ILU(1), shifted pivots": (KRYLOV + " -{0}pc_type asm -{0}pc_asm_overlap 1 "
                                        "-{0}sub_pc_type ilu -{0}sub_pc_factor_levels 1 "
                                        "-{0}sub_pc_factor_shift_type nonzero", False),
    # one subdomain per rank, factorised by sequential MUMPS on its own rank: on 1 rank the LU
    # itself (1 iteration), on 2 ranks half the fronts each and no communication in the factor
    **{f"ASM({k}) / MUMPS LU subdomains": (
        KRYLOV + f" -{{0}}pc_type asm -{{0}}pc_asm_overlap {k} -{{0}}sub_pc_type lu "
        + MUMPS.replace("{0}", "{0}sub_"), False) for k in (2, 8, 32)},
    "GAMG": (KRYLOV + " -{0}pc_type gamg", False),
    "BoomerAMG": (KRYLOV + " -{0}pc_type hypre -{0}pc_hypre_type boomeramg", False),
}


def worker(scene_path, overrides, out, only=()):
    """Solve the scene, then time every solver on its Jacobian; rank 0 writes ``out`` (JSON)."""
    sys.path.insert(0, str(HERE.parents[2]))
    import numpy as np
    from mpi4py import MPI
    from petsc4py import PETSc
    from solver import compat
    from solver.nonlinear import SteadySolver
    from solver.pipeline import solve_steady, summary
    from solver.scene import load_scene

    comm = MPI.COMM_WORLD
    result = solve_steady(load_scene(scene_path, overrides), comm)
    problem = result.problem
    solver = SteadySolver(problem, prefix="linear_bench_")
    x = solver.x
    compat.petsc_vec(problem.u).copy(x)
    solver._J(solver.snes, x, solver.A, solver.A)
    A = solver.A
    free, w_free = _free_rows(problem, A, np, PETSc)
    t0 = MPI.Wtime()
    Af = A.createSubMatrix(free, free)
    reduce_s = comm.allreduce(MPI.Wtime() - t0, op=MPI.MAX)
    view = x.getSubVector(free)
    u = view.copy()
    x.restoreSubVector(free, view)
    rhs = u.duplicate()
    Af.mult(u, rhs)
    f0 = Af.getOwnershipRange()[0]
    local_w = np.flatnonzero(w_free)
    splits = [PETSc.IS().createGeneral((idx + f0).astype(PETSc.IntType), comm=comm)
              for idx in (local_w, np.flatnonzero(~w_free))]
    rows = []
    for i, (name, (template, split)) in enumerate(SOLVERS.items()):
        if only and not any(word.lower() in name.lower() for word in only):
            continue
        rows.append({"solver": name, **_time_solver(f"ls{i}_", template, split and splits, Af, rhs,
                                                     u, comm, PETSc)})
        if comm.rank == 0:
            print(f"{comm.size} rank(s): {name}: {rows[-1]}", flush=True)
    s = summary(result)  # collective
    w_free_total = comm.allreduce(len(local_w))
    if comm.rank == 0:
        Path(out).write_text(json.dumps({
            "ranks": comm.size, "dofs_total": A.getSize()[0], "dofs_free": Af.getSize()[0],
            "w_free": w_free_total, "reduce_s": reduce_s,
            "nonlinear_solve_s": s["solver"]["solve_time_s"], "rows": rows}))


def _free_rows(problem, A, np, PETSc):
    """The owned rows that DropDiagonalRows keeps (global IS) and, of them, the w rows."""
    from solver.reduced import diagonal_only_rows
    n, r0 = A.getLocalSize()[0], A.getOwnershipRange()[0]
    free = np.setdiff1d(np.arange(n), diagonal_only_rows(A))
    is_w = np.zeros(n, bool)
    w_map = np.asarray(problem.w_map)
    is_w[w_map[w_map < n]] = True
    return PETSc.IS().createGeneral((free + r0).astype(PETSc.IntType), comm=A.comm), is_w[free]


def _time_solver(prefix, template, splits, A, rhs, u, comm, PETSc) -> dict:
    """Two set-up + solve rounds (the second after the matrix changed state, as in Newton)."""
    from mpi4py import MPI
    PETSc.Options().insertString(template.format(prefix))
    ksp = PETSc.KSP().create(comm)
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(A)
    if splits:
        ksp.getPC().setType("fieldsplit")
        ksp.getPC().setFieldSplitIS(("w", splits[0]), ("p", splits[1]))
    ksp.setFromOptions()
    y = rhs.duplicate()
    times = []
    for _ in range(2):
        A.scale(2.0)
        A.scale(0.5)  # a new matrix state: the set-up runs again, as after a Jacobian assembly
        ksp.setOperators(A)
        comm.Barrier()
        t0 = MPI.Wtime()
        try:
            ksp.setUp()
            ksp.solve(rhs, y)
        except PETSc.Error:
            pass
        times.append(comm.allreduce(MPI.Wtime() - t0, op=MPI.MAX))
    reason = ksp.getConvergedReason()
    from solver.reduced import mumps_infog
    factor = ksp.getPC().getFactorMatrix() if mumps_infog(ksp) else None
    r = rhs.duplicate()
    A.mult(y, r)
    r.axpy(-1.0, rhs)
    y.axpy(-1.0, u)
    row = {"first_s": times[0], "again_s": times[1], "iterations": ksp.getIterationNumber(),
           "reason": int(reason), "residual": r.norm() / rhs.norm(), "error": y.norm() / u.norm(),
           "mumps": f"{factor.getMumpsInfog(7)}, {factor.getMumpsRinfog(3):.3g}" if factor else "-"}
    ksp.destroy()
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default=None)
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE")
    ap.add_argument("--only", nargs="+", default=[], metavar="WORD",
                    help="only the solvers whose name contains one of these words")
    ap.add_argument("--worker", metavar="OUT", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return worker(args.scene, args.set, args.worker, args.only)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for ranks in args.ranks:
            out = Path(tmp) / f"r{ranks}.json"
            cmd = ["mpirun", "-n", str(ranks), sys.executable, str(HERE), "--worker", str(out)]
            cmd += ([args.scene] if args.scene else []) + [a for s in args.set for a in ("--set", s)]
            cmd += ["--only", *args.only] if args.only else []
            if subprocess.run(cmd, env=os.environ).returncode != 0 or not out.exists():
                sys.exit(f"linear_solvers: the {ranks}-rank run failed")
            results.append(json.loads(out.read_text()))
    _report(results, args.scene)


def _report(results, scene):
    first = results[0]
    print(f"scene: {scene or 'default'}; {first['dofs_total']} unknowns, "
          f"{first['dofs_free']} without the Dirichlet rows ({first['w_free']} of them w)")
    for res in results:
        print(f"{res['ranks']} rank(s): nonlinear solve {res['nonlinear_solve_s']:.1f} s, "
              f"dropping the Dirichlet rows {res['reduce_s']:.3f} s")
    head = " | ".join(f"{r['ranks']} rank(s): first s, again s, its" for r in results)
    last_ranks = results[-1]["ranks"]
    print(f"\n| solver | {head} | residual ({last_ranks} rank(s)) | error ({last_ranks}) | "
          f"converged ({last_ranks}) | MUMPS ordering used (INFOG(7)), flops (RINFOG(3)) |")
    print("|---|" + "---|" * (len(results) + 4))
    for i, row in enumerate(first["rows"]):
        cells = [results[k]["rows"][i] for k in range(len(results))]
        times = " | ".join(f"{c['first_s']:.2f}, {c['again_s']:.2f}, {c['iterations']}" for c in cells)
        last = cells[-1]
        print(f"| {row['solver']} | {times} | {last['residual']:.1e} | {last['error']:.1e} | "
              f"{'yes' if last['reason'] > 0 else 'no (' + str(last['reason']) + ')'} | "
              f"{last.get('mumps', '-')} |")
    default = next((i for i, r in enumerate(first["rows"]) if r["solver"] == DEFAULT), None)
    if len(results) > 1 and default is not None:
        a, b = results[0]["rows"][default], results[-1]["rows"][default]
        print(f"\nMUMPS LU numeric factorisation + solve, {results[0]['ranks']} -> "
              f"{results[-1]['ranks']} ranks: {a['again_s']:.2f} -> {b['again_s']:.2f} s "
              f"(speed-up {a['again_s'] / b['again_s']:.2f})")


if __name__ == "__main__":
    main()
