"""Transient runs (solver/transient.py): structural dynamics against the moving-span closed form,
the temporal order of the generalized-alpha method, checkpoint/restart, and the pipeline."""
import dataclasses
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from geometry import mesh_counts
from solver import metrics, moving_span
from solver.mesh import (TRANSIENT_EXIT_RATIO, TRANSIENT_GROWTH_X, build_domain, geometry_params,
                         wrap_exit_size, x_growth)
from solver.problem import TapeProblem
from solver.scene import load_scene
from solver.transient import TransientSolver
from solver.transient_output import load_checkpoint, save_checkpoint

SPEED = 30.0  # [m/s]: V^2 / c^2 = 0.16 with T' = 55 N/m, so the speed effect is 16 % of f_1
FREE_SPAN = ["roller.grooved=false", "tape.width=1 mm", "operation.tension=0.055 N",
             "analysis.hoop_stiffness=false", f"operation.tape_speed={SPEED}",
             "numerics.h_land_edge=250 um", "numerics.h_land=500 um", "numerics.h_wrap_line=300 um",
             "numerics.h_wrap=400 um", "numerics.h_free=400 um", "transient.steady_tolerance=0"]


@pytest.mark.parametrize("kind, exit_set, expected", [
    ("steady", None, 25e-6), ("transient", None, 25e-6 / TRANSIENT_EXIT_RATIO),
    ("steady", "20 um", 20e-6), ("transient", "20 um", 20e-6)])
def test_wrap_exit_size_refined_for_a_transient_run(kind, exit_set, expected):
    """The exit line L2 gets h_wrap_line in a steady run, h_wrap_line / 4 in a transient one
    (which passes through the thin films of low speed), numerics.h_wrap_exit where it is set;
    the geometry is built with it."""
    overrides = [f"analysis.kind={kind}"] + ([f"numerics.h_wrap_exit={exit_set}"] if exit_set else [])
    scene = load_scene(None, overrides)
    assert scene.numerics.h_wrap_line == pytest.approx(25e-6)
    assert wrap_exit_size(scene) == pytest.approx(expected)
    assert geometry_params(scene).h_wrap_exit == pytest.approx(expected)


@pytest.mark.parametrize("kind, growth_x, expected", [
    ("steady", None, 1.5), ("transient", None, TRANSIENT_GROWTH_X),
    ("transient", "1.5", 1.5), ("steady", "1.2", 1.2)])
def test_x_grading_gentler_for_a_transient_run(kind, growth_x, expected):
    """The x node lines grade at numerics.growth in a steady run, at most 1.3 in a transient one
    (whose exit spike travels downstream of L2 as the film builds up), numerics.growth_x where
    it is set; y keeps numerics.growth."""
    overrides = [f"analysis.kind={kind}"] + ([f"numerics.growth_x={growth_x}"] if growth_x else [])
    scene = load_scene(None, overrides)
    assert scene.numerics.growth == 1.5 and x_growth(scene) == pytest.approx(expected)
    p = geometry_params(scene)
    assert p.growth == 1.5 and p.growth_x == pytest.approx(expected)
    steady_sizes = geometry_params(load_scene(None, [f"numerics.h_wrap_exit={p.h_wrap_exit}"]))
    nx, ny = mesh_counts(p)
    assert ny == mesh_counts(steady_sizes)[1]
    assert (nx > mesh_counts(steady_sizes)[0]) == (expected < 1.5)


@pytest.fixture(scope="module")
def span():
    """The flat, tensioned, translating span with nothing under it: no wrap load (BWP = 0), no
    hoop stiffness, no contact (P0 = 0), no air."""
    scene = load_scene(None, FREE_SPAN)
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene, air=False)
    problem.c["bwp"].value = 0.0
    problem.c["P0"].value = 0.0
    t = scene.tape
    args = (t.length, scene.tension_per_width, t.mass_per_area)
    return scene, problem, args


def run_span(span, steps_per_period, periods, prefix, observer=None, start=None, short_first=False):
    """Fixed-step TSALPHA2 from mode 1 of the moving string (or from ``start`` = (u, u_t, t,
    dt)); ``short_first``: start the mode as a restart does, with a first step of RESTART_STEP
    of the others (PETSc derives U_tt(0) from two backward-Euler half steps of the first step,
    an O(dt) error; a short first step removes it). Returns the solver."""
    scene, problem, args = span
    period = 1 / moving_span.string_frequency(1, *args, SPEED)
    dt = period / steps_per_period * (1 + 1e-9)  # the last step is trimmed, none is added
    settings = dataclasses.replace(scene.transient, final_time=periods * period, dt_initial=dt,
                                   dt_min=dt * 1e-6, dt_max=dt * 1.001)
    PETSc.Options()[prefix + "ts_adapt_type"] = "none"
    solver = TransientSolver(problem, settings, prefix=prefix, observer=observer)
    x = problem.V.tabulate_dof_coordinates()[:, 0]
    if start is None:
        solver.set_state(*moving_span.string_mode(1, *args, SPEED, x), dt=dt if short_first else None)
    elif start == "sine":  # smooth and compatible with w = w_xx = 0 at the supports
        solver.set_state(np.sin(np.pi * x / scene.tape.length))
    else:
        solver.set_state(*start)
    try:
        solver.solve()
        return SimpleNamespace(t=solver.ts.getTime(), dt=solver.ts.getTimeStep(),
                               u_t=solver.u_t.x.array.copy())
    finally:
        solver.destroy()
        PETSc.Options().delValue(prefix + "ts_adapt_type")


def test_free_vibration_matches_moving_span_frequency(span):
    """f_1 of the translating span at V = 30 m/s against the closed form (Wickert & Mote 1990)."""
    scene, problem, args = span
    L = scene.tape.length
    trace = []

    def probe(solver, t):
        trace.append((t, metrics.point_values(problem.w, np.array([[L / 2, 0.5e-3]]))[0]))

    run_span(span, 80, 3.0, "fv_", probe)
    t, w = np.array(trace).T
    i = np.flatnonzero(np.sign(w[:-1]) * np.sign(w[1:]) < 0)
    crossings = t[i] - w[i] * (t[i + 1] - t[i]) / (w[i + 1] - w[i])
    f_fe = 1 / (2 * np.mean(np.diff(crossings)))
    f_string = moving_span.string_frequency(1, *args, SPEED)
    f_beam = moving_span.beam_frequency(1, *args, SPEED, scene.tape.bending_rigidity)
    f_rest = moving_span.string_frequency(1, *args, 0.0)
    print(f"f_FE {f_fe:.2f} Hz, moving beam {f_beam:.2f}, moving string {f_string:.2f}, at rest "
          f"{f_rest:.2f}: error {f_fe / f_beam - 1:.2e}")
    assert len(crossings) >= 5
    assert f_beam / f_string - 1 == pytest.approx(0.0, abs=1e-3)   # bending: a small correction
    assert f_fe / f_beam - 1 == pytest.approx(0.0, abs=2e-3)
    assert f_fe / f_rest == pytest.approx(1 - SPEED**2 * scene.tape.mass_per_area
                                          / scene.tension_per_width, rel=3e-3)
    assert np.abs(w).max() == pytest.approx(1.0, rel=0.02)          # little numerical damping


@pytest.mark.parametrize("radius, short_first", [(0.9, False), (0.5, True)])
def test_time_step_refinement_is_second_order(span, radius, short_first):
    """Half a period from mode 1 of the moving string at V = 30 m/s with 20, 40, 80 steps a
    period against a reference of 640: the error falls by 4 per halving, at rho_inf = 0.9 and at
    the default 0.5. At 0.5 the first step is 1e-4 of the others: with a full first step the
    orders were 1.78, 1.34 (1.05 at 160), because PETSc's start (U_tt(0) from two backward-Euler
    half steps) is first order; at V = 0, or with the short first step, they are 1.9-2.0.
    Adaptive runs start with transient.dt_initial = 10 ns and are not affected."""
    scene, problem, _ = span
    comm = problem.domain.comm
    states = []
    for k, steps in enumerate((20, 40, 80, 640)):
        prefix = f"order{radius:g}_{k}_".replace(".", "")
        PETSc.Options()[prefix + "ts_alpha_radius"] = radius
        run_span(span, steps, 0.5, prefix, short_first=short_first)
        states.append(problem.u.x.array.copy())
    *runs, ref = states
    errors = [np.sqrt(comm.allreduce(float(np.sum((a - ref) ** 2)), op=MPI.SUM)) for a in runs]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    print(f"rho_inf {radius}: errors against the 640-step reference {errors}, observed orders {orders}")
    assert np.all((orders > 1.8) & (orders < 2.3))


def test_checkpoint_restart_reaches_the_same_state(span, tmp_path):
    """One period in one go, or half a period, a checkpoint, and the other half from it."""
    scene, problem, _ = span
    comm = problem.domain.comm
    whole = run_span(span, 160, 1.0, "rs_whole_")
    final = problem.u.x.array.copy()
    first = run_span(span, 160, 0.5, "rs_first_")
    path = comm.bcast(str(tmp_path / "checkpoint.npz") if comm.rank == 0 else None, root=0)
    u_t = fem.Function(problem.W)
    u_t.x.array[:] = first.u_t
    save_checkpoint(path, problem, u_t, first.t, first.dt)
    u, u_t, t0, dt = load_checkpoint(path, problem)
    assert t0 == pytest.approx(first.t, rel=1e-14)
    assert np.array_equal(u, problem.u.x.array) and np.array_equal(u_t, first.u_t)
    second = run_span(span, 160, 1.0, "rs_second_", start=(u, u_t, t0, dt))
    assert second.t == pytest.approx(whole.t, rel=1e-12)
    diff = comm.allreduce(float(np.abs(problem.u.x.array - final).max()), op=MPI.MAX)
    scale = comm.allreduce(float(np.abs(final).max()), op=MPI.MAX)
    print(f"restart vs uninterrupted: max difference {diff / scale:.2e} of max |w|")
    # PETSc re-derives U_tt at a restart from two backward-Euler half steps of the first step:
    # with the checkpoint's step that was a first-order error (2.2e-3 of max |w| here); the
    # restart's first step of RESTART_STEP dt brings it to 2.5e-5
    assert diff < 1e-4 * scale


@pytest.mark.parametrize("what, words", [
    ("missing", ["no such checkpoint"]), ("directory", ["not a checkpoint", "Is a directory"]),
    ("not numpy", ["not a checkpoint", "pickle"]),  # numpy words it by version
    ("another npz", ["not a checkpoint", "KeyError", "checkpoint.npz a transient run wrote"])])
def test_a_bad_checkpoint_is_refused_on_every_rank(span, tmp_path, what, words):
    """transient.initial_state naming something that is not a checkpoint: a ValueError naming
    the key on every rank (bad input, exit 2); a directory or another file was an exception on
    rank 0 alone, while the others waited (an MPI abort, exit 4)."""
    _, problem, _ = span
    comm = problem.domain.comm
    root = Path(comm.bcast(str(tmp_path), root=0))
    path = root / ("checkpoint.npz" if what != "directory" else "a_directory")
    if comm.rank == 0:
        if what == "directory":
            path.mkdir()
        elif what == "not numpy":
            path.write_bytes(b"\x80\x04 not a checkpoint")
        elif what == "another npz":
            np.savez(path, u=np.zeros(3))
    comm.barrier()
    with pytest.raises(ValueError) as err:
        load_checkpoint(path, problem)
    for word in [f"transient.initial_state = {str(path)!r}", *words]:
        assert word in str(err.value)


SMALL = ["--set", "tape.width=0.8 mm", "--set", "operation.tension=0.0441 N"]


@pytest.mark.serial_only
@pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="starts its own MPI jobs")
def test_cli_transient_writes_series_history_checkpoint_and_restarts(tmp_path):
    """analysis.kind = "transient" through run_full_width.py on 2 ranks: from the dry contact at
    rest (its own equilibrium at speed 0) it is steady at once; a restart from the checkpoint too."""
    import json

    from test_cli import COARSE, run
    args = [*COARSE, *SMALL, "--set", "analysis.kind=transient", "--set", "transient.initial_state=dry",
            "--set", "transient.steady_tolerance=1e-3 1/s", "--out", str(tmp_path)]
    proc = run(args, ranks=2)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((tmp_path / "summary.json").read_text())
    tr = summary["transient"]
    assert tr["steady"] and tr["reason_name"] == "CONVERGED_USER" and tr["steps"] >= 3
    for name in ("series.xdmf", "series.h5", "history.csv", "checkpoint.npz", "fields.xdmf"):
        assert (tmp_path / name).exists(), name
    assert not list(tmp_path.glob("*.tmp*"))
    history = np.loadtxt(tmp_path / "history.csv", delimiter=",", skiprows=1)
    assert history.shape[1] == 8 and history[-1, 4] == pytest.approx(summary["traction_ratio"], rel=1e-9)
    assert history[-1, 5] == pytest.approx(summary["flying_height_m"], rel=1e-9)
    with np.load(tmp_path / "checkpoint.npz") as ck:
        assert float(ck["t"]) == pytest.approx(tr["time_s"], rel=1e-12)
    again = tmp_path / "again"
    proc = run([*args[:-1], str(again), "--set", f"transient.initial_state={tmp_path / 'checkpoint.npz'}"],
               ranks=1)
    assert proc.returncode == 0, proc.stderr[-3000:]
    second = json.loads((again / "summary.json").read_text())
    assert second["transient"]["time_s"] > tr["time_s"]
    assert second["traction_ratio"] == pytest.approx(summary["traction_ratio"], rel=1e-6)
    assert "not steady" not in proc.stdout
    # transient.final_time before the steady tolerance: the run has converged (the TS's reason),
    # and says its state is not steady
    short = run([*args, "--set", "transient.final_time=100 ns", "--set",
                 "transient.steady_tolerance=1e-30 1/s"], ranks=1)
    assert short.returncode == 0, short.stderr[-3000:]
    assert "warning: not steady: transient.final_time came first" in short.stdout
    # a restart whose checkpoint is at final_time or later has nothing to integrate: refused
    # (it reported CONVERGED_ITERATING with dt inf), before anything is written
    late = tmp_path / "late"
    with np.load(tmp_path / "checkpoint.npz") as ck:  # the short run's, at 100 ns
        t_ck = float(ck["t"])
    done = run([*args[:-1], str(late), "--set", f"transient.initial_state={tmp_path / 'checkpoint.npz'}",
                "--set", f"transient.final_time={t_ck!r} s"], ranks=1)
    assert done.returncode == 2 and "nothing is left to integrate" in done.stderr, done.stderr[-3000:]
    assert not late.exists() or not any(late.iterdir())


def benchmark_transient():
    """runs/benchmarks/benchmark_transient.py as a module (its SMALL scene and settings)."""
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parents[1] / "runs" / "benchmarks" / "benchmark_transient.py"
    spec = importlib.util.spec_from_file_location("benchmark_transient", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench


@pytest.mark.long
@pytest.mark.parametrize("scene_file, narrow", [(None, True), ("ch4_single_land_50_450.toml", False)])
def test_run_to_steady_state_matches_the_steady_solve(tmp_path, scene_file, narrow):
    """From the dry contact at rest, the speed ramped from 0 to the scene's in 1 ms, to a steady
    state: traction ratio and flying height within 0.5 % of the SNES steady solution
    (continuation.solve), on the default scene narrowed to 0.8 mm on a coarse mesh and on the
    (50, 450) um single-land cell at 2 m/s. Loose step tolerances (the path, not its accuracy,
    is thrown away). Recorded by runs/benchmarks/benchmark_transient.py in
    runs/recorded/benchmark_transient.txt."""
    from pathlib import Path
    from solver.pipeline import solve_steady, solve_transient, summary
    bench = benchmark_transient()
    path = None if scene_file is None else Path(__file__).resolve().parents[1] / "runs" / scene_file
    overrides = bench.SMALL if narrow else []
    opts = PETSc.Options()
    for key, value in bench.LOOSE.items():
        opts[key] = value
    try:
        comm = MPI.COMM_WORLD
        scene = load_scene(path, overrides + bench.TRANSIENT)
        steady = summary(solve_steady(scene, comm))  # the same mesh (solver.mesh.wrap_exit_size)
        out = comm.bcast(str(tmp_path), root=0)
        figures = summary(solve_transient(scene, comm, out))
    finally:
        for key in bench.LOOSE:
            opts.delValue(key)
    assert figures["transient"]["steady"]
    for key in ("traction_ratio", "flying_height_m"):
        assert figures[key] == pytest.approx(steady[key], rel=5e-3), key


def test_benchmark_transient_prints_both_solves(tmp_path, capsys):
    """runs/benchmarks/benchmark_transient.py on its narrow scene for 2 us: the steady solve,
    the transient line (steps, step range, difference to the steady figures), the explicit step
    count; the loose step tolerances it sets are removed afterwards."""
    bench = benchmark_transient()
    out = MPI.COMM_WORLD.bcast(str(tmp_path), root=0)
    assert bench.main(["--set", "transient.final_time=2 us", "--out", out]) == 0
    text = capsys.readouterr().out
    if MPI.COMM_WORLD.rank == 0:
        assert "steady SNES:" in text and "explicit 5 ns steps for the same time: 400" in text
        assert "transient TS: CONVERGED_TIME at t = 2e-06 s" in text and "against the steady solve" in text
        assert (tmp_path / "history.csv").exists()
    assert not PETSc.Options().hasName("transient_ts_rtol")


def narrow_transient_pair(extra, variants):
    """The narrow scene (benchmark_transient's SMALL and TRANSIENT, plus ``extra``) from its dry
    contact at rest, run once for each of the two ``variants`` on the same problem: each a pair
    (PETSc options under its own prefix, TransientSolver keyword arguments). Returns the two
    TransientInfos and max|u_1 - u_2| / max|u_2| over the ranks."""
    from solver.pipeline import dry_state
    bench = benchmark_transient()
    scene = load_scene(None, [*bench.SMALL, *bench.TRANSIENT, *extra])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    start = dry_state(problem, scene)
    opts, infos, states = PETSc.Options(), [], []
    for k, (options, kwargs) in enumerate(variants):
        prefix = f"pair_{k}_"
        for key, value in options.items():
            opts[prefix + key] = value
        solver = TransientSolver(problem, scene.transient, prefix=prefix, **kwargs)
        solver.set_state(start)
        try:
            infos.append(solver.solve())
            states.append(problem.u.x.array.copy())
        finally:
            solver.destroy()
            for key in options:
                opts.delValue(prefix + key)
    comm = problem.domain.comm
    diff = comm.allreduce(float(np.abs(states[0] - states[1]).max()), op=MPI.MAX)
    scale = comm.allreduce(float(np.abs(states[1]).max()), op=MPI.MAX)
    return infos[0], infos[1], diff / scale


def loose_options(**more) -> dict:
    """benchmark_transient's LOOSE step tolerances as options under a solver's own prefix."""
    return {**{k.removeprefix("transient_"): v for k, v in benchmark_transient().LOOSE.items()},
            **more}


def test_predictor_saves_newton_iterations_to_the_same_state():
    """The narrow scene's first 20 us from the dry contact at rest at full speed from t = 0
    (the benchmark's loose step tolerances; under its ramp Newton takes 2 iterations a step
    either way), with each step's Newton started from the prediction X0 + dt V0 where it
    lowers the residual (the default) and from X0 alone (-transient_predictor 0), Newton to
    snes_rtol alone (path_rtol 0): the same steps to the same state (to the Newton
    tolerance), the prediction taken at most steps, fewer Newton iterations."""
    on, off, diff = narrow_transient_pair(
        ["transient.final_time=20 us", "transient.speed_schedule="],
        [(loose_options(predictor=True, path_rtol=0.0), {}),
         (loose_options(predictor=False, path_rtol=0.0), {})])
    print(f"predictor: {on.newton_iterations} Newton its ({on.predicted_starts} predicted starts "
          f"in {on.steps} steps), without: {off.newton_iterations}; state difference {diff:.1e}")
    assert (on.steps, on.rejected_steps) == (off.steps, off.rejected_steps)
    assert on.time_s == pytest.approx(off.time_s, rel=1e-12)
    assert diff < 1e-6
    assert off.predicted_starts == 0 and on.predicted_starts > on.steps // 2
    assert on.newton_iterations < off.newton_iterations


@pytest.mark.parametrize("fraction", [0.5, 1.0])
def test_load_figures_count_the_tension_a_schedule_applies(fraction):
    """A tension schedule's fraction f scales the belt-wrap load (TapeProblem.set_tension): the
    force balance, the traction ratio and the history's figures are at that load. They took
    the scene's full tension, so a state at f = 0.5 read as 50 % out of balance and its
    traction ratio half its value."""
    from solver import continuation
    from solver.transient_output import Figures
    scene = load_scene(None, [*FREE_SPAN, "operation.tension=0.02 N", "operation.tape_speed=0"])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    assert scene.operation.tape_speed == 0 and not problem.with_air
    problem.initial_guess()
    problem.set_speed(0.0)
    problem.set_tension(fraction)
    continuation.dry(problem, scene.numerics, final=True)
    balance = metrics.force_balance(problem, metrics.owned_data(problem))
    t = problem.domain.tags
    area = (t.wrap_end - t.wrap_start) * (t.y_max - t.y_min)
    assert balance.belt_wrap == pytest.approx(fraction * scene.belt_wrap_pressure * area, rel=1e-12)
    assert balance.residual < 1e-6
    traction = Figures(problem, (0.5 * (t.wrap_start + t.wrap_end), 0.5 * t.y_max))()[0]
    assert traction == pytest.approx(balance.contact / balance.belt_wrap, rel=0.02)  # in the wrap


@pytest.mark.parametrize("key, schedule", [("speed_schedule", "0: 1, 0.4 ms: 1"),
                                           ("tension_schedule", "0: 1, 0.2 ms: 1, 0.4 ms: 0.9")])
def test_steady_only_once_the_schedules_have_ended(span, key, schedule):
    """The span at rest with no load is steady from t = 0 (U_t = 0); with a schedule whose last
    point is at 0.4 ms the run goes on to it (it stopped after 3 steps: a dry start before a
    later speed step read as steady and never got there), then stops steady."""
    scene, problem, _ = span
    settings = dataclasses.replace(scene.transient, steady_tolerance=1e-3, final_time=2e-3,
                                   dt_initial=2e-5, dt_min=1e-9, dt_max=5e-5, **{key: schedule})
    solver = TransientSolver(problem, settings, prefix="sched_")
    solver.set_state()
    try:
        info = solver.solve()
    finally:
        solver.destroy()
    assert solver.schedule_end == pytest.approx(4e-4)
    assert info.steady and 4e-4 * (1 - 1e-12) <= info.time_s < 1e-3


def test_post_step_after_a_failed_step_records_nothing(span):
    """PETSc calls the post-step hook after a failed step too (reason < 0, the state the last
    accepted one): no history row, no steady count, and the failure stands."""
    scene, problem, _ = span
    calls = []
    solver = TransientSolver(problem, scene.transient, prefix="failed_",
                             observer=lambda s, t: calls.append(t))
    try:
        solver._steady_count = 2
        failed = SimpleNamespace(getConvergedReason=lambda: -1,
                                 setConvergedReason=lambda r: calls.append(("reason", r)))
        solver._post_step(failed)
        assert calls == [] and solver._steady_count == 2
    finally:
        solver.destroy()


@pytest.mark.parametrize("t0, digits", [(2e-4, 10), (1.2345678901234567e-4, 10), (1.2345678901234567e-4, 16)])
def test_a_restart_in_place_keeps_one_history_row_per_time(span, tmp_path, t0, digits):
    """A restart from the checkpoint in its own directory: the history keeps the rows up to the
    checkpoint's time, whose row is not written again (also where it was written with the 11
    digits of before 2026-12-25, 5e-11 off t0), and the checkpoint is not rewritten at the
    start (it held the short first step RESTART_STEP dt as the step to go on with)."""
    from solver.pipeline import _flying_point
    from solver.transient_output import CHECKPOINT, COLUMNS, HISTORY, TransientOutput
    scene, problem, _ = span
    comm = problem.domain.comm
    out = Path(comm.bcast(str(tmp_path) if comm.rank == 0 else None, root=0))
    times = (0.0, 0.5 * t0, t0, 1.5 * t0)
    if comm.rank == 0:
        rows = "".join(",".join(f"{v:.{digits}e}" for v in (t, 1e-4, 1, 1, 0, 0, 0, 1)) + "\n"
                       for t in times)
        (out / HISTORY).write_text(",".join(COLUMNS) + "\n" + rows)
    comm.barrier()
    output = TransientOutput(problem, scene.transient, out, _flying_point(problem.domain))
    output.start(t0)
    try:
        for t in (t0, 1.25 * t0):
            output(SimpleNamespace(rate=0.0), t)
        assert not (out / CHECKPOINT).exists()
    finally:
        output.xdmf.close()
    comm.barrier()
    got = np.loadtxt(out / HISTORY, delimiter=",", skiprows=1)[:, 0]
    assert got == pytest.approx([0.0, 0.5 * t0, t0, 1.25 * t0], rel=1e-9, abs=1e-20)


def test_a_dry_start_is_under_the_tension_the_schedule_starts_with():
    """initial_state = 'dry' solves the dry contact at the tension schedule's value at t = 0:
    under the full tension, a schedule starting at half of it began with a (1 - f) BWP jolt."""
    from solver.pipeline import dry_state
    scene = load_scene(None, [*FREE_SPAN, "operation.tension=0.02 N", "operation.tape_speed=0",
                              "analysis.kind=transient", "transient.initial_state=dry",
                              "transient.tension_schedule=0: 0.5, 1 ms: 1"])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.u.x.array[:] = dry_state(problem, scene)
    problem.u.x.scatter_forward()
    problem.sync()
    balance = metrics.force_balance(problem, metrics.owned_data(problem))
    t = problem.domain.tags
    area = (t.wrap_end - t.wrap_start) * (t.y_max - t.y_min)
    assert balance.belt_wrap == pytest.approx(0.5 * scene.belt_wrap_pressure * area, rel=1e-12)
    assert balance.residual < 1e-6


@pytest.mark.parametrize("tape, roller", [("6 m/s", None), ("0", "2 m/s"), ("0", "0")])
def test_speed_fraction_counts_the_roller_speed(tape, roller):
    """The history's and summary's speed fraction is U = Vt + Vr over the scene's: a stationary
    tape on a turning roller read 0 at any fraction (it took the tape speed alone)."""
    extra = [f"operation.tape_speed={tape}"] + ([f"operation.roller_speed={roller}"] if roller else [])
    scene = load_scene(None, [*FREE_SPAN, *extra])
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.set_speed(0.5)
    moving = scene.operation.tape_speed + scene.roller_speed > 0
    assert problem.speed_fraction == pytest.approx(0.5 if moving else 0.0)
