#!/usr/bin/env python3
"""Scaling of the steady solve: wall time and memory against DOFs, 1 against 2 ranks, and how
close the nonlinear solve comes to its floor.

    python scaling.py [SCENE.toml] [--factors 2 1.414 1 0.707] [--ranks 1 2] [--set ...]

For every mesh factor (every [numerics] mesh size times it; 1 = the scene's mesh) and rank
count, one process group (``mpirun -n R``, so that peak memory is its own) solves the scene
from rest, then times the *floor* at the converged state: one residual and one Jacobian
assembly plus the factorisation and one linear solve with the same PETSc options. The ratio
solve / floor says how many such Newton steps the whole continuation costs. The driver prints
a Markdown table and the fitted exponents a in time ~ DOFs^a and memory ~ DOFs^b (least
squares in log-log over the factors, per rank count). "process s" is the worker's whole wall
time, mpirun to exit: start-up, the solve and the floor's own measurement (a second solver's
set-up and analysis); the main job's time is benchmark_default.py's (until 2026-12-25 this
column was named "job s"). Recorded output: runs/recorded/scaling_default.txt.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()


def worker(scene_path, overrides, factor, out):
    """One level on COMM_WORLD: solve, then time the floor; rank 0 writes ``out`` (JSON)."""
    sys.path.insert(0, str(HERE.parents[2]))
    from mpi4py import MPI
    from solver.nonlinear import SteadySolver
    from solver.pipeline import solve_steady, summary
    from solver.refinement import scaled_sizes
    from solver.scene import load_scene

    comm = MPI.COMM_WORLD
    base = load_scene(scene_path, overrides)
    sizes = scaled_sizes(base.numerics, factor)
    scene = load_scene(scene_path, overrides + sizes)
    result = solve_steady(scene, comm)
    s = summary(result)
    solver = SteadySolver(result.problem, rtol=scene.numerics.rtol)
    try:
        floor = _floor(solver, comm)
    finally:
        solver.destroy()
    if comm.rank == 0:
        row = {"factor": factor, "ranks": comm.size, "cells": s["mesh"]["cells"],
               "dofs": s["mesh"]["dofs"]["w"] + s["mesh"]["dofs"]["p"],
               "newton": s["solver"]["newton_iterations"], "steps": s["solver"]["continuation_steps"],
               "solve_s": s["solver"]["solve_time_s"], "job_s": s["solver"]["wall_time_s"],
               "peak_MB_max_rank": s["solver"]["peak_rss_MB_max_rank"],
               "peak_MB_all": s["solver"]["peak_rss_MB_all_ranks"],
               "traction_ratio": s["traction_ratio"], **floor}
        Path(out).write_text(json.dumps(row))


def _floor(solver, comm) -> dict:
    """Seconds (slowest rank) of one residual, one Jacobian assembly and one numeric
    factorisation + linear solve at the problem's state; a first untimed round does the
    symbolic analysis, which Newton pays once per continuation step, not per iteration."""
    from mpi4py import MPI
    from solver import compat
    snes, x, b, A = solver.snes, solver.x, solver.b, solver.A
    compat.petsc_vec(solver.problem.u).copy(x)
    rounds = (("residual_s", lambda: solver._F(snes, x, b)),
              ("jacobian_s", lambda: solver._J(snes, x, A, A)),
              ("factor_solve_s", lambda: _factor_solve(snes, A, b)))
    for _, call in rounds:
        call()
    times = {}
    for name, call in rounds:
        comm.Barrier()
        start = time.perf_counter()
        call()
        times[name] = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    times["floor_s"] = sum(times.values())
    return times


def _factor_solve(snes, A, b):
    ksp = snes.getKSP()
    ksp.setOperators(A, A)
    ksp.setUp()  # the numeric factorisation (MUMPS, after PCREDISTRIBUTE by default)
    dx = b.duplicate()
    ksp.solve(b, dx)


def fit(xs, ys) -> float:
    """Least-squares slope of log y against log x."""
    lx, ly = [math.log(v) for v in xs], [math.log(v) for v in ys]
    mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
    return sum((a - mx) * (b - my) for a, b in zip(lx, ly)) / sum((a - mx) ** 2 for a in lx)


def drive(args) -> None:
    rows = []
    for factor in args.factors:
        for ranks in args.ranks:
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "row.json"
                cmd = ["mpirun", "-n", str(ranks), sys.executable, str(HERE), "--worker",
                       str(factor), "--row", str(out), *([args.scene] if args.scene else [])]
                for item in args.overrides:
                    cmd += ["--set", item]
                start = time.perf_counter()
                proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ))
                if proc.returncode != 0 or not out.exists():
                    sys.exit(f"factor {factor}, {ranks} rank(s) failed:\n{proc.stderr[-2000:]}")
                row = json.loads(out.read_text())
            row["process_s"] = time.perf_counter() - start
            rows.append(row)
            print(f"[scaling] factor {factor} ranks {ranks}: solve {row['solve_s']:.1f} s",
                  file=sys.stderr, flush=True)
    report(rows, args)


def report(rows, args) -> None:
    print(f"# scaling.py {args.scene or '(default scene)'} --factors "
          f"{' '.join(map(str, args.factors))} --ranks {' '.join(map(str, args.ranks))}")
    print("| factor | ranks | cells | dofs | Newton | solve s | process s | residual s | Jacobian s "
          "| factor+solve s | solve / floor | peak MB max rank / all | traction |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['factor']:g} | {r['ranks']} | {r['cells']} | {r['dofs']} | {r['newton']} "
              f"| {r['solve_s']:.1f} | {r['process_s']:.1f} | {r['residual_s']:.2f} | {r['jacobian_s']:.2f} "
              f"| {r['factor_solve_s']:.2f} | {r['solve_s'] / r['floor_s']:.1f} "
              f"| {r['peak_MB_max_rank']:.0f} / {r['peak_MB_all']:.0f} | {r['traction_ratio']:.5f} |")
    for ranks in args.ranks:
        sub = [r for r in rows if r["ranks"] == ranks]
        if len(sub) >= 2:
            dofs = [r["dofs"] for r in sub]
            print(f"- {ranks} rank(s): solve time ~ DOFs^{fit(dofs, [r['solve_s'] for r in sub]):.2f}, "
                  f"floor ~ DOFs^{fit(dofs, [r['floor_s'] for r in sub]):.2f}, "
                  f"peak memory (all ranks) ~ DOFs^{fit(dofs, [r['peak_MB_all'] for r in sub]):.2f}")
    if 1 in args.ranks and 2 in args.ranks:
        for factor in args.factors:
            one = next(r for r in rows if r["factor"] == factor and r["ranks"] == 1)
            two = next(r for r in rows if r["factor"] == factor and r["ranks"] == 2)
            print(f"- factor {factor:g}: 2-rank speed-up, solve {one['solve_s'] / two['solve_s']:.2f}, "
                  f"process {one['process_s'] / two['process_s']:.2f}; traction 1 vs 2 ranks "
                  f"{abs(one['traction_ratio'] - two['traction_ratio']):.1e}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", nargs="?")
    parser.add_argument("--factors", type=float, nargs="+", default=[2.0, 1.414, 1.0, 0.707])
    parser.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--worker", type=float, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--row", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker is not None:
        worker(args.scene, args.overrides, args.worker, args.row)
    else:
        drive(args)


if __name__ == "__main__":
    main()
