#!/usr/bin/env python3
"""Single-land cell against the full width (Ch. 4.4, Fig. 4.5-4.7): the interior land of both.

    mpirun -n 2 python cell_vs_full_width.py [--geometries 50_50,50_450,600_50]
        [--speeds 0.5,2,6] [--domains single-land,full-width] [--out DIR]
        [--set table.key=value ...] [--import-summary SUMMARY.json ...] [--table-only]
        [PETSc options]

For each geometry (2LL_2LG in um; scene ``runs/ch4_single_land_<2LL>_<2LG>.toml``: Table 4.2
tape, T = 0.5 N) and each speed V [m/s] it solves the single-land cell (the scene as it is) and
the full-width tape (the same scene with ``analysis.domain = "full-width"``; tape, roller,
air, contact and mesh parameters unchanged). Within one geometry and domain the speeds are
solved in increasing order on one mesh, each warm-started from the previous one
(``TapeProblem.retarget`` + ``continuation.solve(start_fraction=V_prev / V)``, as the traction
map does); a failed solve is recorded and the next speed starts from rest.

Like with like: the figures are those of one land, the land of the cell and, in the full width,
the land nearest the tape centre y = Ly/2 (the land of ``flying_height_m``):

* ``traction share`` = C_k / (BWP L_wrap p): the land's contact force in the wrap C_k [N]
  (``lands[k].contact_force_N`` of the summary) over the belt-wrap load on its pitch
  p = 2LL + 2LG. BWP = T/(R Ly) is the same in both (the cell keeps the tape's width Ly), and
  the cell is one pitch wide (-(LL+LG) <= y <= LL+LG, symmetry lines at the groove centres), so
  for the cell this is its ``traction_ratio``. For the full width it is the local traction of
  the centre land; the tape's own ``traction_ratio`` (all lands, edge lands included, over the
  whole width Ly) is printed beside it.
* ``h`` [nm]: the clearance at the wrap centre, land centre (``flying_height_m``).
* ``p`` [BWP]: the largest (p - pa)/BWP across the land on the wrap-centre node column (the
  summary's ``air_overpressure_over_bwp_centre`` restricted to that land; for the cell the two
  are the same, the grooves being ambient).
* ``q_c``, ``q_a`` [N/m]: the land's contact and air line loads at the wrap centre
  (``lands[k].contact_line_load_N_per_m``, ``air_line_load_N_per_m``).
* wall time [s] of each solve (the first speed of a chain includes meshing and the dry solve).

Rank 0 keeps every solve in DIR/cell_vs_full_width.json (default
results/cell_vs_full_width), written after each one; a rerun skips the solves already there
with the same scene (every value in SI, [output] excepted), so an interrupted run continues,
and prints the comparison table of all it has. ``--import-summary`` adds a solve made by
run_full_width.py on one of these scenes (matched by the same hash of its summary's scene; its
(p - pa)/BWP is the summary's maximum over the whole wrap-centre line). Exit status: 0 done (failed solves included,
counted), 2 bad input.
"""
from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import os
import sys
import time
from pathlib import Path

from run_full_width import comma_numbers, petsc_options, split_petsc, warn_unread

HERE = Path(__file__).resolve().parent
GEOMETRIES = ("50_50", "50_450", "600_50")
SPEEDS = (0.5, 2.0, 6.0)
DOMAINS = ("single-land", "full-width")
RECORD = "cell_vs_full_width.json"


def _choices(allowed):
    """argparse type: a comma-separated list of names from ``allowed`` (an empty entry is refused
    as a slip, as run_full_width.comma_numbers does for the speeds)."""
    def parse(text: str):
        values = [v.strip() for v in text.split(",")]
        if any(v not in allowed for v in values):
            raise argparse.ArgumentTypeError(f"{text!r}: expected one of {', '.join(allowed)}")
        return values
    return parse


def parse_args(argv: list[str]):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--geometries", type=_choices(GEOMETRIES), default=list(GEOMETRIES),
                        help="comma list of 2LL_2LG [um] (scenes runs/ch4_single_land_*.toml)")
    parser.add_argument("--speeds", type=comma_numbers, default=list(SPEEDS), help="comma list [m/s]")
    parser.add_argument("--domains", type=_choices(DOMAINS), default=list(DOMAINS),
                        help="which to solve (the table pairs what the record holds)")
    parser.add_argument("--out", default="results/cell_vs_full_width", help="record directory")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="TABLE.KEY=VALUE", help="override a scene value (both domains)")
    parser.add_argument("--table-only", action="store_true",
                        help="solve nothing: print the table of what the record holds")
    parser.add_argument("--import-summary", action="append", default=[], metavar="SUMMARY.json",
                        help="add a solve made by run_full_width.py (its summary.json) to the record "
                        "(repeatable; its scene must be one of this run's, --set included)")
    own, petsc_args = split_petsc(argv)
    args = parser.parse_args(own)
    for text in args.overrides:
        key = text.split("=", 1)[0].strip()
        if key in ("analysis.domain", "operation.tape_speed", "operation.roller_speed"):
            parser.error(f"--set {text!r}: {key} is set by the script (--domains, --speeds)")
    return args, petsc_args


def scene_for(geometry: str, domain: str, speed: float, overrides: list[str]):
    """The scene of one solve: the geometry's single-land scene with the domain and speed."""
    from solver.mesh import geometry_params
    from solver.scene import load_scene
    scene = load_scene(HERE / f"ch4_single_land_{geometry}.toml",
                       [*overrides, f"analysis.domain={domain}", f"operation.tape_speed={speed!r}"])
    geometry_params(scene)  # the geometry's own checks before any gmsh call
    return scene


def scene_hash(scene) -> str:
    """Short hash of every scene value but [output]: a solve's identity on resume."""
    return _values_hash(scene.to_dict())


def _values_hash(values: dict) -> str:
    """scene_hash of a scene's to_dict() or of a summary's "scene"."""
    from solver.scene import identity_values
    text = json.dumps(identity_values(values), sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


# -- the figures of one land ----------------------------------------------------------------
def centre_land(domain) -> int:
    """Index of the land nearest the tape centre (the land of flying_height_m)."""
    t = domain.tags
    y_mid = 0.5 * (t.y_min + t.y_max)
    return min(range(len(t.lands)), key=lambda k: abs(0.5 * (t.lands[k][1] + t.lands[k][2]) - y_mid))


def land_overpressure(problem, y0: float, y1: float) -> float:
    """max (p - pa)/BWP over the Q nodes of the wrap-centre column with y0 <= y <= y1."""
    import numpy as np
    from mpi4py import MPI
    comm, t = problem.domain.comm, problem.domain.tags
    n = problem.Q.dofmap.index_map.size_local
    xy = problem.Q.tabulate_dof_coordinates()[:n, :2]
    centre = 0.5 * (t.wrap_start + t.wrap_end)
    gap = comm.allreduce(float(np.abs(xy[:, 0] - centre).min(initial=np.inf)), op=MPI.MIN)
    on = (np.abs(np.abs(xy[:, 0] - centre) - gap) < 1e-12) & (xy[:, 1] >= y0 - 1e-12) \
        & (xy[:, 1] <= y1 + 1e-12)
    return comm.allreduce(float(problem.p.x.array[:n][on].max(initial=-np.inf)), op=MPI.MAX)


def land_figures(result, figures: dict) -> dict:
    """The interior land's figures (see the module docstring) from a summary ``figures``."""
    scene, t = result.scene, result.domain.tags
    k = centre_land(result.domain)
    land = figures["lands"][k]
    pitch = scene.roller.land_width + scene.roller.groove_width
    load = scene.belt_wrap_pressure * (t.wrap_end - t.wrap_start) * pitch
    return {"land_index": k, "lands": len(t.lands), "land_y_m": [land["y_min_m"], land["y_max_m"]],
            "traction_share": land["contact_force_N"] / load,
            "traction_ratio": figures["traction_ratio"],
            "flying_height_m": figures["flying_height_m"],
            "overpressure_over_bwp": land_overpressure(result.problem, land["y_min_m"], land["y_max_m"]),
            "overpressure_over_bwp_line_max": figures["air_overpressure_over_bwp_centre"],
            "contact_line_load_N_per_m": land["contact_line_load_N_per_m"],
            "air_line_load_N_per_m": land["air_line_load_N_per_m"],
            "contact_force_N": land["contact_force_N"],
            "edge_land_contact_line_load_N_per_m": _outermost_full(figures["lands"], scene)[
                "contact_line_load_N_per_m"],
            "cells": figures["mesh"]["cells"], "dofs": figures["mesh"]["dofs"],
            "force_balance_residual": figures["force_balance_residual"]}


def row_from_summary(path: Path, geometries, speeds, overrides) -> dict:
    """A record row from a run_full_width.py summary.json of one of the scenes of this run
    (raises ValueError otherwise). Its (p - pa)/BWP is the summary's maximum over the whole
    wrap-centre line (the land's own maximum is not in a summary): an upper bound of the land's."""
    figures = json.loads(Path(path).read_text())
    scene = figures["scene"]
    key = _values_hash(scene)
    for g in geometries:
        for d in DOMAINS:
            for v in speeds:
                if scene_hash(scene_for(g, d, v, overrides)) == key:
                    return _summary_row(figures, g, d, v, key)
    raise ValueError(f"--import-summary {path}: its scene is none of the scenes of this run "
                     "(geometries, domains, speeds and --set must match)")


def _summary_row(figures: dict, geometry: str, domain: str, speed: float, key: str) -> dict:
    lands, scene = figures["lands"], figures["scene"]
    y_mid = figures["flying_height_point_m"][1]  # the centre of the land nearest Ly/2
    k = min(range(len(lands)), key=lambda i: abs(0.5 * (lands[i]["y_min_m"] + lands[i]["y_max_m"]) - y_mid))
    r = scene["roller"]
    load = figures["belt_wrap_pressure_Pa"] * (r["wrap_end"] - r["wrap_start"]) \
        * (r["land_width"] + r["groove_width"])
    land = lands[k]
    full = [x for x in lands if x["y_max_m"] - x["y_min_m"] > 0.99 * r["land_width"]] or lands
    return dict(geometry=geometry, domain=domain, tape_speed_m_s=speed, scene_hash=key,
                warm_start=False, converged=bool(figures["converged"]), message="imported from a "
                "run_full_width.py summary.json; (p-pa)/BWP is the maximum over the wrap-centre line",
                land_index=k, lands=len(lands), land_y_m=[land["y_min_m"], land["y_max_m"]],
                traction_share=land["contact_force_N"] / load, traction_ratio=figures["traction_ratio"],
                flying_height_m=figures["flying_height_m"],
                overpressure_over_bwp=figures["air_overpressure_over_bwp_centre"],
                overpressure_over_bwp_line_max=figures["air_overpressure_over_bwp_centre"],
                contact_line_load_N_per_m=land["contact_line_load_N_per_m"],
                air_line_load_N_per_m=land["air_line_load_N_per_m"],
                contact_force_N=land["contact_force_N"],
                edge_land_contact_line_load_N_per_m=full[0]["contact_line_load_N_per_m"],
                cells=figures["mesh"]["cells"], dofs=figures["mesh"]["dofs"],
                force_balance_residual=figures["force_balance_residual"],
                newton_iterations=figures["solver"]["newton_iterations"],
                wall_time_s=figures["solver"]["wall_time_s"], ranks=figures["mesh"]["ranks"])


def _outermost_full(lands: list[dict], scene) -> dict:
    """The first land (lowest y) of the full land width (partial edge lands skipped)."""
    full = [x for x in lands if x["y_max_m"] - x["y_min_m"] > 0.99 * scene.roller.land_width]
    return (full or lands)[0]


# -- the solves -------------------------------------------------------------------------------
def solve_chain(geometry: str, domain: str, speeds: list[float], overrides: list[str], comm,
                skip: set, record) -> None:
    """Solve one geometry and domain at ``speeds`` (increasing) on one mesh, each speed
    warm-started from the previous converged one; ``record(row)`` is called after each solve
    (collective on ``comm``). Speeds whose scene hash is in ``skip`` are not solved (the chain
    then restarts from rest at the next missing speed)."""
    from solver import metrics
    from solver.mesh import build_domain, geometry_params
    from solver.nonlinear import SolverError
    from solver.pipeline import SteadyResult, summary
    from solver.problem import TapeProblem
    from mpi4py import MPI
    from solver.sweep import solve_case
    mesh = problem = None
    previous = 0.0
    for speed in sorted(speeds):
        scene = scene_for(geometry, domain, speed, overrides)
        if scene_hash(scene) in skip:
            previous = 0.0
            continue
        start = time.perf_counter()
        warm = previous > 0.0
        row = dict(geometry=geometry, domain=domain, tape_speed_m_s=speed, scene_hash=scene_hash(scene),
                   warm_start=warm, converged=False, message="")
        try:
            if mesh is None:
                mesh = build_domain(geometry_params(scene), comm)
                problem = TapeProblem(mesh, scene)
            else:
                problem.retarget(scene)
            info, warm, note = solve_case(problem, scene, previous / speed if warm else 0.0)
            result = SteadyResult(scene, mesh, problem, info, metrics.owned_data(problem), 0.0)
            row.update(land_figures(result, summary(result)), converged=True, warm_start=warm,
                       message=note, newton_iterations=info.newton_iterations)
            previous = speed
        except SolverError as err:
            previous = 0.0
            row["message"] = str(err)
        row["wall_time_s"] = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
        row["ranks"] = comm.size
        record(row)


def read_record(out_dir: Path) -> list[dict]:
    """The rows of an earlier run's record in ``out_dir`` ([] if there is none; ValueError
    naming the file where it is not one)."""
    path = out_dir / RECORD
    if not path.exists():
        return []
    try:
        return json.loads(path.read_text())["rows"]
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as err:
        raise ValueError(f"{path} is not a record of cell_vs_full_width.py ({type(err).__name__}: "
                         f"{err}): remove it or use another --out") from None


def write_record(rows: list[dict], out_dir: Path) -> None:
    """Atomic write of the record (rank 0)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = out_dir / (RECORD + ".tmp")
    tmp.write_text(json.dumps({"rows": rows}, indent=1))
    os.replace(tmp, out_dir / RECORD)


# -- the table --------------------------------------------------------------------------------
# (header, key, scale, format, floor): no relative difference where both values are below floor
# (the air figures of a land that carries no air load are solver noise)
QUANTITIES = (("traction share", "traction_share", 1.0, ".5f", 0.0),
              ("h nm", "flying_height_m", 1e9, ".2f", 0.0),
              ("(p-pa)/BWP", "overpressure_over_bwp", 1.0, ".4f", 1e-3),
              ("q_c N/m", "contact_line_load_N_per_m", 1.0, ".4f", 1e-3),
              ("q_a N/m", "air_line_load_N_per_m", 1.0, ".4f", 1e-3))


def _rel(full: float, cell: float, floor: float) -> str:
    if max(abs(full), abs(cell)) <= floor:
        return "both ~0"
    return f"{100.0 * (full - cell) / abs(cell):+.2g} %" if cell else "-"


def this_scenes_rows(rows: list[dict], geometries: list[str], domains, speeds: list[float],
                     overrides: list[str]) -> dict:
    """{(geometry, domain, speed): the last row on record of that case's scene with these
    ``overrides``} (a record can hold the same case of another --set; a converged row stands
    before a later failed one of the same scene)."""
    from solver.scene import SceneError
    wanted = {}
    for case in itertools.product(geometries, domains, speeds):
        try:  # a domain this run did not solve may refuse these overrides
            wanted[scene_hash(scene_for(*case, overrides))] = case
        except (SceneError, ValueError):
            continue
    out = {}
    for r in rows:
        key = wanted.get(r["scene_hash"])
        if key is not None and (r["converged"] or not out.get(key, {}).get("converged")):
            out[key] = r
    return out


def comparison_table(last: dict, geometries: list[str], speeds: list[float]) -> str:
    """Markdown table: per geometry and speed, cell / full width (centre land) / difference of
    each quantity, the full width's own traction ratio and land count, and the wall times;
    ``last`` as from :func:`this_scenes_rows`."""
    head = ["(2LL, 2LG) um", "V m/s"] + [f"{q[0]}: cell / full / diff" for q in QUANTITIES] \
        + ["full: traction ratio (all lands), lands", "wall s: cell / full (rk: ranks)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for g in geometries:
        for v in sorted(speeds):
            cell, full = last.get((g, "single-land", v)), last.get((g, "full-width", v))
            if cell is None and full is None:
                continue
            lines.append("| " + " | ".join([f"({g.replace('_', ', ')})", f"{v:g}"]
                                           + _cells(cell, full)) + " |")
    return "\n".join(lines)


def _value(row, key, scale, fmt, floor=0.0) -> str:
    if row is None:
        return "not run"
    return format(row[key] * scale, fmt) if row["converged"] else "failed"


def _cells(cell, full) -> list[str]:
    both = cell is not None and full is not None and cell["converged"] and full["converged"]
    out = [f"{_value(cell, k, s, f)} / {_value(full, k, s, f)} / "
           + (_rel(full[k], cell[k], floor) if both else "-") for _, k, s, f, floor in QUANTITIES]
    out.append(f"{_value(full, 'traction_ratio', 1.0, '.4f')}, "
               + (str(full["lands"]) if full is not None and full["converged"] else "-"))
    out.append(" / ".join(f"{r['wall_time_s']:.0f}{'' if r['warm_start'] else ' (cold)'}"
                          f"{', %d rk' % r['ranks'] if r.get('ranks') else ''}"
                          if r is not None else "-" for r in (cell, full)))
    return out


def main(argv=None) -> int:
    args, petsc_args = parse_args(sys.argv[1:] if argv is None else argv)
    petsc_options(petsc_args)
    from mpi4py import MPI
    from solver.mpi_main import on_root
    from solver.outdir import make_writable
    from solver.petsc_check import check_solver_options
    from solver.scene import SceneError

    comm, begin = MPI.COMM_WORLD, time.perf_counter()
    say = print if comm.rank == 0 else (lambda *a, **k: None)
    try:
        check_solver_options(comm, petsc_args)
        for g in args.geometries:
            for d in args.domains:
                for v in args.speeds:
                    scene_for(g, d, v, args.overrides)
        imported = [row_from_summary(p, args.geometries, args.speeds, args.overrides)
                    for p in args.import_summary]
        out_dir = Path(args.out)
        make_writable(out_dir, comm)
        rows = on_root(comm, read_record, out_dir)
    except (SceneError, ValueError, OSError, KeyError) as err:
        say(f"error: {err}", file=sys.stderr)
        return 2
    rows += [r for r in imported if r["scene_hash"] not in {x["scene_hash"] for x in rows}]
    if comm.rank == 0 and imported:
        write_record(rows, out_dir)
    done = {r["scene_hash"] for r in rows if r["converged"]}

    def record(row):
        rows.append(row)
        if comm.rank == 0:
            write_record(rows, out_dir)
        say(_row_line(row), flush=True)

    say(f"cell vs full width: geometries {', '.join(args.geometries)}, V = "
        f"{', '.join(f'{v:g}' for v in args.speeds)} m/s, {comm.size} rank(s); "
        f"{len(done)} converged solves on record in {out_dir / RECORD}", flush=True)
    for g in args.geometries if not args.table_only else []:
        for d in args.domains:
            solve_chain(g, d, args.speeds, args.overrides, comm, done, record)
    mine = this_scenes_rows(rows, args.geometries, DOMAINS, args.speeds, args.overrides)
    failed = sum(not r["converged"] for r in mine.values())
    say("\n" + comparison_table(mine, args.geometries, args.speeds))
    warn_unread(petsc_args, comm, say)
    say(f"\ndone: {len(rows)} solves on record; of this run's cases {len(mine)} on record, "
        f"{failed} failed; {time.perf_counter() - begin:.1f} s")
    return 0


def _row_line(r: dict) -> str:
    head = (f"  ({r['geometry'].replace('_', ', ')}) um, {r['domain']}, V = {r['tape_speed_m_s']:g} m/s"
            f"{' (warm)' if r['warm_start'] else ''}: ")
    if not r["converged"]:
        return head + f"FAILED after {r['wall_time_s']:.1f} s ({r['message'][:200]})"
    return head + (f"land {r['land_index']} of {r['lands']}, traction share {r['traction_share']:.4f} "
                   f"(tape {r['traction_ratio']:.4f}), h {r['flying_height_m'] * 1e9:.1f} nm, "
                   f"(p-pa)/BWP {r['overpressure_over_bwp']:.3f}, q_c "
                   f"{r['contact_line_load_N_per_m']:.3f} N/m, q_a {r['air_line_load_N_per_m']:.3f} N/m, "
                   f"{r['cells']} cells, {r['newton_iterations']} Newton its, {r['wall_time_s']:.1f} s")


if __name__ == "__main__":
    from solver.mpi_main import run
    run(main)
