#!/usr/bin/env python3
"""Flying height on the experimental roller (Sec. 5.3, Fig. 5.7): sweep tension and tape speed.

    mpirun -n 2 python flying_height.py [SCENE.toml] [--out DIR] [--group-size N] [--quick]
        [--speeds 2,4,6,8] [--tensions 0.3,0.5,0.7,0.9] [--set table.key=value ...]
        [--retry-failed] [--strict] [PETSc options]

The scene (default runs/ch5_flying_height.toml) is the roller of Sec. 5.3, (2LL, 2LG) =
(137, 245) um, R = 7.615 mm, wrapped by about 105 deg (L2 - L1 = R theta = 13.955 mm), with the
Table 5.1 LTO tape (6.4 um); the grid is tension T [N] x tape speed V [m/s] (roller speed = V).
Default grid T in {0.3, 0.5, 0.7, 0.9} N, V in {2, 4, 6, 8} m/s (the text's Fig. 5.7a);
--quick is the test grid T in {0.3, 0.9} N, V in {2, 4} m/s.

Domain: the single-land cell by default (analysis.domain = "single-land": one symmetric
land-groove cell, w_y = 0 and no lateral flux at its edges), i.e. a land far from the tape edges.
The measurement is taken near the tape centre, 6 mm (about 16 pitches) from either edge, and the
cell costs seconds per speed where the full width costs minutes. --set analysis.domain=full-width
solves the whole 12.7 mm tape (flying height at the land nearest the tape centre).

Flying height: the clearance h = w + delta_x + delta_y at the wrap centre on the land centre
(solver.pipeline.flying_point). The experiment reports the largest clearance over a roller
turn relative to its value at a slow first turn (0.6-0.9 m/s); this script reports the absolute
clearance above the land.

The sweep is solver.sweep.drive, as for runs/traction_map.py: COMM_WORLD split into
sub-communicators of --group-size ranks, one case group per tension (its speeds increasing,
each warm-started from the previous one), DIR/flying_height.json and .csv written atomically
after each round, resume into the same DIR, failed cases recorded. At the end
DIR/flying_height.png and .pdf (Fig. 5.7: flying height against speed, one line per tension),
and a check of the text's findings (Sec. 5.4.1): the flying height grows with speed and with
tension; where it does not, by how much (a report, not an assertion).
Exit status: 0 the table is complete (failed cases included, counted), 2 bad input,
3 with --strict when a case of the grid failed.
"""
from __future__ import annotations

import itertools
import sys
import time
from pathlib import Path

from run_full_width import petsc_options, split_petsc, sweep_parser, warn_unread

HERE = Path(__file__).resolve().parent
DEFAULT_SCENE = HERE / "ch5_flying_height.toml"
NAME = "flying_height"
FULL = dict(speeds=[2.0, 4.0, 6.0, 8.0], tensions=[0.3, 0.5, 0.7, 0.9])
QUICK = dict(speeds=[2.0, 4.0], tensions=[0.3, 0.9])


def parse_args(argv: list[str]):
    parser = sweep_parser(__doc__, DEFAULT_SCENE, "the small test grid: T in {0.3, 0.9} N, V in {2, 4} m/s",
                          (("speeds", "m/s"), ("tensions", "N")))
    own, petsc_args = split_petsc(argv)
    return parser.parse_args(own), petsc_args


def grid_cases(args, land_width: float, groove_width: float) -> list:
    """The cases (SI) of the grid on the scene's roller, from --quick or the full grid and the
    explicit lists."""
    from solver.sweep import Case
    base = QUICK if args.quick else FULL
    speeds, tensions = args.speeds or base["speeds"], args.tensions or base["tensions"]
    return list(dict.fromkeys(Case(land_width, groove_width, t, v)
                              for t, v in itertools.product(tensions, speeds)))


def main(argv=None) -> int:
    args, petsc_args = parse_args(sys.argv[1:] if argv is None else argv)
    petsc_options(petsc_args)
    from mpi4py import MPI
    from solver.scene import SceneError
    from solver import sweep as sw
    from solver.petsc_check import check_solver_options

    world, start = MPI.COMM_WORLD, time.perf_counter()
    say = print if world.rank == 0 else (lambda *a, **k: None)
    try:
        check_solver_options(world, petsc_args)
        sweep = sw.load_sweep(args.scene, args.overrides, [], world.size, args.group_size)
        cases = grid_cases(args, sweep.base.roller.land_width, sweep.base.roller.groove_width)
        for case in cases:
            sweep.scene(case)  # every point's own checks
        out_dir = Path(args.out or sweep.base.output.directory)
        result = sw.drive(sweep, cases, out_dir, group_size=args.group_size, name=NAME,
                          retry_failed=args.retry_failed, title="flying height", say=say)
    except (SceneError, ValueError) as err:
        say(f"error: {err}", file=sys.stderr)
        return 2
    if world.rank == 0:
        say(format_table(result.rows))
        for line in check_findings(result.rows):
            say(line)
        plot_flying_height(result.rows, out_dir)
    warn_unread(petsc_args, world, say)
    say(f"done: {len(cases)} cases, {result.failed} failed, {time.perf_counter() - start:.1f} s; "
        f"wrote {out_dir / (NAME + '.csv')}, {NAME}.json, {NAME}.png, .pdf")
    return 3 if (args.strict and result.failed) else 0


def _heights(rows: list[dict]) -> tuple[list[float], list[float], dict]:
    """Tensions, speeds and {(T, V): flying height [m]} of the converged rows."""
    tensions = sorted({r["tension_N"] for r in rows})
    speeds = sorted({r["tape_speed_m_s"] for r in rows})
    h = {(r["tension_N"], r["tape_speed_m_s"]): r["flying_height_m"] for r in rows if r["converged"]}
    return tensions, speeds, h


def format_table(rows: list[dict]) -> str:
    """The flying height [nm] as a tension (rows) x speed (columns) text table."""
    tensions, speeds, h = _heights(rows)
    lines = ["flying height [nm] at the wrap centre, land centre:",
             "  T [N] \\ V [m/s]" + "".join(f"{v:>10g}" for v in speeds)]
    for t in tensions:
        cells = "".join(f"{h[t, v] * 1e9:>10.1f}" if (t, v) in h else f"{'failed':>10}"
                        for v in speeds)
        lines.append(f"  {t:<16g}" + cells)
    return "\n".join(lines)


def _monotone(label: str, along: str, unit: str, lines_of: dict[float, list[tuple[float, float]]],
              other: str, other_unit: str) -> list[str]:
    """Check that each series (x, h) grows with x; one verdict line and one line per failing step."""
    fails, steps = [], 0
    for fixed, series in lines_of.items():
        for (x0, h0), (x1, h1) in zip(series, series[1:]):
            steps += 1
            if not h1 > h0:
                fails.append(f"    NOT at {other} = {fixed:g} {other_unit}: {along} {x0:g} -> {x1:g} "
                             f"{unit}, {h0 * 1e9:.1f} -> {h1 * 1e9:.1f} nm ({(h1 - h0) * 1e9:+.1f} nm, "
                             f"{(h1 - h0) / h0 * 100:+.1f} %)")
    if not steps:
        return [f"  {label}: not checked (fewer than two converged values per {other})"]
    verdict = "yes" if not fails else f"NO, {len(fails)} of {steps} steps"
    return [f"  {label}: {verdict} ({steps} steps checked)", *fails]


def check_findings(rows: list[dict]) -> list[str]:
    """Sec. 5.4.1 on the experimental roller: the flying height grows with speed (each tension)
    and with tension (each speed). Report lines; failed cases are left out of the series."""
    tensions, speeds, h = _heights(rows)
    by_tension = {t: [(v, h[t, v]) for v in speeds if (t, v) in h] for t in tensions}
    by_speed = {v: [(t, h[t, v]) for t in tensions if (t, v) in h] for v in speeds}
    return ["findings check (Sec. 5.4.1; a report, not an assertion):",
            *_monotone("flying height grows with speed", "V", "m/s", by_tension, "T", "N"),
            *_monotone("flying height grows with tension", "T", "N", by_speed, "V", "m/s")]


def plot_flying_height(rows: list[dict], out_dir: Path) -> None:
    """Fig. 5.7: flying height [nm] against tape speed, one line per tension; failed cases are
    left out of their line and listed in the title. Writes flying_height.png and .pdf (rank 0)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    tensions, speeds, h = _heights(rows)
    if not rows:
        return
    fig, ax = plt.subplots(figsize=(5.0, 3.6), constrained_layout=True)
    for t in tensions:
        points = [(v, h[t, v] * 1e9) for v in speeds if (t, v) in h]
        ax.plot([p[0] for p in points], [p[1] for p in points], "o-", label=f"T = {t:g} N")
    failed = [f"({t:g} N, {v:g} m/s)" for t in tensions for v in speeds
              if (t, v) not in h and any(r["tension_N"] == t and r["tape_speed_m_s"] == v for r in rows)]
    r0 = rows[0]
    ax.set_title(f"(2LL, 2LG) = ({r0['land_width_m'] * 1e6:g}, {r0['groove_width_m'] * 1e6:g}) um"
                 + (f"; failed: {', '.join(failed)}" if failed else ""), fontsize=9)
    ax.set_xlabel("tape speed V [m/s]")
    ax.set_ylabel("flying height at the wrap centre [nm]")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    for ext in ("png", "pdf"):
        tmp = out_dir / f"{NAME}.tmp.{ext}"
        fig.savefig(tmp, dpi=150)
        tmp.replace(out_dir / f"{NAME}.{ext}")
    plt.close(fig)


if __name__ == "__main__":
    from solver.mpi_main import run
    run(main)
