#!/usr/bin/env python3
"""Mesh refinement on a scene: the summary figures against the mesh size, observed order and an
error estimate for the default mesh (Richardson extrapolation from the finest three levels).

    mpirun -n 2 python refinement_study.py [SCENE.toml] [--factors 2 1.414 1 0.707] [--set ...]

It also samples (p - pa)/BWP along the centre land (801 points over the tape length) and counts
its local extrema (changes below 1e-3 BWP ignored) and its sub-ambient minimum: spurious
oscillations of the Reynolds solution would show as extrema that multiply, or grow, under
refinement.

It also prints the smallest air pressure anywhere in the film ((p - pa)/BWP, and its y): on the
default scene it sits at the wrap exit of the lands by the tape's edges, not on the centre land.

Every mesh size of [numerics] (h_land_edge, h_land, h_groove, h_wrap_line, h_wrap, h_free, and
h_groove_edge, h_wrap_exit where set) is multiplied by the factor; factor 1 is the scene's own
mesh. The growth is kept, so the levels are not similar meshes: halving the sizes adds fewer
cells to the graded zones than to the rest (about 1.15 times the cells per level of 1.414 on
the default scene), and the observed order is that of the sizes the factor sets, not of a
uniform refinement (README, Ch. 4: the error the project states takes a reference graded at
growth 1.3 for it). The factors must decrease (coarse to fine). A level that does not converge is a
row that says why; the others are still solved, the Richardson estimate takes the finest three
converged levels where they are refined by one ratio, and the script exits with status 1.
Recorded output for the default scene: runs/recorded/refinement_default.txt.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from mpi4py import MPI

from solver import metrics
from solver.nonlinear import SolverError
from solver.pipeline import flying_point, solve_steady, summary
from solver.refinement import richardson, scaled_sizes
from solver.scene import load_scene

FIGURES = ("traction_ratio", "flying_height_m", "air_overpressure_over_bwp_centre")


def failure_row(seconds: float, why: str, *labels: float) -> str:
    """The table row of a level that did not converge: its labels (factor, floor, ...), then why."""
    return "".join(f"| {v:g} " for v in labels) + f"| did not converge after {seconds:.1f} s: {why} |"


def level(path, overrides, factor, extra=None):
    """(summary figures, seconds, why it failed or "") of the scene at ``factor`` times its mesh
    sizes; ``extra(result)``, a dict, is added to the figures."""
    base = load_scene(path, overrides)
    sizes = scaled_sizes(base.numerics, factor)
    start = time.perf_counter()
    try:
        result = solve_steady(load_scene(path, overrides + sizes), MPI.COMM_WORLD)
    except SolverError as err:
        return None, time.perf_counter() - start, err.diagnosis
    figures = summary(result)
    elapsed = time.perf_counter() - start
    figures["oscillation"] = centre_land_profile(result)
    if extra is not None:
        figures.update(extra(result))
    return figures, elapsed, ""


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


def finest_three(converged) -> tuple[list, float] | None:
    """The finest three of the converged levels (``converged``: (figures, factor) pairs, coarse
    to fine) and their refinement ratio, or None where there are not three, or they are not
    refined by one ratio."""
    done = converged[-3:]
    if len(done) < 3:
        return None
    (_, f1), (_, f2), (_, f3) = done
    if abs((f1 / f2) / (f2 / f3) - 1) > 0.01:
        return None
    return [r for r, _ in done], f2 / f3


def error_estimate(rows, converged, key, ratio) -> str:
    """The default mesh's relative error against the Richardson extrapolation from ``rows`` (the
    finest three converged levels, refined by ``ratio``), or, where they are not in the
    asymptotic range (order nan or outside [0.5, 8]), the largest relative change between them,
    said as such. ``converged``: (figures, factor) of every converged level, where the default
    mesh's (factor 1) is looked up."""
    values = [r[key] for r in rows]
    order, extrapolated = richardson(values, ratio)
    default = next((r[key] for r, fac in converged if fac == 1.0), float("nan"))
    if 0.5 <= order <= 8:
        return (f"observed order {order:.2f}, extrapolated {extrapolated:.6g}, default mesh "
                f"{default:.6g} (error estimate {abs(default - extrapolated) / abs(extrapolated):.2%})")
    spread = max(values) - min(values)
    return (f"not in the asymptotic range (order {order:.2f}): finest three {', '.join(f'{v:.6g}' for v in values)}, "
            f"default mesh {default:.6g}, spread {spread / abs(values[-1]):.2%} of the finest (no asymptotic error estimate)")


def row(factor, f, t) -> str:
    """One level's table row."""
    low = f.get("air_overpressure_min_over_bwp", 0.0)
    y_low = 1e3 * f["air_pressure_min_point_m"][1] if "air_pressure_min_point_m" in f else 0.0
    return (f"| {factor:g} | {1e6 * f['scene']['numerics']['h_land_edge']:.1f} | {f['mesh']['cells']} "
            f"| {f['mesh']['dofs']['w']} + {f['mesh']['dofs']['p']} | {f['traction_ratio']:.4f} "
            f"| {1e9 * f['flying_height_m']:.1f} | {f['air_overpressure_over_bwp_centre']:.4f} "
            f"| {f['oscillation']['extrema']} | {f['oscillation']['min']:.4f} "
            f"| {low:.3f} at y = {y_low:.4g} mm | {t:.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", nargs="?")
    parser.add_argument("--factors", type=float, nargs="+", default=[2.0, 1.414, 1.0, 0.707])
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    if any(b >= a for a, b in zip(args.factors, args.factors[1:])) or min(args.factors) <= 0:
        parser.error(f"--factors {' '.join(f'{f:g}' for f in args.factors)}: positive and "
                     "decreasing, coarse to fine (the last three converged are the finest)")
    say = print if MPI.COMM_WORLD.rank == 0 else (lambda *a: None)
    rows, failed = [], 0
    say("| factor | h_land_edge um | cells | dofs w + p | traction ratio | flying height nm "
        "| (p-pa)/BWP centre | extrema along centre land | min (p-pa)/BWP centre land "
        "| min (p-pa)/BWP anywhere | time s |")
    say("|---|---|---|---|---|---|---|---|---|---|---|")
    for factor in args.factors:
        f, t, why = level(args.scene, args.overrides, factor)
        rows.append(f)
        if f is None:
            failed += 1
            say(failure_row(t, why, factor))
            continue
        say(row(factor, f, t))
    converged = [(r, fac) for r, fac in zip(rows, args.factors) if r is not None]
    finest = finest_three(converged)
    if finest is not None:
        levels, ratio = finest
        say(f"\nRichardson from the finest three converged levels (refinement ratio {ratio:.3f}):")
        for key in FIGURES:
            say(f"- {key}: {error_estimate(levels, converged, key, ratio)}")
    elif len(rows) >= 3:
        say("\nNo Richardson estimate: fewer than three converged levels refined by one ratio.")
    if failed:
        say(f"\n{failed} of {len(rows)} levels did not converge.")
        sys.exit(1)


if __name__ == "__main__":
    main()
