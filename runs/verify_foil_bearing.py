#!/usr/bin/env python3
"""The classical foil bearing: smooth roller, wide tape, against h0 = 0.643 R (6 mu U / T')^(2/3).

    mpirun -n 2 python verify_foil_bearing.py

Part 1 (verification): incompressible, no slip, no hoop stiffness (the classical theory has
none), a 40 mm wide tape so side leakage is small; the central clearance must be within 3 % of
h0 for three (R, T, V) triples. Part 2 (findings): how compressibility, slip, the hoop
stiffness and bending move it, one effect at a time on the first triple. Recorded output:
runs/recorded/verify_foil_bearing.txt.
"""
from __future__ import annotations

import time

from mpi4py import MPI

from solver.pipeline import solve_steady, summary
from solver.scene import load_scene
from solver.sequencing import foil_bearing_clearance

SMOOTH = ["roller.grooved=false", "tape.width=40 mm", "numerics.h_land_edge=100 um",
          "numerics.h_land=2 mm", "numerics.h_wrap_line=20 um", "numerics.h_wrap=200 um",
          "numerics.h_free=200 um", "numerics.growth=1.2"]
CLASSICAL = ["air.compressible=false", "air.slip=none", "analysis.hoop_stiffness=false"]
TRIPLES = [("7.5 mm", "0.7 N", "6 m/s"), ("7.5 mm", "0.35 N", "6 m/s"), ("15 mm", "0.7 N", "4 m/s")]
EFFECTS = {
    "classical (incompressible, no slip, no hoop)": [],
    "+ compressible": ["air.compressible=true"],
    "+ slip (pressure-dependent)": ["air.slip=pressure-dependent"],
    "+ hoop stiffness": ["analysis.hoop_stiffness=true"],
    "bending x0.01 (E/100, hoop off)": ["tape.youngs_modulus=50 MPa"],
}


def foil(radius, tension, speed, extra=()):
    # the same wrap angle (and span) for every radius: the classical result needs a long wrap
    r_mm = float(radius.split()[0])
    span = [f"tape.length={7.1 * r_mm / 7.5} mm"]
    scene = load_scene(None, SMOOTH + CLASSICAL + span + [f"roller.radius={radius}", f"operation.tension={tension}",
                                                          f"operation.tape_speed={speed}", *extra])
    start = time.perf_counter()
    figures = summary(solve_steady(scene, MPI.COMM_WORLD))
    return figures, foil_bearing_clearance(scene), time.perf_counter() - start


def main() -> None:
    say = print if MPI.COMM_WORLD.rank == 0 else (lambda *a: None)
    say("| R | T | V | h0 (classical) nm | h FE nm | h/h0 | (p-pa)/BWP centre | Newton its | time s |")
    say("|---|---|---|---|---|---|---|---|---|")
    for radius, tension, speed in TRIPLES:
        f, h0, t = foil(radius, tension, speed)
        h = f["flying_height_m"]
        say(f"| {radius} | {tension} | {speed} | {1e9 * h0:.1f} | {1e9 * h:.1f} | {h / h0:.4f} "
            f"| {f['air_overpressure_over_bwp_centre']:.3f} | {f['solver']['newton_iterations']} | {t:.1f} |")
    say("\nFindings, first triple (R 7.5 mm, T 0.7 N, 6 m/s, Table 4.1 tape), one change at a time:")
    say("| model | h FE nm | h/h0 |")
    say("|---|---|---|")
    for name, extra in EFFECTS.items():
        f, h0, _ = foil(*TRIPLES[0], extra)
        say(f"| {name} | {1e9 * f['flying_height_m']:.1f} | {f['flying_height_m'] / h0:.4f} |")


if __name__ == "__main__":
    main()
