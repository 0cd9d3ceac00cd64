#!/usr/bin/env python3
"""Where the traction ratio's mesh error comes from: the wrap's load budget and the land edge's
contact, level by level.

    mpirun -n 2 python traction_budget.py [SCENE.toml] [--factors 1 0.707 0.5] [--sizes all|edges] [--set ...]

The belt-wrap pull-down T/R over the wrap is carried by the air, the contact, the hoop stiffness
and the supports (summary.json's force_balance_N). The traction ratio is the contact's share, so
where the air carries most of it the traction ratio is a small remainder: a relative error e in
the air's share moves the traction ratio by about (air / contact) e. For each mesh factor
(``--sizes all``: every [numerics] size times it, as refinement_study.py; ``edges``: only the
land edges, h_land_edge and h_groove_edge), one row: the shares of the wrap load, that
amplification, the changes of the traction ratio and of the air's share from the level before
(each relative) and, on the centre land at the wrap centre, the clearance at the land edge, the
width of the edge contact (where h < sigma), the width of the band in it where h is below the
film floor (what seals the air over the land) and how many edge cells the contact spans.

A level that does not converge is a row that says why, and the script exits with status 1; a
bad argument exits with status 2 before any solve. Recorded output: the three Ch. 4 full-width
geometries, runs/recorded/traction_budget_ch4.txt.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys

from mpi4py import MPI

from refinement_study import failure_row
from refinement_study import level as refinement_level
from solver import metrics
from solver.pipeline import centre_land
from solver.refinement import mesh_sizes, scaled_overrides
from solver.scene import SceneError, load_scene

EDGE_SIZES = ("h_land_edge", "h_groove_edge")


def size_overrides(numerics, factor: float, which: str) -> list[str]:
    """``--set`` overrides for the mesh sizes ``which`` ("all" or "edges") times ``factor``."""
    sizes = mesh_sizes(numerics)
    if which == "edges":
        sizes = {k: v for k, v in sizes.items() if k in EDGE_SIZES}
    return scaled_overrides(sizes, factor)


def budget(f: dict) -> dict:
    """metrics.load_shares of the figures ``f``."""
    return metrics.load_shares(f["force_balance_N"])


def edge_contact(result) -> dict:
    """{"edge": metrics.edge_contact of the centre land (the flying point's) at the wrap centre}."""
    t = result.domain.tags
    e = metrics.edge_contact(result.problem, result.data, centre_land(result.domain),
                             0.5 * (t.wrap_start + t.wrap_end))
    return {"edge": dataclasses.asdict(e)}


def level(scene_path, overrides, factor, which):
    """refinement_study.level with the edge contact added, ``which`` sizes times ``factor``."""
    if which == "edges":
        edges = size_overrides(load_scene(scene_path, overrides).numerics, factor, which)
        return refinement_level(scene_path, overrides + edges, 1.0, extra=edge_contact)
    return refinement_level(scene_path, overrides, factor, extra=edge_contact)


def row(factor: float, f: dict, previous: dict | None, t: float) -> str:
    """One level's table row; changes against ``previous`` (None: the first level)."""
    b, e = budget(f), f["edge"]
    changes = "| - | - | - "
    if previous is not None:
        pb = budget(previous)
        d_tr = (f["traction_ratio"] - previous["traction_ratio"]) / previous["traction_ratio"]
        d_air = (b["air"] - pb["air"]) / pb["air"]
        ratio = f"{d_tr / d_air:.1f}" if d_air != 0 else "-"
        changes = f"| {100 * d_tr:+.2f} % | {100 * d_air:+.3f} % | {ratio} "
    cells = e["width_m"] / e["edge_cell_m"]
    return (f"| {factor:g} | {f['mesh']['dofs']['w'] + f['mesh']['dofs']['p']} "
            f"| {f['traction_ratio']:.5f} | {b['air']:.4f} | {b['contact']:.4f} | {b['hoop']:.4f} "
            f"| {b['amplification']:.2f} {changes}"
            f"| {1e9 * e['clearance_m']:.1f} | {1e6 * e['width_m']:.2f} "
            f"| {1e6 * e['seal_width_m']:.2f} "
            f"| {1e6 * e['edge_cell_m']:.2f} ({cells:.2f}) | {f['solver']['newton_iterations']} | {t:.1f} |")


HEADER = ("| factor | dofs | traction ratio | air share | contact share | hoop share | air / contact "
          "| traction change | air share change | their ratio | centre land: edge clearance nm "
          "| edge contact width um | sealed width um | edge cell um (cells across it) | Newton | time s |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", nargs="?")
    parser.add_argument("--factors", type=float, nargs="+", default=[1.0, 0.707, 0.5])
    parser.add_argument("--sizes", choices=("all", "edges"), default="all",
                        help="which mesh sizes the factors scale (default: all)")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    if any(not factor > 0 for factor in args.factors):
        parser.error(f"--factors must be > 0, got {args.factors}")
    try:
        base = load_scene(args.scene, args.overrides)
        for factor in args.factors:
            load_scene(args.scene, args.overrides + size_overrides(base.numerics, factor, args.sizes))
    except SceneError as err:
        parser.error(str(err))
    say = print if MPI.COMM_WORLD.rank == 0 else (lambda *a: None)
    say(f"# sizes scaled: {args.sizes}; changes from the level before")
    say(HEADER)
    say("|" + "---|" * (HEADER.count("|") - 1))
    previous, failed = None, 0
    for factor in args.factors:
        f, t, why = level(args.scene, args.overrides, factor, args.sizes)
        if f is None:
            failed += 1
            say(failure_row(t, why, factor))
            previous = None
            continue
        say(row(factor, f, previous, t))
        previous = f
    if failed:
        say(f"\n{failed} of {len(args.factors)} levels did not converge.")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
