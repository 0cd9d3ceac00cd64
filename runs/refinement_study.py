#!/usr/bin/env python3
"""Mesh refinement on a scene: the summary figures against the mesh size, observed order and an
error estimate for the default mesh (Richardson extrapolation from the finest three levels).

    mpirun -n 2 python refinement_study.py [SCENE.toml] [--factors 2 1.414 1 0.707] [--set ...]

It also samples (p - pa)/BWP along the centre land (801 points over the tape length) and counts
its local extrema (changes below 1e-3 BWP ignored) and its sub-ambient minimum: spurious
oscillations of the Reynolds solution would show as extrema that multiply, or grow, under
refinement.

Every mesh size of [numerics] (h_land_edge, h_land, h_groove, h_wrap_line, h_wrap, h_free) is
multiplied by the factor; factor 1 is the scene's own mesh. Recorded output for the default
scene: runs/recorded/refinement_default.txt.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from mpi4py import MPI

from solver import metrics
from solver.pipeline import flying_point, solve_steady, summary
from solver.refinement import richardson, scaled_sizes
from solver.scene import load_scene

FIGURES = ("traction_ratio", "flying_height_m", "air_overpressure_over_bwp_centre")


def level(path, overrides, factor):
    base = load_scene(path, overrides)
    sizes = scaled_sizes(base.numerics, factor)
    start = time.perf_counter()
    result = solve_steady(load_scene(path, overrides + sizes), MPI.COMM_WORLD)
    figures = summary(result)
    elapsed = time.perf_counter() - start
    figures["oscillation"] = centre_land_profile(result)
    return figures, elapsed


def centre_land_profile(result, n: int = 801, ignore: float = 1e-3) -> dict:
    """Local extrema and minimum of (p - pa)/BWP along the centre land (the flying point's y)."""
    if not result.problem.with_air:
        return {"extrema": 0, "min": 0.0}
    _, y = flying_point(result)
    x = np.linspace(0.0, result.domain.tags.length, n)
    p = metrics.point_values(result.problem.p, np.column_stack([x, np.full(n, y)]))
    return {"extrema": count_extrema(p, ignore), "min": float(p.min())}


def count_extrema(values: np.ndarray, ignore: float) -> int:
    """Interior local extrema of a sampled profile, ignoring wiggles smaller than ``ignore``."""
    count, last, direction = 0, values[0], 0
    for v in values[1:]:
        step = v - last
        if abs(step) < ignore:
            continue
        d = 1 if step > 0 else -1
        if direction and d != direction:
            count += 1
        direction, last = d, v
    return count


def error_estimate(rows, factors, key, ratio) -> str:
    """The default mesh's relative error against the Richardson extrapolation, or, where the
    finest three levels are not in the asymptotic range (order nan or outside [0.5, 8]), the
    largest relative change between them, said as such."""
    values = [r[key] for r in rows[-3:]]
    order, extrapolated = richardson(values, ratio)
    default = next((r[key] for r, fac in zip(rows, factors) if fac == 1.0), float("nan"))
    if 0.5 <= order <= 8:
        return (f"observed order {order:.2f}, extrapolated {extrapolated:.6g}, default mesh "
                f"{default:.6g} (error estimate {abs(default - extrapolated) / abs(extrapolated):.2%})")
    spread = max(values) - min(values)
    return (f"not in the asymptotic range (order {order:.2f}): finest three {', '.join(f'{v:.6g}' for v in values)}, "
            f"default mesh {default:.6g}, spread {spread / abs(values[-1]):.2%} of the finest (error bound)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", nargs="?")
    parser.add_argument("--factors", type=float, nargs="+", default=[2.0, 1.414, 1.0, 0.707])
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    say = print if MPI.COMM_WORLD.rank == 0 else (lambda *a: None)
    rows = []
    say("| factor | h_land_edge um | cells | dofs w + p | traction ratio | flying height nm "
        "| (p-pa)/BWP centre | extrema along centre land | min (p-pa)/BWP | time s |")
    say("|---|---|---|---|---|---|---|---|---|---|")
    for factor in args.factors:
        f, t = level(args.scene, args.overrides, factor)
        rows.append(f)
        say(f"| {factor:g} | {1e6 * f['scene']['numerics']['h_land_edge']:.1f} | {f['mesh']['cells']} "
            f"| {f['mesh']['dofs']['w']} + {f['mesh']['dofs']['p']} | {f['traction_ratio']:.4f} "
            f"| {1e9 * f['flying_height_m']:.1f} | {f['air_overpressure_over_bwp_centre']:.4f} "
            f"| {f['oscillation']['extrema']} | {f['oscillation']['min']:.4f} | {t:.1f} |")
    if len(rows) >= 3:
        ratio = args.factors[-2] / args.factors[-1]
        say(f"\nRichardson from the finest three levels (refinement ratio {ratio:.3f}):")
        for key in FIGURES:
            say(f"- {key}: {error_estimate(rows, args.factors, key, ratio)}")

if __name__ == "__main__":
    main()
