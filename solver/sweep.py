"""Parameter sweeps over land width, groove width, tension and tape speed (the Ch. 5 traction map).

A *case* is one (2LL, 2LG, T, V); a *case group* is one (2LL, 2LG, T) with its speeds. A group is
solved on one mesh and one TapeProblem, its speeds in increasing order, each warm-started from the
previous converged speed (``TapeProblem.retarget`` + ``continuation.solve(start_fraction=...)``:
constants only, no form is recompiled). A case that does not converge is recorded with
``converged = False`` and its message; the next speed of its group restarts from rest. A warm
start that fails is retried once from rest (its row says so in ``message``).

The table (one row per case, SI units in the column names) lives in ``NAME.json``
(authoritative, read on resume) and ``NAME.csv`` (NAME: ``traction_map`` for runs/traction_map.py,
``flying_height`` for runs/flying_height.py); both are written atomically. :func:`drive` is the
whole sweep of a script (resume, sub-communicators, rounds, table writes); :func:`load_sweep` is
the scripts' shared input check. A traction-map row also carries the Rice & Gans closed-form
prediction of its case (``rice_gans_*`` columns, :func:`with_rice_gans`): computed from the row's
inputs, the scene and :class:`RiceGansInputs` whenever the table is written, so a table of an
older version without those columns gains them on resume.
"""
from __future__ import annotations

import copy
import csv
import dataclasses
import hashlib
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from solver import continuation, retries
from solver.mesh import MeshError, build_domain, geometry_params
from solver.mpi_main import on_root
from solver.nonlinear import SolverError
from solver.outdir import make_writable
from solver.pipeline import SteadyResult, solve_again, summary
from solver.problem import TapeProblem
from solver.scene import Scene, SceneError, build_scene, identity_values, read_scene_file
from solver import metrics
from solver.rice_gans import RiceGans, rice_gans

TABLE_NAME = "traction_map"
TABLE_JSON, TABLE_CSV = f"{TABLE_NAME}.json", f"{TABLE_NAME}.csv"
SWEPT = (("roller", "land_width"), ("roller", "groove_width"), ("operation", "tension"),
         ("operation", "tape_speed"), ("operation", "roller_speed"))
INPUTS = ("land_width_m", "groove_width_m", "tension_N", "tape_speed_m_s")
FIGURES = ("traction_ratio", "flying_height_m", "min_land_clearance_m",
           "air_overpressure_over_bwp_centre", "belt_wrap_pressure_Pa")
RG_COLUMNS = ("rice_gans_traction", "rice_gans_B", "rice_gans_valid")
COLUMNS = ("scene_id", *INPUTS, "roller_speed_m_s", "converged", *FIGURES, *RG_COLUMNS,
           "newton_iterations",
           "continuation_steps", "warm_start", "wall_time_s", "ranks", "sub_communicator", "run_id",
           "message")


@dataclass(frozen=True)
class Case:
    """One point of the grid (SI): full land and groove widths [m], tension [N], tape speed [m/s]
    (the roller turns with the tape)."""
    land_width: float
    groove_width: float
    tension: float
    tape_speed: float

    def key(self, scene_id: str) -> tuple:
        """What a finished row must match to be skipped on resume."""
        return (scene_id, *(float(f"{v:.12g}") for v in dataclasses.astuple(self)))


@dataclass(frozen=True)
class Group:
    """One (2LL, 2LG, T) with the speeds still to solve, increasing."""
    land_width: float
    groove_width: float
    tension: float
    speeds: tuple[float, ...]

    def cases(self) -> list[Case]:
        return [Case(self.land_width, self.groove_width, self.tension, v) for v in self.speeds]


@dataclass(frozen=True)
class RiceGansInputs:
    """What the Rice & Gans model needs beyond the scene (SI): groove depth G_D [m], static
    friction coefficient f [-] and asperity height a [m]. Table 5.1 gives none of them; the
    defaults are the plausible values of tests/test_rice_gans.py. The wrap angle is the scene's,
    (wrap_end - wrap_start) / R; a is not the FE model's engagement height sigma."""
    groove_depth: float = 50e-6
    friction: float = 0.3
    asperity_height: float = 0.5e-6


def rice_gans_case(case: Case, scene: Scene, inputs: RiceGansInputs) -> RiceGans:
    """The Rice & Gans prediction of one case on ``scene``'s tape, roller radius, wrap and air
    viscosity; raises ValueError naming an input out of its range."""
    t, r = scene.tape, scene.roller
    return rice_gans(land_width=case.land_width, groove_width=case.groove_width,
                     groove_depth=inputs.groove_depth, speed=case.tape_speed, tension=case.tension,
                     width=t.width, radius=r.radius, wrap_angle=(r.wrap_end - r.wrap_start) / r.radius,
                     friction=inputs.friction, asperity_height=inputs.asperity_height,
                     thickness=t.thickness, density=t.density, E=t.youngs_modulus,
                     nu=t.poisson_ratio, viscosity=scene.air.viscosity)


def with_rice_gans(rows: list[dict], scene: Scene, inputs: RiceGansInputs) -> list[dict]:
    """Copies of ``rows`` with the columns RG_COLUMNS (re)computed from each row's inputs:
    ``rice_gans_traction`` fe/f [-], ``rice_gans_B`` [-] (Eq. 1.5.10), ``rice_gans_valid``
    (B < 38.4, the model's stated range). Failed cases get them too (they need no solve)."""
    out = []
    for row in rows:
        rg = rice_gans_case(Case(*(row[k] for k in INPUTS)), scene, inputs)
        out.append({**row, "rice_gans_traction": float(rg.traction), "rice_gans_B": float(rg.B),
                    "rice_gans_valid": bool(rg.valid)})
    return out


class Sweep:
    """The base scene (TOML tables + user overrides) and the grid's scenes derived from it."""

    def __init__(self, data: dict, overrides: list[str]):
        for text in overrides:
            dotted = text.split("=", 1)[0].strip()
            if tuple(dotted.split(".", 1)) in SWEPT:
                raise SceneError(f"--set {text!r}: {dotted} is swept or set by the sweep (the "
                                 "roller turns at the tape speed); give the script's grid "
                                 "options instead (--help lists them)")
        operation = data.get("operation", {})
        if isinstance(operation, dict) and "roller_speed" in operation:
            raise SceneError(f"operation.roller_speed = {operation['roller_speed']!r} in the "
                             "scene file: a sweep runs the roller at each case's tape speed "
                             "(no slip); remove it from the file")
        self.data, self.overrides = copy.deepcopy(data), list(overrides)
        self.base = build_scene(self.data, self.overrides)
        self.scene_id = scene_id(self.base)

    def scene(self, case: Case) -> Scene:
        """The validated scene of one case (raises SceneError or ValueError for a bad point)."""
        data = copy.deepcopy(self.data)
        for (table, key), value in zip(SWEPT, (case.land_width, case.groove_width, case.tension,
                                               case.tape_speed, case.tape_speed)):
            data.setdefault(table, {})[key] = value
        scene = build_scene(data, self.overrides)
        geometry_params(scene)  # the geometry's own checks, on every rank, before any gmsh call
        return scene


def scene_id(scene: Scene) -> str:
    """Short hash of every scene value except the swept ones and [output]."""
    values = identity_values(scene.to_dict())
    for table, key in SWEPT:
        values[table].pop(key)
    text = json.dumps(values, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def groups_to_solve(cases: list[Case], done: set[tuple], sweep_id: str) -> list[Group]:
    """The case groups with at least one case not in ``done``, each with its missing speeds."""
    todo: dict[tuple, list[float]] = {}
    for case in cases:
        if case.key(sweep_id) not in done:
            todo.setdefault((case.land_width, case.groove_width, case.tension), []).append(case.tape_speed)
    return [Group(*k, tuple(sorted(set(v)))) for k, v in todo.items()]


def estimated_cost(group: Group, scene: Scene) -> float:
    """Relative cost of a group: lateral cells (lands x (interior + graded edges) + grooves) times
    its speeds. A crude proxy for ordering the work only."""
    n = scene.numerics
    pitches = scene.tape.width / (group.land_width + group.groove_width)
    grading = 4 * math.log(max(n.h_land / n.h_land_edge, 1.0) + 1.0) / math.log(max(n.growth, 1.01))
    return pitches * (group.land_width / n.h_land + group.groove_width / n.h_groove + grading) \
        * len(group.speeds)


def schedule(groups: list[Group], costs: list[float], n_sub: int) -> list[list[Group | None]]:
    """Rounds of work: round r gives sub-communicator s the group at r * n_sub + s of the groups
    sorted by decreasing cost, so the groups of one round cost alike (None: idle)."""
    order = [g for _, g in sorted(zip(costs, groups), key=lambda cg: -cg[0])]
    rounds = []
    for start in range(0, len(order), n_sub):
        chunk = order[start:start + n_sub]
        rounds.append(chunk + [None] * (n_sub - len(chunk)))
    return rounds


def solve_group(group: Group, sweep: Sweep, comm, run_id: str, sub_index: int = 0) -> list[dict]:
    """Solve one group's speeds in increasing order on one mesh (collective on ``comm``, the
    sub-communicator number ``sub_index``); return one row per case (the same on every rank of
    ``comm``; wall_time_s [s] is the slowest rank's)."""
    rows, problem, domain, previous = [], None, None, 0.0
    for case in group.cases():
        start = time.perf_counter()
        scene = sweep.scene(case)
        warm = problem is not None and previous > 0.0
        try:
            if domain is None:
                domain = _mesh(scene, comm)
            if problem is None:
                problem = TapeProblem(domain, scene)
            else:
                problem.retarget(scene)
            info, warm, note = solve_case(problem, scene, previous / case.tape_speed if warm else 0.0)
            figures = summary(SteadyResult(scene, domain, problem, info, metrics.owned_data(problem), 0.0))
            previous = case.tape_speed
            row = _row(case, figures, warm, info.newton_iterations, info.continuation_steps, note)
        except SolverError as err:
            previous = 0.0  # the next speed starts from rest
            row = _retried_row(case, scene, comm, err, warm)
        row.update(scene_id=sweep.scene_id, run_id=run_id, ranks=comm.size, sub_communicator=sub_index,
                   wall_time_s=comm.allreduce(time.perf_counter() - start, op=_max()))
        rows.append(row)
    return rows


def _retried_row(case: Case, scene: Scene, comm, failed: SolverError, warm: bool) -> dict:
    """The row of a case whose solve failed with ``failed``: solved again from rest on a mesh of
    its own with what cures the failure (finer wrap-exit cells, a thicker path: solver.retries,
    solver.pipeline.solve_again), else the failure's row."""
    try:
        result = solve_again(scene, comm, failed)
    except SolverError as err:
        return _row(case, None, warm, None, None, str(err))
    figures = summary(result)
    return _row(case, figures, False, result.info.newton_iterations, result.info.continuation_steps,
                f"solved from rest on a mesh of its own {retries.note(figures)}")


def _mesh(scene: Scene, comm):
    """The case's mesh; a geometry that cannot be meshed (raised on every rank of ``comm``) is
    this case's failure, a SolverError, not the whole sweep's."""
    try:
        return build_domain(geometry_params(scene), comm)
    except (MeshError, ValueError) as err:
        raise SolverError(f"no mesh for this case: {err}") from err


def solve_case(problem: TapeProblem, scene: Scene, start_fraction: float):
    """Continuation from the warm state at ``start_fraction`` of the case's speed (> 0), or from
    rest; a warm start that fails is retried once from rest (a speed path from a neighbour can
    stall where the path from rest does not). Returns (SolveInfo, warm, note); raises SolverError
    when the path from rest fails too."""
    if start_fraction > 0.0:
        try:
            return continuation.solve(problem, scene, start_fraction=start_fraction), True, ""
        except SolverError as err:
            note = f"warm start failed ({err}); solved from rest"
    else:
        note = ""
    _rest(problem)
    return continuation.solve(problem, scene), False, note


def _max():
    from mpi4py import MPI
    return MPI.MAX


def _rest(problem: TapeProblem) -> None:
    """Back to the initial state (tape resting on the lands, ambient pressure)."""
    problem.u.x.array[:] = 0.0
    problem.initial_guess()


def _row(case: Case, figures: dict | None, warm: bool, newton: int | None, steps: int | None,
         message: str) -> dict:
    row = dict(zip(INPUTS, dataclasses.astuple(case)), roller_speed_m_s=case.tape_speed,
               converged=figures is not None, warm_start=warm, newton_iterations=newton,
               continuation_steps=steps, message=message)
    row.update({k: (figures[k] if figures else None) for k in FIGURES})
    return row


# -- the table ----------------------------------------------------------------------------
def read_table(out_dir: Path, name: str = TABLE_NAME) -> dict | None:
    """The JSON table ``name``.json of an earlier run in ``out_dir`` (None if there is none)."""
    path = out_dir / f"{name}.json"
    if not path.exists():
        return None
    try:
        table = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ValueError(f"{path} is not a sweep table ({type(err).__name__}: {err}): remove it "
                         "or use another --out") from None
    needed = ("scene_id", *INPUTS, "converged")
    rows = table.get("rows") if isinstance(table, dict) else None
    if not isinstance(rows, list) or not all(isinstance(r, dict) and all(k in r for k in needed)
                                             for r in rows):
        raise ValueError(f"{path} is not a sweep table (a JSON object whose 'rows' each hold "
                         f"{', '.join(needed)}): remove it or use another --out")
    return table


def sort_rows(rows: list[dict]) -> list[dict]:
    return sorted(rows, key=lambda r: (r["tension_N"], r["land_width_m"], r["groove_width_m"],
                                       r["tape_speed_m_s"]))


def write_table(rows: list[dict], out_dir: Path, meta: dict, name: str = TABLE_NAME) -> None:
    """Write ``name``.json (meta + rows) and ``name``.csv atomically (one rank)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = sort_rows(rows)
    _atomic(out_dir / f"{name}.json", lambda f: json.dump({**meta, "rows": rows}, f, indent=1))

    def csv_rows(f):
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in COLUMNS})
    _atomic(out_dir / f"{name}.csv", csv_rows)


def _atomic(path: Path, write: Callable) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def row_key(row: dict) -> tuple:
    """The resume key of a table row (see :meth:`Case.key`)."""
    return Case(row["land_width_m"], row["groove_width_m"], row["tension_N"],
                row["tape_speed_m_s"]).key(row["scene_id"])


def sweep_meta(sweep: Sweep) -> dict:
    """The table's head: the scene without the swept keys, its id, the overrides."""
    base = sweep.base.to_dict()
    for table, key in SWEPT:
        base[table].pop(key)
    return {"scene_id": sweep.scene_id, "base_scene": base, "overrides": sweep.overrides,
            "swept": [f"{t}.{k}" for t, k in SWEPT]}


def row_line(r: dict) -> str:
    """One progress line for a row."""
    head = (f"  (2LL, 2LG) = ({r['land_width_m'] * 1e6:g}, {r['groove_width_m'] * 1e6:g}) um, "
            f"T = {r['tension_N']:g} N, V = {r['tape_speed_m_s']:g} m/s: ")
    if not r["converged"]:
        return head + f"FAILED ({r['message'][:160]})"
    return head + (f"traction ratio {r['traction_ratio']:.4f}, flying height "
                   f"{r['flying_height_m'] * 1e9:.1f} nm, {r['newton_iterations']} Newton its"
                   f"{' (warm)' if r['warm_start'] else ''}, {r['wall_time_s']:.1f} s")


# -- the scripts' shared input check and driver ------------------------------------------
def load_sweep(scene_path: str, overrides: list[str], cases: list[Case], world_size: int,
               group_size: int) -> Sweep:
    """The Sweep of a base scene file with every case's scene checked and the group size checked
    against the rank count; raises SceneError/ValueError naming the bad input."""
    data = read_scene_file(scene_path)
    sweep = Sweep(data, overrides)
    if sweep.base.analysis.kind != "steady":
        raise SceneError(f"analysis.kind = {sweep.base.analysis.kind!r}: a sweep solves steady "
                         "states (it took a transient run's mesh refinements and ran no schedule); "
                         "set analysis.kind = 'steady'")
    for case in cases:
        sweep.scene(case)
    if group_size < 1 or world_size % group_size:
        allowed = ", ".join(str(n) for n in range(1, world_size + 1) if world_size % n == 0)
        raise ValueError(f"--group-size {group_size}: ranks per case, a divisor of the "
                         f"{world_size} MPI ranks ({allowed})")
    return sweep


@dataclass
class SweepRun:
    """What :func:`drive` leaves: the rows of the grid (rank 0; empty elsewhere), the number of
    failed cases of the grid and the number skipped as finished (every rank)."""
    rows: list[dict]
    failed: int
    skipped: int


class SweepError(RuntimeError):
    """An error while a sweep solves or writes (not bad input): the run aborts."""


def drive(sweep: Sweep, cases: list[Case], out_dir: Path, *, group_size: int = 1,
          retry_failed: bool = False, name: str = TABLE_NAME, title: str = "sweep",
          say: Callable = print, decorate: Callable | None = None,
          extra_meta: dict | None = None) -> SweepRun:
    """Solve the cases of ``cases`` missing from ``out_dir``/``name``.json (collective on
    COMM_WORLD): split it into sub-communicators of ``group_size`` ranks, deal the case groups in
    rounds, write the table on rank 0 after each round and at the end. ``say`` prints (rank 0).
    ``decorate(rows) -> rows`` (e.g. the Rice & Gans columns) is applied before every write and
    ``extra_meta`` joins the table's metadata. Raises ValueError when the table there belongs to
    another scene, OutputDirError (a ValueError) when ``out_dir`` cannot be written (before
    any solve, on every rank: bad input), SweepError for a ValueError while solving or writing."""
    from mpi4py import MPI
    world, start = MPI.COMM_WORLD, time.perf_counter()
    make_writable(out_dir, world, "--out (or the scene's output.directory)")
    table = on_root(world, read_table, out_dir, name)
    if table is not None and table.get("scene_id") != sweep.scene_id:
        raise ValueError(f"{out_dir / (name + '.json')} holds a sweep of another scene (scene_id "
                         f"{table.get('scene_id')}, this one {sweep.scene_id}): use another --out")
    keys = {case.key(sweep.scene_id) for case in cases}
    rows = table["rows"] if table else []
    rows = [r for r in rows if row_key(r) not in keys or r["converged"] or not retry_failed]
    done = {row_key(r) for r in rows} & keys
    failed_kept = sum(1 for r in rows if row_key(r) in keys and not r["converged"])
    say(f"{title}: {len(cases)} cases, scene {sweep.scene_id}, {world.size} rank(s) in "
        f"sub-communicators of {group_size}; skipping {len(done)} finished cases"
        + (f" ({failed_kept} of them failed; --retry-failed solves them again)" if failed_kept else ""))
    run_id = world.bcast(f"{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}" if world.rank == 0
                         else None, root=0)
    meta = {**sweep_meta(sweep), **(extra_meta or {})}

    def write(rows: list[dict]) -> list[dict]:
        rows = decorate(rows) if decorate else rows
        write_table(rows, out_dir, meta, name)
        return rows

    try:
        rows = _run_rounds(sweep, cases, done, rows, write, group_size, run_id, start, say)
        if world.rank == 0:
            rows = write(rows)
    except ValueError as err:
        # raised on some ranks only (one group's solve, rank 0's write): not the bad input the
        # callers' exit 2 is for, where those ranks would return while the others wait in a
        # collective; mpi_main.run aborts every rank on this one
        raise SweepError(f"{title} stopped by {type(err).__name__}: {err}") from err
    mine = [r for r in rows if row_key(r) in keys]
    failed = world.bcast(sum(not r["converged"] for r in mine) if world.rank == 0 else None, root=0)
    return SweepRun(sort_rows(mine) if world.rank == 0 else [], failed, len(done))


def _run_rounds(sweep, cases, done, rows, write, group_size, run_id, start, say) -> list[dict]:
    """Split COMM_WORLD, solve the missing groups round by round, gather and ``write`` the table
    on rank 0 after each round; return the rows (complete on rank 0)."""
    from mpi4py import MPI
    world = MPI.COMM_WORLD
    n_sub, color = world.size // group_size, world.rank // group_size
    sub = world.Split(color, world.rank)
    groups = groups_to_solve(cases, done, sweep.scene_id)
    rounds = schedule(groups, [estimated_cost(g, sweep.base) for g in groups], n_sub)
    n_done = len(done)
    for k, work in enumerate(rounds):
        mine = solve_group(work[color], sweep, sub, run_id, color) if work[color] else []
        gathered = world.gather(mine if sub.rank == 0 else [], root=0)
        if world.rank == 0:
            new = [row for part in gathered for row in part]
            rows = write(rows + new)
            n_done += len(new)
            for r in new:
                say(row_line(r))
            say(f"progress: {n_done}/{len(cases)} cases done, round {k + 1}/{len(rounds)}, "
                f"{sum(not r['converged'] for r in new)} failed this round, elapsed "
                f"{time.perf_counter() - start:.1f} s", flush=True)
    sub.Free()
    return rows
