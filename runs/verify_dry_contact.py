#!/usr/bin/env python3
"""Dry contact (speed 0, rigid lands) on the full width against the Ch. 3 closed form.

    mpirun -n 2 python verify_dry_contact.py [--set table.key=value ...]

Ch. 5 tape (Table 5.1), T = 0.5 N, the run defaults for the mesh. For each roller it prints the
closed-form state and land line load, the finite-element line loads of the interior lands (the
whole land more than 4 C from the tape edges) at the wrap centre, their error, the contact
pattern seen across the central land, the worst penetration, DOFs, Newton iterations and time.
The recorded output is runs/recorded/verify_dry_contact.txt.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from mpi4py import MPI

from solver import metrics
from solver.analytic import dry_contact
from solver.pipeline import solve_steady, summary
from solver.scene import load_scene

CH5_TAPE = ["tape.youngs_modulus=9 GPa", "tape.poisson_ratio=0.3", "tape.density=3000",
            "tape.thickness=6.4 um", "tape.width=12.7 mm", "tape.length=7.23 mm",
            "roller.radius=7.615 mm", "operation.tension=0.5 N", "operation.tape_speed=0",
            "contact.model=rigid"]
ROLLERS = [(50, 300), (300, 50), (600, 600), (137, 245)]
STATE_NAMES = {1: "corners", 2: "corners+centre line", 3: "corners+patch"}


def check(land_um: float, groove_um: float, overrides: list[str]) -> dict:
    scene = load_scene(None, CH5_TAPE + [f"roller.land_width={land_um} um",
                                         f"roller.groove_width={groove_um} um", *overrides])
    t, r = scene.tape, scene.roller
    exact = dry_contact(t.youngs_modulus, t.poisson_ratio, t.thickness, r.radius,
                        scene.operation.tension, t.width, r.land_width, r.groove_width)
    start = time.perf_counter()
    result = solve_steady(scene, MPI.COMM_WORLD)
    figures = summary(result)
    margin = 4 * exact.C
    inner = [k for k, (_, y0, y1) in enumerate(result.domain.lands) if y0 > margin and y1 < t.width - margin]
    loads = np.array([figures["lands"][k]["contact_line_load_N_per_m"] for k in inner])
    errors = loads / exact.land_line_load - 1
    pattern = metrics.contact_pattern(result.problem, result.data, inner[len(inner) // 2],
                                      0.5 * (r.wrap_start + r.wrap_end))
    return dict(roller=f"({land_um:g}, {groove_um:g})", state=exact.state, fe_state=pattern.state,
                closed=exact.land_line_load, fe_min=loads.min(), fe_max=loads.max(),
                err=np.abs(errors).max(), n_inner=len(inner), pen=figures["max_penetration_m"],
                dofs=figures["mesh"]["dofs"]["w"], its=figures["solver"]["newton_iterations"],
                time=time.perf_counter() - start, balance=figures["force_balance_residual"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    rows = [check(lw, gw, args.overrides) for lw, gw in ROLLERS]
    if comm.rank == 0:
        print(f"ranks {comm.size}; mesh overrides {args.overrides or 'none (run defaults)'}")
        print("| (2LL, 2LG) um | state: closed form / FE | closed form N/m | FE interior lands N/m "
              "| max error | worst penetration | DOFs | Newton its | time s | force balance |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['roller']} | {STATE_NAMES[r['state']]} / {STATE_NAMES[r['fe_state']]} "
                  f"| {r['closed']:.5f} | {r['fe_min']:.5f} - {r['fe_max']:.5f} ({r['n_inner']} lands) "
                  f"| {100 * r['err']:.3f} % | {1e9 * r['pen']:.1f} nm | {r['dofs']} | {r['its']} "
                  f"| {r['time']:.1f} | {r['balance']:.1e} |")


if __name__ == "__main__":
    main()
