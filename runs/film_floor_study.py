#!/usr/bin/env python3
"""Sensitivity to the film floor: the summary figures against ``air.film_floor``, the floor of
the film thickness in the Reynolds coefficients, on one or more mesh levels.

    mpirun -n 2 python film_floor_study.py [SCENE.toml] [--floors 5 10 20 40] [--factors 1 0.707] [--set ...]

Where the tape rests on the asperities (h below a few nm, or negative: the edge lands through
the wrap) the film coefficients use the smoothed max(h, floor); what flows there is set by the
floor, not by the Reynolds equation (PHYSICS.md asks for this sensitivity). For every floor [nm]
and mesh factor (every [numerics] size times it, as refinement_study.py), one row: traction
ratio, flying height, wrap-centre overpressure and the land contact forces, each relative to the
scene's own floor at the same factor (solved first, whether --floors lists it or not); the
smallest (p - pa)/BWP anywhere and its change from the coarser factor before it (the same
floor); Newton iterations and time. A level that does not
converge is a row that says why, and the script exits with status 1. Recorded output: the
default scene, runs/recorded/film_floor_default.txt; the (50, 450) and (600, 50) um single-land
cells, runs/recorded/film_floor_single_land.txt; the (250, 250) um full width,
runs/recorded/film_floor_ch4_250_250.txt.
"""
from __future__ import annotations

import argparse
import itertools
import sys

from mpi4py import MPI

from refinement_study import FIGURES, failure_row, level
from solver.refinement import scaled_sizes
from solver.scene import SceneError, load_scene


def floor_override(floor_nm: float) -> str:
    return f"air.film_floor={floor_nm!r} nm"


def relative(f: dict, ref: dict | None) -> dict:
    """Relative changes of FIGURES and of the land contact forces (the largest change over the
    lands, relative to the largest force) of ``f`` against ``ref`` (None: nothing to compare).
    Where the reference is 0 (no traction, no contact) the change is absolute, under the key
    with "_abs" appended."""
    if ref is None:
        return {}
    forces = [land["contact_force_N"] for land in f["lands"]]
    ref_forces = [land["contact_force_N"] for land in ref["lands"]]
    pairs = {k: (f[k] - ref[k], abs(ref[k])) for k in FIGURES}
    pairs["lands"] = (max(abs(a - b) for a, b in zip(forces, ref_forces)),
                      max(abs(v) for v in ref_forces))
    return {k if scale > 0 else f"{k}_abs": diff / scale if scale > 0 else diff
            for k, (diff, scale) in pairs.items()}


def row(floor_nm: float, factor: float, f: dict, change: dict, low_change: float | None, t: float,
        own: bool = False) -> str:
    """One level's table row; ``change`` from :func:`relative` ("ref" where ``own``, "-" where
    the scene's own floor did not converge at this factor), ``low_change`` the change of the
    smallest (p - pa)/BWP from the coarser level (None: the first level of this floor)."""
    empty = "ref" if own else "-"

    def pct(key, sign="+"):
        if f"{key}_abs" in change:
            return f"{change[key + '_abs']:{sign}.3g} from 0"
        return f"{100 * change[key]:{sign}.2f} %" if key in change else empty
    lands = pct("lands", sign="")
    low = f["air_overpressure_min_over_bwp"]
    y_low = 1e3 * f["air_pressure_min_point_m"][1]
    step = "" if low_change is None else f"{low_change:+.3f}"
    return (f"| {floor_nm:g} | {factor:g} | {f['mesh']['dofs']['w'] + f['mesh']['dofs']['p']} "
            f"| {f['solver']['newton_iterations']} | {f['traction_ratio']:.4f} ({pct('traction_ratio')}) "
            f"| {1e9 * f['flying_height_m']:.1f} ({pct('flying_height_m')}) "
            f"| {f['air_overpressure_over_bwp_centre']:.4f} ({pct('air_overpressure_over_bwp_centre')}) "
            f"| {lands} | {low:.3f} at y = {y_low:.4g} mm | {step} | {t:.1f} |")


def checked(args) -> float:
    """The scene's own floor [nm] (the listed value where --floors holds it), every (floor,
    factor) scene validated first (SceneError)."""
    base = load_scene(args.scene, args.overrides)
    for floor, factor in itertools.product(args.floors, args.factors):
        load_scene(args.scene, args.overrides + [floor_override(floor)]
                   + scaled_sizes(base.numerics, factor))
    own = base.air.film_floor * 1e9
    return next((v for v in args.floors if abs(v - own) <= 1e-9 * own), own)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", nargs="?")
    parser.add_argument("--floors", type=float, nargs="+", default=[5.0, 10.0, 20.0, 40.0],
                        help="film floors, nm")
    parser.add_argument("--factors", type=float, nargs="+", default=[1.0, 0.707])
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    try:
        own = checked(args)
    except SceneError as err:
        parser.error(str(err))
    say = print if MPI.COMM_WORLD.rank == 0 else (lambda *a: None)
    say(f"# the scene's own floor: {own:g} nm; changes relative to it at the same mesh factor")
    say("| floor nm | factor | dofs | Newton | traction ratio | flying height nm | (p-pa)/BWP centre "
        "| land contact forces | min (p-pa)/BWP anywhere | its change from the coarser level | time s |")
    say("|---|---|---|---|---|---|---|---|---|---|---|")
    floors = [own] + sorted(v for v in args.floors if v != own)  # the reference first, always
    results, failed = {}, 0
    for floor in floors:
        previous = None
        for factor in args.factors:
            f, t, why = level(args.scene, args.overrides + [floor_override(floor)], factor)
            if f is None:
                failed += 1
                say(failure_row(t, why, floor, factor))
                previous = None
                continue
            results[floor, factor] = f
            is_own = floor == own
            ref = None if is_own else results.get((own, factor))
            low = f["air_overpressure_min_over_bwp"]
            say(row(floor, factor, f, relative(f, ref), None if previous is None else low - previous,
                    t, own=is_own))
            previous = low
    if failed:
        say(f"\n{failed} of {len(floors) * len(args.factors)} levels did not converge.")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
