#!/usr/bin/env python3
"""Stress test of the steady solver over the operating envelope (issue 6, item 4).

    [mpirun -n N] python stress_test.py [--quick] [--full-width] [--only NAME;...]
                                        [--random N [--seed S]] [--set TABLE.KEY=VALUE ...]
                                        [--csv FILE] [--strict] [PETSc options]

Each case is a base scene plus ``table.key=value`` overrides, solved in-process by
``solver.pipeline.solve_steady`` from rest (dry contact, then the speed continuation); a case
that fails (SolverError, SceneError, a refused geometry) is a row with its reason and message and
the sweep goes on. Base: the single-land cell of runs/ch4_single_land_50_450.toml (Table 4.2
tape, T = 0.5 N) with the default scene's pattern (2LL, 2LG) = (300, 500) um at 6 m/s. Every
parameter of the envelope is varied one at a time over its range (both ends and a middle
value): tape speed 0-10 m/s, tension 0.1-1 N, 2LL/2LG from 1/12 to 12, thickness 3-12 um,
numerics.h_land_edge 5-60 um, contact compliance P0 100 Pa - 1e7 Pa, the slip models, the
incompressible film and the film floor (2.5 and 40 nm); then corner cases, and with
``--full-width`` the default full-width scene at the envelope's ends and (250, 250) um at a
2.5 nm floor (minutes each). ``--quick`` is a short list. ``--random N [--seed S]`` replaces
the lists by N cases that vary every parameter at once (:func:`random_cases`; on the default
full-width scene with ``--full-width``).

Prints a Markdown table on rank 0 (and writes it as CSV to ``--csv``): per case the varied
parameters, converged or failed (PETSc's reason, the solver's message), Newton iterations,
continuation steps, wall time, force-balance residual, traction ratio, flying height and the
minimum land clearance. Exit status: 0 every case ran (failures included: they are results),
2 bad arguments, 3 with ``--strict`` when a case failed. Recorded output:
runs/recorded/stress_test.txt and .csv, with its later parts stress_test_part2, _rerun,
_part3 to _part17 and the full-width ones (.txt, .csv, to _part17_full_width);
stress_test_part17 and stress_test_part17_full_width are the current record of the lists,
stress_test_random (.txt, .csv) of ``--random``.
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

RUNS = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(RUNS))
from run_full_width import petsc_options, split_petsc, warn_unread  # noqa: E402

SINGLE_LAND = RUNS / "ch4_single_land_50_450.toml"
BASE = ("roller.land_width=300 um", "roller.groove_width=500 um", "operation.tape_speed=6 m/s",
        "output.fields=false")


@dataclass(frozen=True)
class Case:
    """One stress case: ``group`` (the parameter varied), ``label`` (its value(s)) and the
    overrides on top of the base scene (``scene`` None: the built-in default full-width scene)."""
    group: str
    label: str
    overrides: tuple[str, ...] = ()
    scene: Path | None = SINGLE_LAND

    @property
    def name(self) -> str:
        return f"{self.group}:{self.label}"

    def all_overrides(self) -> list[str]:
        base = BASE if self.scene is SINGLE_LAND else ("output.fields=false",)
        return [*base, *self.overrides]


def _mesh(h_um: float) -> tuple[str, ...]:
    """numerics.h_land_edge = h_um with h_land, h_groove raised to it where needed (geometry
    validation: both must be >= h_land_edge)."""
    return (f"numerics.h_land_edge={h_um:g} um", f"numerics.h_land={max(40.0, h_um):g} um",
            f"numerics.h_groove={max(100.0, h_um):g} um")


def sweep_cases() -> list[Case]:
    """One-at-a-time sweep of every envelope parameter on the single-land base."""
    cases = [Case("base", "(300, 500) um, 0.5 N, 6 m/s")]
    cases += [Case("tape_speed", f"{v:g} m/s", (f"operation.tape_speed={v:g} m/s",))
              for v in (0.0, 0.5, 2.0, 10.0)]
    cases += [Case("tension", f"{t:g} N", (f"operation.tension={t:g} N",)) for t in (0.1, 0.3, 1.0)]
    cases += [Case("2LL/2LG", f"({ll:g}, {lg:g}) um",
                   (f"roller.land_width={ll:g} um", f"roller.groove_width={lg:g} um"))
              for ll, lg in ((50, 600), (300, 300), (600, 50))]
    cases += [Case("thickness", f"{c:g} um", (f"tape.thickness={c:g} um",)) for c in (3.0, 6.0, 12.0)]
    cases += [Case("h_land_edge", f"{h:g} um", _mesh(h)) for h in (5.0, 20.0, 60.0)]
    cases += [Case("compliance", f"{p:g} Pa", (f"contact.compliance={p:g} Pa",))
              for p in (100.0, 1e3, 1e4, 1e6, 1e7)]
    cases += [Case("slip", s, (f"air.slip={s}",)) for s in ("ambient", "none")]
    # no slip with the wrap exit refined, which its failure's message asks for (since the smooth
    # SUPG tau of 2026-12-22, this base's 50 um exit goes below vacuum on the way at 8 m/s)
    cases += [Case("slip", "none, exit 25 um", ("air.slip=none", "numerics.h_wrap_exit=25 um"))]
    cases += [Case("compressible", "false", ("air.compressible=false",)),
              Case("compressible", "false, slip none", ("air.compressible=false", "air.slip=none"))]
    # the film floor, below FLOOR_START through its continuation (solver.continuation)
    cases += [Case("film_floor", f"{f:g} nm", (f"air.film_floor={f:g} nm",)) for f in (2.5, 40.0)]
    return cases


def corner_cases() -> list[Case]:
    """Combinations at the envelope's edges."""
    return [
        Case("corner", "10 m/s, 0.1 N", ("operation.tape_speed=10 m/s", "operation.tension=0.1 N")),
        Case("corner", "10 m/s, 3 um", ("operation.tape_speed=10 m/s", "tape.thickness=3 um")),
        Case("corner", "10 m/s, 12 um, 1 N", ("operation.tape_speed=10 m/s", "tape.thickness=12 um",
                                              "operation.tension=1 N")),
        Case("corner", "6 m/s, P0 100 Pa", ("contact.compliance=100 Pa",)),
        Case("corner", "10 m/s, P0 100 Pa, 0.1 N", ("operation.tape_speed=10 m/s",
                                                   "contact.compliance=100 Pa", "operation.tension=0.1 N")),
        Case("corner", "10 m/s, P0 1e7 Pa, 1 N", ("operation.tape_speed=10 m/s",
                                                 "contact.compliance=1e7 Pa", "operation.tension=1 N")),
        Case("corner", "0.5 m/s, P0 1e7 Pa", ("operation.tape_speed=0.5 m/s", "contact.compliance=1e7 Pa")),
        Case("corner", "(50, 600) um, 10 m/s, 0.1 N", ("roller.land_width=50 um", "roller.groove_width=600 um",
                                                      "operation.tape_speed=10 m/s", "operation.tension=0.1 N")),
        Case("corner", "(600, 50) um, 10 m/s, 1 N", ("roller.land_width=600 um", "roller.groove_width=50 um",
                                                    "operation.tape_speed=10 m/s", "operation.tension=1 N")),
        Case("corner", "(600, 50) um, 0.5 m/s, 3 um", ("roller.land_width=600 um", "roller.groove_width=50 um",
                                                      "operation.tape_speed=0.5 m/s", "tape.thickness=3 um")),
        Case("corner", "h 60 um, 10 m/s", (*_mesh(60.0), "operation.tape_speed=10 m/s")),
        Case("corner", "incompressible, 10 m/s, 0.1 N", ("air.compressible=false", "operation.tape_speed=10 m/s",
                                                        "operation.tension=0.1 N")),
        Case("corner", "slip ambient, 10 m/s, 3 um", ("air.slip=ambient", "operation.tape_speed=10 m/s",
                                                     "tape.thickness=3 um")),
    ]


# The envelope of issue 6 as (low, high, log-spaced) per sampled parameter: tape speed, tension,
# 2LL/2LG, land + groove pitch (the sweep's patterns span 600-800 um), thickness, land-edge
# cell, asperity compliance; and the two slip models it names.
ENVELOPE = {"tape_speed": (0.0, 10.0, False), "tension": (0.1, 1.0, True),
            "land_groove_ratio": (1 / 12, 12.0, True), "pitch_um": (600.0, 800.0, False),
            "thickness_um": (3.0, 12.0, True), "h_land_edge_um": (5.0, 60.0, True),
            "compliance": (1e2, 1e7, True)}
SLIPS = ("pressure-dependent", "ambient")


def envelope_sample(n: int, seed: int):
    """The Latin hypercube of :func:`random_cases` before rounding: {parameter: n values} over
    ENVELOPE, and n slip models (each of SLIPS equally often)."""
    import numpy as np
    rng = np.random.default_rng(seed)
    values = {}
    for k, (lo, hi, log) in ENVELOPE.items():
        u = (rng.permutation(n) + rng.random(n)) / n
        values[k] = np.exp(np.log(lo) + u * np.log(hi / lo)) if log else lo + u * (hi - lo)
    return values, rng.permutation(np.resize(SLIPS, n))


def random_cases(n: int, seed: int, full_width: bool = False) -> list[Case]:
    """``n`` cases spread over the whole envelope at once (a Latin hypercube: every parameter's
    range cut into ``n`` strata, one sample in each, the strata paired at random; log-uniform
    where the range spans decades; the land-edge cell capped at half the narrower of land and
    groove, as the geometry requires), reproducible from ``seed``. Where the one-at-a-time sweep
    and the corners hold all parameters but one or three at the base, these vary all of them.
    ``full_width``: on the default full-width scene instead of the single-land base."""
    values, slips = envelope_sample(n, seed)
    cases = []
    for i in range(n):
        v = {k: float(a[i]) for k, a in values.items()}
        land = 5.0 * round(v["pitch_um"] * v["land_groove_ratio"] / (1 + v["land_groove_ratio"]) / 5.0)
        groove = 5.0 * round(v["pitch_um"] / 5.0) - land
        speed, tension = round(v["tape_speed"], 1), float(f"{v['tension']:.2g}")
        thickness = round(v["thickness_um"], 1)
        # the land-edge cell at most half the narrower of land and groove (geometry.params)
        h = min(float(f"{v['h_land_edge_um']:.2g}"), 0.5 * min(land, groove))
        compliance = float(f"{v['compliance']:.2g}")
        label = (f"#{i} ({land:g}, {groove:g}) um, {speed:g} m/s, {tension:g} N, {thickness:g} um, "
                 f"h {h:g} um, P0 {compliance:g} Pa, slip {slips[i]}")
        cases.append(Case(f"random {seed}" + (" full width" if full_width else ""), label, (
            f"roller.land_width={land:g} um", f"roller.groove_width={groove:g} um",
            f"operation.tape_speed={speed:g} m/s", f"operation.tension={tension:g} N",
            f"tape.thickness={thickness:g} um", *_mesh(h), f"contact.compliance={compliance:g} Pa",
            f"air.slip={slips[i]}"), scene=None if full_width else SINGLE_LAND))
    return cases


def full_width_cases() -> list[Case]:
    """The default full-width scene ((300, 500) um, 0.7 N, 6 m/s) at the envelope's ends, and
    the (250, 250) um scene at a thin film floor."""
    return [Case("full-width", label, overrides, scene=None) for label, overrides in (
        ("10 m/s, 0.1 N", ("operation.tape_speed=10 m/s", "operation.tension=0.1 N")),
        # the same with the wrap exit refined, which the failure's message asks for
        ("10 m/s, 0.1 N, exit 12.5 um", ("operation.tape_speed=10 m/s", "operation.tension=0.1 N",
                                         "numerics.h_wrap_exit=12.5 um")),
        ("0.5 m/s, 1 N", ("operation.tape_speed=0.5 m/s", "operation.tension=1 N")),
        ("6 m/s, P0 100 Pa", ("contact.compliance=100 Pa",)),
        # the tables' P0 at a 40 nm floor: out of reach with the paths at 40 nm, reached with
        # them at a thicker floor that comes down to 40 nm at full speed
        ("6 m/s, P0 100 Pa, film floor 40 nm", ("contact.compliance=100 Pa", "air.film_floor=40 nm")),
        ("6 m/s, P0 100 Pa, film floor 40 nm from a 160 nm path",
         ("contact.compliance=100 Pa", "air.film_floor=40 nm", "numerics.path_film_floor=160 nm")),
        # the tape's edges on a land, 150 um and 250 um of it under the tape (the default's
        # pattern puts 100 um there): the SUPG tau's kink stalled these until 2026-12-22
        ("edge on a land, offset 0", ("roller.pattern_offset=0 mm",)),
        ("edge on a land, offset 0.1 mm", ("roller.pattern_offset=0.1 mm",)),
    )] + [
        # (250, 250) um on its scene file's 2 um mesh at a 2.5 nm film floor: the speed path
        # stalled at 0.16 of the speed after 467 s until the floor's continuation (2026-12-22)
        Case("full-width", "(250, 250) um, film floor 2.5 nm", ("air.film_floor=2.5 nm",),
             scene=RUNS / "ch4_full_width_250_250.toml"),
    ]


def quick_cases() -> list[Case]:
    names = {"base:(300, 500) um, 0.5 N, 6 m/s", "tape_speed:10 m/s", "tension:0.1 N",
             "2LL/2LG:(50, 600) um", "2LL/2LG:(600, 50) um", "compliance:100 Pa",
             "corner:10 m/s, 0.1 N", "corner:6 m/s, P0 100 Pa"}
    return [c for c in sweep_cases() + corner_cases() if c.name in names]


_REASON = re.compile(r"SNES reason (-?\d+) \((\w+)\)")


def run_case(case: Case, comm) -> dict:
    """Solve one case from rest; a row with the figures, or the failure and its message."""
    from solver.nonlinear import SolverError
    from solver.pipeline import solve_steady, summary
    from solver.retries import note
    from solver.scene import SceneError, load_scene
    row = dict(group=case.group, case=case.label, overrides="; ".join(case.overrides),
               scene="default full width" if case.scene is None else Path(case.scene).stem,
               converged=False, snes_reason="", newton_iterations="", reused_jacobians="",
               continuation_steps="",
               wall_time_s="", force_balance_residual="", traction_ratio="", flying_height_nm="",
               min_land_clearance_nm="", message="")
    start = time.perf_counter()
    try:
        scene = load_scene(case.scene, case.all_overrides())
        figures = summary(solve_steady(scene, comm))
    except (SolverError, SceneError, ValueError) as err:
        reasons = _REASON.findall(str(err))
        row.update(snes_reason=f"{reasons[-1][0]} {reasons[-1][1]}" if reasons else type(err).__name__,
                   message=str(err), wall_time_s=round(time.perf_counter() - start, 1))
        return row
    s = figures["solver"]
    row.update(converged=True, snes_reason=f"{s['snes_reason']} {s['snes_reason_name']}",
               newton_iterations=s["newton_iterations"], reused_jacobians=s["reused_jacobians"],
               continuation_steps=s["continuation_steps"],
               wall_time_s=round(time.perf_counter() - start, 1),  # as a failed row's
               force_balance_residual=f"{figures['force_balance_residual']:.2e}",
               traction_ratio=f"{figures['traction_ratio']:.5f}",
               flying_height_nm=f"{1e9 * figures['flying_height_m']:.1f}",
               min_land_clearance_nm=f"{1e9 * figures['min_land_clearance_m']:.1f}")
    row.update(message=note(figures))
    return row


COLUMNS = ("group", "case", "converged", "snes_reason", "newton_iterations", "reused_jacobians",
           "continuation_steps",
           "wall_time_s", "force_balance_residual", "traction_ratio", "flying_height_nm",
           "min_land_clearance_nm", "message")


def markdown_row(row: dict) -> str:
    cells = [str(row[k]) if k != "converged" else ("yes" if row[k] else "**FAILED**") for k in COLUMNS]
    return "| " + " | ".join(c.replace("|", "/").replace("\n", " ") for c in cells) + " |"


def write_csv(rows: list[dict], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=[*COLUMNS[:2], "scene", "overrides", *COLUMNS[2:]])
        writer.writeheader()
        writer.writerows(rows)


def parse_args(argv: list[str]):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a short list of cases")
    parser.add_argument("--full-width", action="store_true",
                        help="add the default full-width scene at the envelope's ends (minutes each)")
    parser.add_argument("--only", default=None, metavar="NAME;...",
                        help="run only these cases: group:label or a group name, separated by ';'")
    parser.add_argument("--random", type=int, default=0, metavar="N",
                        help="instead of the lists: N cases sampled over the whole envelope at once "
                        "(with --full-width: on the default full-width scene)")
    parser.add_argument("--seed", type=int, default=1, help="the --random sample's seed")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="TABLE.KEY=VALUE",
                        help="added to every case's overrides (e.g. numerics.h_wrap_exit=12.5 um)")
    parser.add_argument("--csv", default=None, help="write the table as CSV here")
    parser.add_argument("--strict", action="store_true", help="exit 3 if a case failed")
    own, petsc_args = split_petsc(argv)
    args = parser.parse_args(own)
    if args.random < 0:
        parser.error(f"--random {args.random}: the number of cases must be >= 0")
    if args.random and args.quick:
        parser.error(f"--quick with --random {args.random}: --quick picks cases of the table; "
                     f"a sample has the N cases --random asks for (a small N is the quick one)")
    return args, petsc_args


def select(args) -> list[Case]:
    """The cases the arguments ask for, each with ``--set``'s overrides last."""
    if args.random:
        pool = cases = random_cases(args.random, args.seed, full_width=args.full_width)
    else:
        pool = sweep_cases() + corner_cases() + full_width_cases()
        cases = quick_cases() if args.quick else sweep_cases() + corner_cases()
        if args.full_width:
            cases += full_width_cases()
    if args.only:
        # a case by its name, its group, or its name up to a space ("random 2:#3")
        wanted = {w.strip() for w in args.only.split(";")}
        cases = [c for c in pool if c.name in wanted or c.group in wanted
                 or any(c.name.startswith(w + " ") for w in wanted)]
        if not cases:
            raise SystemExit(f"error: --only {args.only!r} names no case; cases are "
                             + "; ".join(c.name for c in pool))
    return [dataclasses.replace(c, overrides=c.overrides + tuple(args.overrides)) for c in cases]


def main(argv=None) -> int:
    args, petsc_args = parse_args(sys.argv[1:] if argv is None else argv)
    petsc_options(petsc_args)
    from mpi4py import MPI
    from solver.outdir import make_writable
    from solver.petsc_check import check_solver_options
    comm = MPI.COMM_WORLD
    say = print if comm.rank == 0 else (lambda *a, **k: None)
    try:
        check_solver_options(comm, petsc_args)
        if args.overrides:
            from solver.mesh import geometry_params
            from solver.scene import load_scene
            # a malformed or out-of-range --set: exit 2 here, not a failed row per case
            geometry_params(load_scene(None, args.overrides))
        if args.csv:
            make_writable(Path(args.csv).resolve().parent, comm, "--csv's directory")
    except ValueError as err:
        say(f"error: {err}", file=sys.stderr)
        return 2
    cases = select(args)
    base = f"{SINGLE_LAND.name} + " + ", ".join(BASE)
    if all(c.scene is None for c in cases):
        base = "the default full-width scene, output.fields=false"
    say(f"stress test: {len(cases)} cases on {comm.size} rank(s); base: {base}")
    say("| " + " | ".join(COLUMNS) + " |")
    say("|" + "---|" * len(COLUMNS))
    rows = []
    for case in cases:
        rows.append(run_case(case, comm))
        say(markdown_row(rows[-1]), flush=True)
        if args.csv and comm.rank == 0:
            write_csv(rows, Path(args.csv))
    failed = [r for r in rows if not r["converged"]]
    warn_unread(petsc_args, comm, say)
    say(f"\n{len(rows) - len(failed)} converged, {len(failed)} failed"
        + (": " + ", ".join(f"{r['group']}:{r['case']}" for r in failed) if failed else ""))
    return 3 if failed and args.strict else 0


if __name__ == "__main__":
    from solver.mpi_main import run
    run(main)
