#!/usr/bin/env python3
"""Transient against steady on one scene: TS steps, rejections, wall time, step range.

    mpirun -n 2 ../../.venv/bin/python benchmark_transient.py [--set table.key=value ...]
                                                               [PETSc options, -transient_...]

Default scene: the Ch. 4 default on a narrow tape (0.8 mm, T scaled to keep T' and BWP) and a
coarse mesh, from the dry contact at rest with the full speed at t = 0 to a steady state; the
steady SNES solve (speed continuation) of the same scene beside it, and the number of 5 ns
explicit steps (the source's scheme) the same simulated time would take.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

SMALL = ["tape.width=0.8 mm", "operation.tension=0.0441 N", "numerics.h_land_edge=30 um",
         "numerics.h_land=75 um", "numerics.h_groove=200 um", "numerics.h_wrap_line=150 um",
         "numerics.h_wrap=1 mm", "numerics.h_free=1 mm", "transient.initial_state=dry",
         "transient.final_time=5 ms", "transient.steady_tolerance=10 1/s"]
LOOSE = {"transient_ts_rtol": 0.3, "transient_ts_atol": 0.3, "transient_ts_alpha_radius": 0.2}
EXPLICIT_STEP = 5e-9  # [s], the source's explicit time step


def main(argv: list[str]) -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from run_full_width import split_petsc
    own, petsc_args = split_petsc(argv)
    overrides = [a for a in own if a != "--set"]
    from mpi4py import MPI
    from petsc4py import PETSc
    opts = PETSc.Options()
    for key, value in LOOSE.items():
        if not any(a.lstrip("-") == key for a in petsc_args):
            opts[key] = value
    opts.insertString(" ".join(petsc_args))
    from solver.pipeline import solve_steady, solve_transient, summary
    from solver.scene import load_scene
    comm = MPI.COMM_WORLD
    say = print if comm.rank == 0 else (lambda *a, **k: None)
    scene = load_scene(None, SMALL + overrides)
    start = time.perf_counter()
    steady = summary(solve_steady(scene, comm))
    steady_wall = time.perf_counter() - start
    out = comm.bcast(tempfile.mkdtemp(prefix="groovefoil-bench-") if comm.rank == 0 else None, root=0)
    start = time.perf_counter()
    figures = summary(solve_transient(scene, comm, Path(out)))
    wall = time.perf_counter() - start
    tr = figures["transient"]
    say(f"mesh: {figures['mesh']['cells']} cells, dofs {figures['mesh']['dofs']}, {comm.size} rank(s)")
    say(f"steady SNES: {steady['solver']['newton_iterations']} Newton its, {steady_wall:.1f} s; "
        f"traction {steady['traction_ratio']:.5f}, flying height {steady['flying_height_m'] * 1e9:.2f} nm")
    say(f"transient TS: {tr['reason_name']} at t = {tr['time_s']:.4g} s; {tr['steps']} steps, "
        f"{tr['rejected_steps']} rejected, {tr['newton_iterations']} Newton its, {wall:.1f} s; "
        f"dt {tr['dt_smallest_s']:.3g} - {tr['dt_largest_s']:.3g} s; traction "
        f"{figures['traction_ratio']:.5f}, flying height {figures['flying_height_m'] * 1e9:.2f} nm")
    say(f"explicit 5 ns steps for the same time: {tr['time_s'] / EXPLICIT_STEP:.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
