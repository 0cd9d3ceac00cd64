#!/usr/bin/env python3
"""Transient against steady on one scene: TS steps, rejections, wall time, step range.

    mpirun -n 2 ../../.venv/bin/python benchmark_transient.py [SCENE.toml] [--full]
        [--out DIR] [--set table.key=value ...] [PETSc options, -transient_...]

The scene (default: the Ch. 4 default scene) is integrated from the dry contact at rest to a
steady state (``transient.initial_state = dry``, the speed ramped from 0 to the scene's in 1 ms,
``RAMP``; ``--set transient.speed_schedule=`` starts at full speed instead; final time 5 ms,
steady tolerance 10 1/s, loose step tolerances ``LOOSE``: the path, not its accuracy, is thrown
away);
the steady SNES solve (speed continuation) of the same scene runs beside it, and the number of
5 ns explicit steps (the source's scheme) the same simulated time would take is printed. Without
``--full`` the scene is narrowed to a 0.8 mm wide tape (T scaled to keep T' and BWP) on a coarse
mesh (``SMALL``); with it the scene's own width and mesh are used. ``--out`` keeps the transient
output (history.csv, series, checkpoint) there. Exit status 3 when either solve fails.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

SMALL = ["tape.width=0.8 mm", "operation.tension=0.0441 N", "numerics.h_land_edge=30 um",
         "numerics.h_land=75 um", "numerics.h_groove=200 um", "numerics.h_wrap_line=150 um",
         "numerics.h_wrap=1 mm", "numerics.h_free=1 mm"]
RAMP = "0 ms: 0, 1 ms: 1"  # the speed from 0 to the scene's in 1 ms (the cheapest start measured)
TRANSIENT = ["analysis.kind=transient", "transient.initial_state=dry", "transient.final_time=5 ms",
             "transient.steady_tolerance=10 1/s", f"transient.speed_schedule={RAMP}"]
LOOSE = {"transient_ts_rtol": 0.3, "transient_ts_atol": 0.3, "transient_ts_alpha_radius": 0.2}
EXPLICIT_STEP = 5e-9  # [s], the source's explicit time step


def parse_args(argv: list[str]):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from run_full_width import split_petsc
    own, petsc_args = split_petsc(argv)
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", nargs="?", default=None, help="scene file (default scene if left out)")
    parser.add_argument("--full", action="store_true", help="the scene's own width and mesh")
    parser.add_argument("--out", default=None, help="keep the transient output in this directory")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="table.key=value")
    return parser.parse_args(own), petsc_args


def _rel(a: float, b: float) -> str:
    return f"{100.0 * (a - b) / abs(b):+.3f} %" if b else "-"


def main(argv: list[str]) -> int:
    args, petsc_args = parse_args(argv)
    from run_full_width import petsc_options
    petsc_options(petsc_args)
    from mpi4py import MPI
    from petsc4py import PETSc
    opts = PETSc.Options()
    loose = [k for k in LOOSE if not any(a.lstrip("-") == k for a in petsc_args)]
    for key in loose:
        opts[key] = LOOSE[key]
    try:
        return _run(args, MPI.COMM_WORLD)
    finally:
        for key in loose:
            opts.delValue(key)


def _run(args, comm) -> int:
    """The steady solve, then the transient one, of the benchmark's scene on ``comm``."""
    from mpi4py import MPI
    from solver.nonlinear import SolverError
    from solver.pipeline import solve_steady, solve_transient, summary
    from solver.scene import load_scene
    say = print if comm.rank == 0 else (lambda *a, **k: None)
    overrides = ([] if args.full else SMALL) + TRANSIENT + args.overrides
    scene = load_scene(args.scene, overrides)
    out = args.out or (tempfile.mkdtemp(prefix="groovefoil-bench-") if comm.rank == 0 else None)
    out = Path(comm.bcast(out, root=0))
    try:
        start = time.perf_counter()
        steady = summary(solve_steady(scene, comm))
        steady_wall = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
        say(f"steady SNES: {steady['solver']['newton_iterations']} Newton its, {steady_wall:.1f} s; "
            f"traction {steady['traction_ratio']:.6f}, flying height "
            f"{steady['flying_height_m'] * 1e9:.2f} nm", flush=True)
        start = time.perf_counter()
        figures = summary(solve_transient(scene, comm, out))
        wall = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    except SolverError as err:
        say(f"error: {err}", file=sys.stderr)
        return 3
    tr = figures["transient"]
    say(f"scene: {args.scene or 'default'}{' (full)' if args.full else ' (narrow, coarse: SMALL)'}"
        f"{''.join(f', {o}' for o in args.overrides)}; "
        f"mesh {figures['mesh']['cells']} cells, dofs {figures['mesh']['dofs']}, {comm.size} rank(s)")
    say(f"transient TS: {tr['reason_name']} at t = {tr['time_s']:.4g} s; {tr['steps']} steps, "
        f"{tr['rejected_steps']} rejected, {tr['newton_iterations']} Newton its "
        f"({tr['predicted_starts']} solves started from the prediction, "
        f"{tr.get('reused_jacobians', 0)} steps reusing a factorisation), {wall:.1f} s; "
        f"dt {tr['dt_smallest_s']:.3g} - {tr['dt_largest_s']:.3g} s; traction "
        f"{figures['traction_ratio']:.6f} ({_rel(figures['traction_ratio'], steady['traction_ratio'])}), "
        f"flying height {figures['flying_height_m'] * 1e9:.2f} nm "
        f"({_rel(figures['flying_height_m'], steady['flying_height_m'])}) against the steady solve")
    say(f"explicit 5 ns steps for the same time: {tr['time_s'] / EXPLICIT_STEP:.3g}; "
        f"transient / steady wall time: {wall / steady_wall:.1f}; output in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
