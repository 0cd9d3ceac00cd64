#!/usr/bin/env python3
"""The Ch. 4 full-width findings, this project's numbers beside the text's.

    mpirun -n 2 python ch4_findings.py [--set table.key=value ...]

For the three rollers of Fig. 4.3-4.4 (Table 4.1 tape, T = 0.7 N, 6 m/s) it prints the air
overpressure at the wrap centre over BWP (text: ~0.8, ~1.0, ~1.2), the largest contact pressure
over BWP (text: edge contact above 10 BWP for (300, 500)), and the outermost against the central
land loads, with the Newton iterations (those on the sequencing's coarse mesh) and the solve
time. Recorded output: runs/recorded/ch4_findings.txt.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from mpi4py import MPI

from solver.pipeline import solve_steady, summary
from solver.scene import load_scene

HERE = Path(__file__).resolve().parent
SCENES = {"ch4_full_width_300_500.toml": 0.8, "ch4_full_width_500_300.toml": 1.0,
          "ch4_full_width_250_250.toml": 1.2}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    say = print if MPI.COMM_WORLD.rank == 0 else (lambda *a: None)
    say("| (2LL, 2LG) um | (p-pa)/BWP centre: text / here | max pc/BWP | traction ratio "
        "| flying height nm | land loads N/m, contact / air: outermost full land | central land "
        "| Newton its (coarse mesh) | solve s |")
    say("|---|---|---|---|---|---|---|---|---|")
    for name, text in SCENES.items():
        scene = load_scene(HERE / name, args.overrides)
        f = summary(solve_steady(scene, MPI.COMM_WORLD))
        lands = [land for land in f["lands"]
                 if land["y_max_m"] - land["y_min_m"] > 0.99 * scene.roller.land_width]
        outer, centre = lands[0], lands[len(lands) // 2]
        geometry = f"({1e6 * scene.roller.land_width:.0f}, {1e6 * scene.roller.groove_width:.0f})"
        say(f"| {geometry} | ~{text} / {f['air_overpressure_over_bwp_centre']:.3f} "
            f"| {f['contact_pressure_max_over_bwp']:.1f} | {f['traction_ratio']:.3f} "
            f"| {1e9 * f['flying_height_m']:.0f} "
            f"| {outer['contact_line_load_N_per_m']:.3f} / {outer['air_line_load_N_per_m']:.3f} "
            f"| {centre['contact_line_load_N_per_m']:.3f} / {centre['air_line_load_N_per_m']:.3f} "
            f"| {f['solver']['newton_iterations']} ({f['solver']['coarse_mesh_newton_iterations']}) "
            f"| {f['solver']['solve_time_s']:.0f} |")


if __name__ == "__main__":
    main()
