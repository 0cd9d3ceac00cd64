#!/usr/bin/env python3
"""Traction map (Ch. 5, Fig. 5.15): sweep land width, groove width, tension and tape speed.

    mpirun -n 2 python traction_map.py [SCENE.toml] [--out DIR] [--group-size N] [--quick]
        [--land-widths 50,300,600] [--groove-widths 50,300,600] [--speeds 0.5,1,2,4,6]
        [--tensions 0.3,0.5,0.7] [--set table.key=value ...] [--retry-failed] [--strict]
        [PETSc options]

The scene (default runs/ch5_traction_map.toml, the Table 5.1 tape) gives everything but
the grid: (2LL, 2LG) over the product of the land and groove widths [um], tape speed V [m/s]
(roller speed = V), tension T [N]. COMM_WORLD is split into sub-communicators of --group-size
ranks; each solves whole case groups (one (2LL, 2LG, T), its speeds increasing, each
warm-started from the previous one). After each round of groups rank 0 writes
DIR/traction_map.json and .csv atomically; at the end DIR/traction_map.png and .pdf.
Rerunning into the same DIR skips the cases already there (same scene and inputs).
Every row also gets the Rice & Gans closed-form traction of its case and whether the case is
inside that model's range (B < 38.4), from the scene, the case and the --rg-* inputs (groove
depth [um], friction coefficient, asperity height [um]; not in the scene), recomputed whenever
the table is written; the map draws it beside the FE value.
Exit status: 0 the table is complete (failed cases included, counted), 2 bad input,
3 with --strict when a case of the grid failed.
"""
from __future__ import annotations

import dataclasses
import itertools
import sys
import time
from pathlib import Path

from run_full_width import petsc_options, split_petsc, sweep_parser, warn_unread

HERE = Path(__file__).resolve().parent
DEFAULT_SCENE = HERE / "ch5_traction_map.toml"
FULL = dict(land_widths=[50.0, 300.0, 600.0], groove_widths=[50.0, 300.0, 600.0],
            speeds=[0.5, 1.0, 2.0, 4.0, 6.0], tensions=[0.3, 0.5, 0.7])
QUICK = dict(land_widths=[300.0, 600.0], groove_widths=[600.0], speeds=[1.0, 2.0], tensions=[0.5])


def parse_args(argv: list[str]):
    parser = sweep_parser(__doc__, DEFAULT_SCENE, "the small test grid: (2LL, 2LG) in "
                          "{300, 600} x {600} um, V in {1, 2} m/s, T = 0.5 N",
                          (("land-widths", "um"), ("groove-widths", "um"), ("speeds", "m/s"),
                           ("tensions", "N")))
    parser.add_argument("--rg-groove-depth", type=float, default=50.0,
                        help="Rice & Gans groove depth G_D [um] (default 50)")
    parser.add_argument("--rg-friction", type=float, default=0.3,
                        help="Rice & Gans static friction coefficient f (default 0.3)")
    parser.add_argument("--rg-asperity-height", type=float, default=0.5,
                        help="Rice & Gans asperity height a [um] (default 0.5)")
    own, petsc_args = split_petsc(argv)
    return parser.parse_args(own), petsc_args


def grid_cases(args) -> list:
    """The cases of the grid (SI), from --quick or the full grid and the explicit lists."""
    from solver.sweep import Case
    base = QUICK if args.quick else FULL
    lists = {k: getattr(args, k) or v for k, v in base.items()}
    return list(dict.fromkeys(Case(ll * 1e-6, lg * 1e-6, t, v) for ll, lg, t, v in itertools.product(
        lists["land_widths"], lists["groove_widths"], lists["tensions"], lists["speeds"])))


def rice_gans_inputs(args):
    """The --rg-* options in SI."""
    from solver.sweep import RiceGansInputs
    return RiceGansInputs(groove_depth=args.rg_groove_depth / 1e6, friction=args.rg_friction,
                          asperity_height=args.rg_asperity_height / 1e6)


def main(argv=None) -> int:
    args, petsc_args = parse_args(sys.argv[1:] if argv is None else argv)
    petsc_options(petsc_args)
    from mpi4py import MPI
    from solver.scene import SceneError
    from solver import sweep as sw
    from solver.petsc_check import check_solver_options

    world, start = MPI.COMM_WORLD, time.perf_counter()
    say = print if world.rank == 0 else (lambda *a, **k: None)
    cases = grid_cases(args)
    try:
        check_solver_options(world, petsc_args)
        sweep = sw.load_sweep(args.scene, args.overrides, cases, world.size, args.group_size)
        inputs = rice_gans_inputs(args)
        for case in cases:  # a bad --rg-* value fails here, before any solve
            sw.rice_gans_case(case, sweep.base, inputs)
        out_dir = Path(args.out or sweep.base.output.directory)
        result = sw.drive(sweep, cases, out_dir, group_size=args.group_size,
                          retry_failed=args.retry_failed, title="traction map", say=say,
                          decorate=lambda rows: sw.with_rice_gans(rows, sweep.base, inputs),
                          extra_meta={"rice_gans_inputs": dataclasses.asdict(inputs)})
    except (SceneError, ValueError) as err:
        say(f"error: {err}", file=sys.stderr)
        return 2
    if world.rank == 0:
        plot_map(result.rows, out_dir)
    for line in check_findings(result.rows):
        say(line)
    warn_unread(petsc_args, world, say)
    say(f"done: {len(cases)} cases, {result.failed} failed, {time.perf_counter() - start:.1f} s; "
        f"wrote {out_dir / sw.TABLE_CSV}, {sw.TABLE_JSON}, traction_map.png, .pdf")
    return 3 if (args.strict and result.failed) else 0


LOST = 0.05  # traction ratio below which a case counts as having lost traction


def _um(metres: float) -> int:
    return round(metres * 1e6)


def check_findings(rows: list[dict]) -> list[str]:
    """The text's findings on the map (Sec. 5.4, Fig. 5.15), checked on the converged rows:
    traction falls with speed; it falls with lower tension (as the ratio, and as the force
    ratio x T, which is proportional to the contact force since BWP = T / (R Ly)); wide lands
    with narrow grooves lose it first (ratio < LOST at the lowest speed); the narrowest land
    keeps it at every speed. Report lines, not an assertion."""
    ok = [r for r in rows if r["converged"]]
    if not ok:
        return ["findings check: no converged case"]
    ratio = {(_um(r["land_width_m"]), _um(r["groove_width_m"]), r["tension_N"],
              r["tape_speed_m_s"]): r["traction_ratio"] for r in ok}
    geoms = sorted({k[:2] for k in ratio})
    tensions = sorted({k[2] for k in ratio})
    speeds = sorted({k[3] for k in ratio})
    out = ["findings check (Sec. 5.4, Fig. 5.15; a report, not an assertion):"]
    series = [[(x, ratio[k]) for x, k in pairs if k in ratio] for pairs in
              ([(v, (*g, t, v)) for v in speeds] for g in geoms for t in tensions)]
    out.append(_trend("traction falls with speed", series, rising=False))
    for label, weight in (("ratio", lambda t: 1.0), ("force (ratio x T)", lambda t: t)):
        by_t = [[(t, ratio[k] * weight(t)) for t, k in pairs if k in ratio] for pairs in
                ([(t, (*g, t, v)) for t in tensions] for g in geoms for v in speeds)]
        out.append(_trend(f"traction {label} grows with tension", by_t, rising=True))
    loss = {}  # (2LL, 2LG) -> lowest speed with ratio < LOST at any tension (inf: kept)
    for g in geoms:
        lost = [k[3] for k, value in ratio.items() if k[:2] == g and value < LOST]
        loss[g] = min(lost, default=float("inf"))
    first = min(loss.values())
    if first == float("inf"):
        out.append(f"  wide lands with narrow grooves lose traction first: no case lost it (ratio < {LOST:g})")
    else:
        losers = [g for g in geoms if loss[g] == first]
        widest = max(geoms, key=lambda g: g[0] / g[1])
        verdict = "yes" if widest in losers else "NO"
        out.append(f"  wide lands with narrow grooves lose traction first: {verdict}: first lost (ratio < "
                   f"{LOST:g}) at {first:g} m/s by " + ", ".join(f"({a}, {b})" for a, b in losers)
                   + f" um; largest 2LL/2LG ({widest[0]}, {widest[1]}) um")
    narrow = min(g[0] for g in geoms)
    worst = min(value for k, value in ratio.items() if k[0] == narrow)
    verdict = "yes" if worst >= LOST else "NO"
    out.append(f"  2LL = {narrow} um keeps traction at all speeds: {verdict} (smallest ratio {worst:.3f})")
    return out


def _trend(label: str, series: list[list[tuple[float, float]]], rising: bool) -> str:
    """One verdict line: how many neighbouring steps of the series go the wrong way (ties at
    zero traction count as right)."""
    steps = [(a, b) for line in series for a, b in zip(line, line[1:])]
    wrong = [(a, b) for a, b in steps if (b[1] < a[1] if rising else b[1] > a[1]) and
             abs(b[1] - a[1]) > 1e-12]
    if not steps:
        return f"  {label}: not checked (fewer than two converged values per series)"
    return f"  {label}: " + ("yes" if not wrong else f"NO in {len(wrong)} of {len(steps)} steps") \
        + f" ({len(steps)} steps checked)"


def plot_map(rows: list[dict], out_dir: Path) -> None:
    """Fig. 5.15: per tension, the traction ratio over (2LL, 2LG) (rows) against speed
    (columns); failed cases are marked. Beside each FE value, the Rice & Gans traction fe/f of
    the same case (second line of text and a marker in the cell's upper right corner on the same
    colour scale: a circle inside the model's range B < 38.4, a square outside it). Writes
    traction_map.png and .pdf (rank 0 only)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    tensions = sorted({r["tension_N"] for r in rows})
    geoms = sorted({(r["land_width_m"], r["groove_width_m"]) for r in rows})
    speeds = sorted({r["tape_speed_m_s"] for r in rows})
    if not rows:
        return
    fig, axes = plt.subplots(1, len(tensions), figsize=(2.6 + 1.1 * len(speeds) * len(tensions),
                             1.9 + 0.5 * len(geoms)), squeeze=False, constrained_layout=True)
    for ax, tension in zip(axes[0], tensions):
        image = _map_panel(ax, [r for r in rows if r["tension_N"] == tension], geoms, speeds)
        ax.set_title(f"T = {tension:g} N")
    axes[0][0].set_ylabel("(2LL, 2LG) [um]")
    fig.colorbar(image, ax=axes[0].tolist(), label="traction ratio mu_e / mu_s\n(1 kept, 0 lost)")
    marker = dict(color="none", markeredgecolor="k", markerfacecolor="0.8", markersize=7)
    axes[0][0].legend(handles=[Line2D([], [], marker="o", label="Rice & Gans fe/f, B < 38.4 (in range)", **marker),
                        Line2D([], [], marker="s", label="Rice & Gans fe/f, B >= 38.4 (out of range)",
                               **marker)],
               loc="upper left", bbox_to_anchor=(0.0, -0.22), ncol=2, fontsize=7,
               title="cell text: FE traction ratio / RG value; colour of a marker: RG value",
               title_fontsize=7)
    for ext in ("png", "pdf"):
        tmp = out_dir / f"traction_map.tmp.{ext}"
        fig.savefig(tmp, dpi=150)
        tmp.replace(out_dir / f"traction_map.{ext}")
    plt.close(fig)


def _map_panel(ax, rows: list[dict], geoms: list, speeds: list):
    """One tension's panel: the FE traction ratio as an image, the Rice & Gans value as text and
    a marker per case; returns the image (for the colour bar)."""
    import numpy as np
    grid = np.full((len(geoms), len(speeds)), np.nan)
    rg = {}
    for r in rows:
        ij = geoms.index((r["land_width_m"], r["groove_width_m"])), speeds.index(r["tape_speed_m_s"])
        if r["converged"]:
            grid[ij] = r["traction_ratio"]
        if r.get("rice_gans_traction") is not None:
            rg[ij] = (r["rice_gans_traction"], r["rice_gans_valid"])
    image = ax.imshow(grid, vmin=0.0, vmax=1.0, cmap="RdYlGn", aspect="auto")
    for (i, j), value in np.ndenumerate(grid):
        text = "failed" if np.isnan(value) else f"{value:.2f}"
        if (i, j) in rg:
            text += f"\nRG {rg[i, j][0]:.2f}"
        ax.text(j - 0.05, i, text, ha="center", va="center", fontsize=6.5)
    for (i, j), (value, valid) in rg.items():
        ax.scatter([j + 0.36], [i - 0.3], c=[value], vmin=0.0, vmax=1.0, cmap="RdYlGn",
                   marker="o" if valid else "s", s=28, edgecolors="k", linewidths=0.6)
    ax.set_xticks(range(len(speeds)), [f"{v:g}" for v in speeds])
    ax.set_yticks(range(len(geoms)), [f"({a * 1e6:g}, {b * 1e6:g})" for a, b in geoms])
    ax.set_xlabel("tape speed V [m/s]")
    return image


if __name__ == "__main__":
    from solver.mpi_main import run
    run(main)
