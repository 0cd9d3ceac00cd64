#!/usr/bin/env python3
"""Skips that are measured in-process: no air unknowns at zero speed, and forms compiled once
per sweep (the other skips are settings of work_precision.py; docs/performance.md has them all).

    mpirun -n 2 python skips.py [SCENE.toml] [--set table.key=value ...]

1. Zero speed: the dry contact at rest solved on the deflection alone (what the code does: a
   scene or continuation step at rest has no air) against the same solve on the mixed (w, p)
   space with the pressure unknowns kept (the Reynolds equation with U = 0 gives p = pa):
   Newton iterations, wall time and the change in traction ratio and clearance.
2. Forms: building the TapeProblem (form compilation + sparsity) with an empty JIT cache, with
   a warm cache, and TapeProblem.retarget (what a sweep does between cases).
Recorded output: runs/recorded/skips_default.txt (the default scene) and skips_small_scene.txt (a
small scene, recorded before the warm-cache row was added).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mpi4py import MPI

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from solver import metrics  # noqa: E402
from solver.mesh import build_domain, geometry_params  # noqa: E402
from solver.nonlinear import SteadySolver  # noqa: E402
from solver.problem import TapeProblem  # noqa: E402
from solver.scene import load_scene  # noqa: E402

say = print if MPI.COMM_WORLD.rank == 0 else (lambda *a, **k: None)


def dry(domain, scene, air: bool) -> dict:
    """Dry contact at rest on the w space (air False) or the mixed (w, p) space (air True)."""
    comm = domain.comm
    comm.Barrier()
    start = time.perf_counter()
    problem = TapeProblem(domain, scene, air=air)
    build = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    problem.initial_guess()
    problem.set_speed(0.0)
    solver = SteadySolver(problem, rtol=scene.numerics.rtol)
    try:
        info = solver.solve("dry contact at rest")
    finally:
        solver.destroy()
    data = metrics.owned_data(problem)
    t = domain.tags
    chi = metrics.wrap_weight(data.x, t.wrap_start, t.wrap_end)
    load = comm.allreduce(float((data.contact * chi).sum()), op=MPI.SUM)
    h_min = comm.allreduce(float(data.h[(data.land >= 0) & (chi > 0)].min(initial=1.0)), op=MPI.MIN)
    rows = comm.allreduce(problem_size(problem), op=MPI.SUM)
    return dict(build_s=build, solve_s=info.wall_time_s, newton=info.newton_iterations,
                load=load, h_min=h_min, dofs=rows)


def problem_size(problem) -> int:
    imap = problem.W.dofmap.index_map
    return imap.size_local * problem.W.dofmap.index_map_bs


def compile_cold(scene_path, overrides) -> tuple[float, float]:
    """Seconds to build the TapeProblem on one rank with an empty JIT cache (a fresh
    XDG_CACHE_HOME), and to build it again in the same process (the cache now warm): their
    difference is the form compilation, the rest is the set-up of spaces and BCs."""
    with tempfile.TemporaryDirectory() as cache:
        code = ("import sys, time; sys.path.insert(0, %r)\n"
                "from mpi4py import MPI\n"
                "from solver.mesh import build_domain, geometry_params\n"
                "from solver.problem import TapeProblem\nfrom solver.scene import load_scene\n"
                "s = load_scene(%r, %r); d = build_domain(geometry_params(s), MPI.COMM_SELF)\n"
                "t = time.perf_counter(); TapeProblem(d, s); t1 = time.perf_counter() - t\n"
                "t = time.perf_counter(); TapeProblem(d, s); print(t1, time.perf_counter() - t)\n"
                % (str(Path(__file__).resolve().parents[2]), scene_path, overrides))
        # a singleton child: none of the launcher's variables (under mpirun they make MPI_Init
        # look for a server it cannot reach), only the user's own settings
        keep = {"OMPI_ALLOW_RUN_AS_ROOT", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM",
                "OMPI_MCA_btl_tcp_if_include", "OMPI_MCA_oob_tcp_if_include"}
        env = {k: v for k, v in os.environ.items()
               if k in keep or not k.startswith(("OMPI_", "PMIX_", "OPAL_", "ORTE_", "PRTE_"))}
        env["XDG_CACHE_HOME"] = cache
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
        if out.returncode != 0:
            raise RuntimeError(out.stderr[-2000:])
        cold, warm = out.stdout.strip().splitlines()[-1].split()
        return float(cold), float(warm)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", nargs="?")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    scene = load_scene(args.scene, args.overrides)
    rest = load_scene(args.scene, args.overrides + ["operation.tape_speed=0", "operation.roller_speed=0"])
    domain = build_domain(geometry_params(scene), comm)
    say(f"# skips.py {args.scene or '(default scene)'} {' '.join(args.overrides)} on {comm.size} rank(s)")
    say("\n1. Zero speed: dry contact at rest\n")
    say("| unknowns | dofs | Newton | solve s | contact load in the wrap N | min land clearance nm |")
    say("|---|---|---|---|---|---|")
    res = {}
    for air in (False, True):
        r = res[air] = dry(domain, rest, air)
        say(f"| {'w, p (pressures kept)' if air else 'w only (the code)'} | {r['dofs']} | {r['newton']} "
            f"| {r['solve_s']:.1f} | {r['load']:.6g} | {1e9 * r['h_min']:.3f} |")
    a, b = res[False], res[True]
    say(f"\nSaved {b['solve_s'] - a['solve_s']:.1f} s of {b['solve_s']:.1f} s; contact load changes by "
        f"{abs(a['load'] - b['load']) / abs(b['load']):.1e} (relative), clearance by "
        f"{abs(a['h_min'] - b['h_min']) * 1e9:.1e} nm.")
    say("\n2. Forms compiled once per sweep\n")
    cold, again = compile_cold(args.scene, args.overrides) if comm.rank == 0 else (None, None)
    comm.Barrier()  # the other ranks wait for rank 0's child process here, not inside the timing
    start = time.perf_counter()
    problem = TapeProblem(domain, scene)
    warm = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    other = load_scene(args.scene, args.overrides + [f"operation.tension={0.9 * scene.operation.tension!r}"])
    comm.Barrier()
    start = time.perf_counter()
    problem.retarget(other)
    retarget = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    say("| what | s |\n|---|---|")
    say(f"| TapeProblem, empty JIT cache (1 rank) | {cold:.2f} |" if comm.rank == 0 else "")
    say(f"| the same again, warm JIT cache (1 rank, same process) | {again:.2f} |" if comm.rank == 0 else "")
    say(f"| TapeProblem, warm JIT cache ({comm.size} ranks) | {warm:.2f} |")
    say(f"| TapeProblem.retarget (a sweep's next case) | {retarget:.2e} |")


if __name__ == "__main__":
    main()
