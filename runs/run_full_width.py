#!/usr/bin/env python3
"""Run one groovefoil scene and write its fields, cross-sections and summary.

    mpirun -n 2 python run_full_width.py [SCENE.toml] [--out DIR] [--set table.key=value ...]
                                         [--quiet] [PETSc options, e.g. -steady_snes_monitor]

With no scene it runs the default: the Ch. 4 full-width case of Table 4.1,
(2LL, 2LG) = (300, 500) um, T = 0.7 N, 6 m/s. Writes DIR/fields.xdmf (+ .h5) with w, h, pc and
pc/BWP (and p - pa, (p - pa)/BWP at speed), DIR/lateral_wrap_centre.csv and
DIR/longitudinal_centre_land.csv, and DIR/summary.json. With analysis.kind = "transient" it
integrates in time first (PETSc options under -transient_) and also writes DIR/series.xdmf
(+ .h5), DIR/history.csv and DIR/checkpoint.npz; the fields and summary are the final state's.
Exit status: 0 converged, 2 bad input, 3 solver failure, 4 an unforeseen error (its traceback
printed, every rank stopped: solver.mpi_main).
"""
from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import sys
from contextlib import contextmanager
from pathlib import Path


def split_petsc(argv: list[str]) -> tuple[list[str], list[str]]:
    """Separate PETSc options (single dash, e.g. ``-steady_snes_monitor`` or
    ``-steady_ksp_type gmres``) from this script's own arguments. A PETSc option takes the next
    word as its value unless that word starts with '-' or names a .toml scene."""
    own, petsc = [], []
    words = iter(range(len(argv)))
    for i in words:
        word = argv[i]
        if word.startswith("-") and not word.startswith("--") and len(word) > 2:
            petsc.append(word)
            nxt = argv[i + 1] if i + 1 < len(argv) else None
            if nxt is not None and not nxt.startswith("-") and not nxt.endswith(".toml"):
                petsc.append(nxt)
                next(words)
        else:
            own.append(word)
    return own, petsc


def petsc_options(petsc_args: list[str]) -> None:
    """Hand the command line's PETSc options to PETSc. Before PETSc has started, as the
    arguments of its initialisation, so that the options it reads only there work too
    (``-log_view``, ``-log_view :FILE``, ``-info``, ``-malloc_debug``; put into the options
    database afterwards, ``-log_view :FILE`` left an empty file). Where PETSc runs already (a
    script's main() called from a process that imported it), into its options database."""
    import petsc4py
    if "petsc4py.PETSc" not in sys.modules:
        petsc4py.init([sys.argv[0], *petsc_args])
        return
    from petsc4py import PETSc
    PETSc.Options().insertString(" ".join(petsc_args))


def comma_numbers(text: str) -> list[float]:
    """argparse type of the sweep scripts' grid lists: comma-separated positive numbers (an
    empty entry, "1,,2", is refused as a slip, as are nan and inf)."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers") from None
    if not all(math.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected positive numbers")
    return values


def sweep_parser(doc: str, default_scene, quick_help: str, grid: tuple[tuple[str, str], ...]):
    """The argument parser the sweep scripts share: scene, --out, --set, --group-size, --quick,
    one comma list per swept quantity of ``grid`` ((option name, unit) pairs), --retry-failed
    and --strict."""
    parser = argparse.ArgumentParser(description=doc.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scene", nargs="?", default=str(default_scene), help="base scene TOML")
    parser.add_argument("--out", default=None, help="output directory (default: output.directory)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="TABLE.KEY=VALUE", help="override a scene value (repeatable)")
    parser.add_argument("--group-size", type=int, default=1, help="ranks per sub-communicator")
    parser.add_argument("--quick", action="store_true", help=quick_help)
    for name, unit in grid:
        parser.add_argument(f"--{name}", type=comma_numbers, default=None, help=f"comma list [{unit}]")
    parser.add_argument("--retry-failed", action="store_true",
                        help="solve again the cases the table records as failed")
    parser.add_argument("--strict", action="store_true", help="exit 3 if a case of the grid failed")
    return parser


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scene", nargs="?", help="scene TOML file (default: built-in Ch. 4 scene)")
    parser.add_argument("--out", default=None, help="output directory (default: output.directory)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="TABLE.KEY=VALUE", help="override a scene value (repeatable)")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress lines (each Newton solve's reason, iterations, time)")
    own, petsc_args = split_petsc(argv)
    return parser.parse_args(own), petsc_args


@contextmanager
def progress(comm, quiet: bool):
    """Show the solves' progress (the "groovefoil" logger's INFO records: each Newton solve's
    label, reason, iterations and time) on rank 0's stdout while in the block, unless
    ``quiet``; the other ranks show nothing."""
    logger = logging.getLogger("groovefoil")
    handler = logging.StreamHandler(sys.stdout) if comm.rank == 0 and not quiet else None
    saved = logger.level, logger.propagate
    if handler is not None:
        handler.setFormatter(logging.Formatter("%(message)s"))
        logger.addHandler(handler)
        logger.setLevel(logging.INFO)
    logger.propagate = False
    try:
        yield
    finally:
        if handler is not None:
            logger.removeHandler(handler)
        logger.setLevel(saved[0])
        logger.propagate = saved[1]


def main(argv=None) -> int:
    args, petsc_args = parse_args(sys.argv[1:] if argv is None else argv)
    petsc_options(petsc_args)
    from mpi4py import MPI
    comm = MPI.COMM_WORLD
    with progress(comm, args.quiet):
        return solve_and_write(args, petsc_args, comm)


def solve_and_write(args, petsc_args: list[str], comm) -> int:
    """main() after the command line: the exit status."""
    from solver.mesh import geometry_params
    from solver.nonlinear import SolverError
    from solver.output import remove_stale, write_fields, write_summary
    from solver.petsc_check import check_solver_options
    from solver.pipeline import flying_point, solve_steady, solve_transient, summary
    from solver.scene import SceneError, load_scene

    say = print if comm.rank == 0 else (lambda *a, **k: None)
    try:
        scene = load_scene(args.scene, args.overrides)
        check_supported(scene)
        geometry_params(scene)  # what geometry/ refuses, before the old results go
        check_solver_options(comm, petsc_args)
        out_dir = Path(args.out or scene.output.directory)
        # the summary's scene says where its results went (--out, not the file's directory)
        scene = dataclasses.replace(scene, output=dataclasses.replace(scene.output,
                                                                      directory=str(out_dir)))
        remove_stale(out_dir, comm, "--out" if args.out else "output.directory",
                     restart=restarts_in(scene, out_dir))
    except (SceneError, ValueError) as err:
        say(f"error: {err}", file=sys.stderr)
        return 2
    try:
        if scene.analysis.kind == "transient":
            result = solve_transient(scene, comm, out_dir)
        else:
            result = solve_steady(scene, comm)
    except SolverError as err:
        kept = (" but the transient's series and history up to the failure and its last "
                "checkpoint" if scene.analysis.kind == "transient" else "")
        say(f"error: {err}\nNo results were written to {out_dir}{kept}.", file=sys.stderr)
        warn_unread(petsc_args, comm, say)
        return 3
    except ValueError as err:  # geometry parameters refused by geometry/
        say(f"error: {err}", file=sys.stderr)
        return 2
    figures = summary(result)
    if scene.output.fields:
        write_fields(result.problem, result.data, out_dir, flying_point(result))
    write_summary(figures, out_dir, comm)
    report(figures, out_dir, say)
    warn_unread(petsc_args, comm, say)
    return 0


def warn_unread(petsc_args: list[str], comm, say) -> None:
    """Name the command line's options under a solver's prefix that reached nothing, which
    PETSc ignores without a word: those of a solver the run did not make (solver.petsc_check
    read every prefix's options once before the run, so PETSc counts them as read), then the
    misspelt names."""
    from solver.petsc_check import ROLES, unmade_options, unread_options
    unmade = unmade_options(petsc_args, comm)
    for prefix, names in unmade.items():
        say("warning: no solver read " + " ".join(f"-{name}" for name in names) + ": this run "
            f"made no solver under -{prefix} ({ROLES[prefix]})", file=sys.stderr)
    unread = [name for name in unread_options(petsc_args, comm)
              if not name.startswith(tuple(unmade))]
    if unread:
        say("warning: no solver read " + " ".join(f"-{name}" for name in unread) + " (misspelt? "
            "-help lists the options each solver reads)", file=sys.stderr)


def restarts_in(scene, out_dir: Path) -> bool:
    """Whether the scene is a transient run from the checkpoint that ``out_dir`` holds (its
    history goes on, so neither is an earlier run's result to remove)."""
    from solver.transient_output import CHECKPOINT
    start = scene.transient.checkpoint
    return (scene.analysis.kind == "transient" and start is not None
            and start.resolve() == (out_dir / CHECKPOINT).resolve())


def check_supported(scene) -> None:
    """Refuse what this release cannot solve yet, rather than return something else."""
    if scene.analysis.kind not in ("steady", "transient"):
        raise ValueError(f"analysis.kind = {scene.analysis.kind!r}: 'steady' or 'transient'")
    start = scene.transient.checkpoint
    if scene.analysis.kind != "transient" or start is None:
        return
    if not start.is_file():
        raise ValueError(f"transient.initial_state = {str(start)!r}: not 'rest', 'dry' nor a "
                         "checkpoint file (the checkpoint.npz a transient run wrote)")
    from solver.transient_output import checkpoint_time
    t0, end = checkpoint_time(start), scene.transient.final_time
    if t0 >= end * (1 - 1e-12):
        raise ValueError(f"transient.final_time = {end:g} s: the checkpoint {str(start)!r} is at "
                         f"t = {t0:g} s already, nothing is left to integrate; set a later "
                         "transient.final_time")


REMAINDER = 3.0  # air / contact above which the report says the traction ratio is a remainder


def load_line(balance: dict) -> str:
    """Who carries the belt-wrap load, in words (``balance``: summary.json's force_balance_N)."""
    from solver.metrics import load_shares
    b = load_shares(balance)
    line = (f"belt-wrap load carried by: air {100 * b['air']:.1f} %, contact {100 * b['contact']:.1f} %, "
            f"hoop stiffness {100 * b['hoop']:.1f} %, supports {100 * b['supports']:.1f} %")
    if REMAINDER < b["amplification"] < float("inf"):  # inf: nothing in contact, no ratio to err
        line += (f"; the traction ratio is a remainder: its relative error is about "
                 f"{b['amplification']:.3g} times the air load's (README, Ch. 4)")
    return line


def report(figures: dict, out_dir: Path, say) -> None:
    from solver.mesh import EXIT_CELLS
    s = figures["solver"]
    if "transient" in figures:
        tr = figures["transient"]
        say(f"transient: {tr['reason_name']} at t = {tr['time_s']:.4g} s, {tr['steps']} steps "
            f"({tr['rejected_steps']} rejected), dt {tr['dt_smallest_s']:.3g} - "
            f"{tr['dt_largest_s']:.3g} s, {tr['wall_time_s']:.1f} s")
        tolerance = figures["scene"]["transient"]["steady_tolerance"]
        if tolerance > 0 and not tr["steady"]:
            say(f"warning: not steady: transient.final_time came first, with max|du/dt| / max|u| "
                f"= {tr['rate_per_s']:.3g} /s above transient.steady_tolerance = {tolerance:g} /s; "
                "the figures are of the state at that time (a longer final_time, or a restart "
                "from its checkpoint, goes on)")
    say(f"converged: {s['snes_reason_name']} after {s['newton_iterations']} Newton iterations "
        f"({s.get('reused_jacobians', 0)} reusing a factorisation), "
        f"{figures['mesh']['dofs']['w']} dofs on {figures['mesh']['ranks']} rank(s), "
        f"{s['wall_time_s']:.1f} s")
    if s.get("exit_refinements") or s.get("path_floor_retries"):  # a steady solve's retries
        from solver.retries import note
        say(f"note: solved {note(figures)} (numerics.exit_refinements, numerics.path_floor_retries): "
            f"the summary's scene has the numerics.h_wrap_exit and path_film_floor solved")
    say(f"traction ratio {figures['traction_ratio']:.4f}, flying height "
        f"{figures['flying_height_m'] * 1e9:.1f} nm, max contact pressure "
        f"{figures['contact_pressure_max_over_bwp']:.2f} BWP, force balance residual "
        f"{figures['force_balance_residual']:.2e}")
    say(load_line(figures["force_balance_N"]))
    cells = figures["mesh"].get("wrap_exit_cells")
    if cells is not None and cells < EXIT_CELLS:
        say(f"warning: the wrap exit (sqrt(2 R h) = {figures['mesh']['wrap_exit_length_m'] * 1e6:.0f} "
            f"um) holds {cells:.1f} cells of {figures['mesh']['h_wrap_exit_m'] * 1e6:g} um (numerics."
            f"h_wrap_exit), fewer than {EXIT_CELLS:g}: "
            f"its pressure spike is under-resolved; set numerics.h_wrap_exit <= "
            f"{figures['mesh']['wrap_exit_length_m'] / EXIT_CELLS * 1e6:.0f} um")
    say(f"wrote {out_dir / 'summary.json'}")


if __name__ == "__main__":
    from solver.mpi_main import run
    run(main)
