"""Scene -> mesh -> problem -> solve -> metrics: the steady (and transient) data path in one place."""
from __future__ import annotations

import dataclasses
import resource
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from dolfinx import fem
from mpi4py import MPI

from solver import compat, continuation, metrics, retries, sequencing
from solver.analytic import dry_contact
from solver.mesh import Domain, build_domain, geometry_params, wrap_exit_size
from solver.nonlinear import SolveInfo, SolverError, log
from solver.problem import TapeProblem
from solver.scene import Scene, schedule_value


@dataclass
class SteadyResult:
    scene: Scene
    domain: Domain
    problem: TapeProblem
    info: SolveInfo
    data: metrics.Owned
    wall_time_s: float
    exit_refinements: int = 0    # halvings of the wrap exit's cells in the scene solved
    path_floor_retries: int = 0  # thickenings of the paths' film floor in the scene solved
    failed_tries: int = 0        # tries that failed before the one solved


def solve_steady(scene: Scene, comm) -> SteadyResult:
    """Mesh the scene, solve the steady problem and gather the nodal data (raises on failure).
    A failure that finer wrap-exit cells or a thicker path cure is solved again with them
    (solve_again). Both times are wall clock, the slowest rank's: ``info.wall_time_s`` the whole
    solve, on the direct path as on the sequenced one (the solvers' set-up, the coarse mesh and
    its problem, the tangents and any failed tries included), ``wall_time_s`` the mesh and problem
    as well; the iteration counts are the last try's."""
    comm.Barrier()
    start = time.perf_counter()
    try:
        return _solve_on_mesh(scene, comm, start, spent=0.0)
    except SolverError as err:
        failed = _detached(err)
    return solve_again(scene, comm, failed, start)


def solve_again(scene: Scene, comm, failed: SolverError, start: float | None = None) -> SteadyResult:
    """After ``failed``, the scene's SolverError: the scene solved again from rest with what cures
    such a failure (solver.retries: half the wrap exit's cells, up to numerics.exit_refinements
    times, then paths at a thicker film floor on its own mesh, up to numerics.path_floor_retries
    times); the result's scene is the one solved (numerics.h_wrap_exit or path_film_floor set),
    its ``exit_refinements`` and ``path_floor_retries`` the halvings and thickenings in that scene
    and ``failed_tries`` the tries before it. Otherwise the last try's failure is raised, its
    message followed by what the tries before it met. Times as solve_steady's, from ``start``."""
    start = time.perf_counter() if start is None else start
    tries = retries.Tries(scene, failed)
    while (following := tries.next_scene()) is not None:
        _say(comm, tries.announce())
        try:
            result = _solve_on_mesh(following, comm, start, spent=_slowest(comm, start))
        except SolverError as err:
            tries.failed(_detached(err))
            continue
        return dataclasses.replace(result, exit_refinements=tries.solved_exits,
                                   path_floor_retries=tries.paths, failed_tries=len(tries.tried))
    raise tries.error()


def _detached(err: SolverError) -> SolverError:
    """``err`` without its traceback and the exceptions it was raised in: their frames hold the
    failed try's mesh, problem and solvers, which then go before the next try."""
    err.__traceback__ = err.__context__ = err.__cause__ = None
    return err


def _solve_on_mesh(scene: Scene, comm, start: float, spent: float) -> SteadyResult:
    """One try of :func:`solve_steady` on the scene's own mesh, timed from ``start``; the
    solve's time includes ``spent`` [s], the failed tries' before it."""
    domain = build_domain(geometry_params(scene), comm)
    problem = TapeProblem(domain, scene)
    _log_mesh(problem)
    problem.initial_guess()
    comm.Barrier()
    solve_start = time.perf_counter()
    if sequencing.applies(scene):
        info = sequencing.solve(problem, scene, say=lambda text: _say(comm, text))
    else:
        info = continuation.solve(problem, scene)
    info = dataclasses.replace(info, wall_time_s=spent + _slowest(comm, solve_start))
    data = metrics.owned_data(problem)
    return SteadyResult(scene, domain, problem, info, data, _slowest(comm, start))


def _slowest(comm, start: float) -> float:
    """Seconds since ``start`` on the slowest rank of ``comm``."""
    return comm.allreduce(time.perf_counter() - start, op=MPI.MAX)


def _log_mesh(problem: TapeProblem) -> None:
    log.info("mesh: %d cells, %d unknowns (%s) on %d rank(s)",
             problem.domain.mesh.topology.index_map(2).size_global,
             compat.petsc_vec(problem.u).getSize(), "w, p" if problem.with_air else "w",
             problem.domain.comm.size)


def _say(comm, text: str) -> None:
    if comm.rank == 0:
        print(text, flush=True)


def contact_area(result: SteadyResult) -> float:
    """A_c: the apparent contact (wrap) area [m^2]."""
    t = result.domain.tags
    return (t.wrap_end - t.wrap_start) * (t.y_max - t.y_min)


@dataclass
class TransientResult(SteadyResult):
    """A transient run's final state (``info`` in SolveInfo terms for :func:`summary`) and
    what the TS did (``transient``)."""
    transient: object = None  # solver.transient.TransientInfo


def solve_transient(scene: Scene, comm, out_dir: Path) -> TransientResult:
    """Mesh the scene and integrate it in time from rest or ``transient.initial_state`` to a
    steady state or ``transient.final_time``, writing the series, history and checkpoints into
    ``out_dir`` (raises SolverError on failure, after writing the last accepted state)."""
    from solver.transient import TransientSolver
    from solver.transient_output import TransientOutput, load_checkpoint
    start = time.perf_counter()
    domain = build_domain(geometry_params(scene), comm)
    problem = TapeProblem(domain, scene)
    _log_mesh(problem)
    settings = scene.transient
    output = TransientOutput(problem, settings, out_dir, _flying_point(domain))
    start_state = dry_state(problem, scene) if settings.initial_state == "dry" else None
    solver = TransientSolver(problem, settings, observer=output)
    try:
        if settings.initial_state == "rest":
            solver.set_state()
        elif start_state is not None:
            solver.set_state(start_state)
        else:
            solver.set_state(*load_checkpoint(settings.checkpoint, problem))
        output.start(solver.t0)
        try:
            info = solver.solve()
        except SolverError:  # on every rank: the series and the last checkpoint up to the failure
            output.close(solver)
            raise
        output.close(solver)  # (after anything else, one rank may be alone: no collective call)
    finally:
        solver.destroy()  # its TS and matrices, and its defaults under transient_
    data = metrics.owned_data(problem)
    solve_info = SolveInfo(True, info.reason, info.reason_name, info.newton_iterations,
                           info.linear_iterations, info.wall_time_s)
    return TransientResult(scene, domain, problem, solve_info, data, time.perf_counter() - start,
                           transient=info)


def dry_state(problem: TapeProblem, scene: Scene):
    """The static dry contact at rest (speed 0, ambient pressure) as local values of ``u``,
    under the tension the transient's schedule applies at t = 0."""
    problem.initial_guess()
    problem.set_speed(0.0)
    problem.set_tension(schedule_value(scene.transient.tension_points, 0.0))
    continuation.dry(problem, scene.numerics, final=True)
    return problem.u.x.array.copy()


def flying_point(result: SteadyResult) -> tuple[float, float]:
    """(x, y) of the flying height: wrap centre, centre of the land nearest the tape centre."""
    return _flying_point(result.domain)


def centre_land(domain: Domain) -> int:
    """Index into domain.lands of the land whose centre is nearest the tape centre."""
    t = domain.tags
    y_mid = 0.5 * (t.y_min + t.y_max)
    return min(range(len(t.lands)), key=lambda k: abs(0.5 * (t.lands[k][1] + t.lands[k][2]) - y_mid))


def _flying_point(domain: Domain) -> tuple[float, float]:
    t = domain.tags
    _, y0, y1 = t.lands[centre_land(domain)]
    return 0.5 * (t.wrap_start + t.wrap_end), 0.5 * (y0 + y1)


def summary(result: SteadyResult) -> dict:
    """The summary.json dictionary (every value reduced over the communicator)."""
    p, d, data, comm = result.problem, result.domain, result.data, result.domain.comm
    bwp = result.scene.belt_wrap_pressure
    lands = metrics.land_loads(p, data)
    balance = metrics.force_balance(p, data)
    t = d.tags
    chi = metrics.wrap_weight(data.x, t.wrap_start, t.wrap_end)
    in_wrap = (data.land >= 0) & (chi > 0)
    traction = metrics.traction_ratio(comm.allreduce(float(np.sum(data.contact * chi)), op=MPI.SUM),
                                      p.belt_wrap_pressure * contact_area(result))
    h_min = comm.allreduce(float(data.h[in_wrap].min(initial=np.inf)), op=MPI.MIN)
    pc_max = _max_contact_pressure(result)
    x_f, y_f = flying_point(result)
    h_f = metrics.point_values(_clearance_function(p), np.array([[x_f, y_f]]))[0]
    imap = p.V.dofmap.index_map
    info = result.info
    return {
        "converged": bool(info.converged),
        "scene": result.scene.to_dict(),
        "mesh": {"cells": d.mesh.topology.index_map(2).size_global,
                 "dofs": {"w": imap.size_global * p.V.dofmap.index_map_bs,
                          "p": _free_pressure_dofs(p)},
                 "ranks": comm.size, **_exit_resolution(result, h_f)},
        "solver": {"kind": result.scene.analysis.kind, "contact_model": result.scene.contact.model,
                   "newton_iterations": info.newton_iterations,
                   "linear_iterations": info.linear_iterations, "continuation_steps": info.continuation_steps,
                   "rejected_continuation_steps": info.rejected_steps,
                   "coarse_mesh_newton_iterations": info.coarse_newton_iterations,
                   "reused_jacobians": info.reused_jacobians,
                   "exit_refinements": result.exit_refinements,
                   "path_floor_retries": result.path_floor_retries,
                   "failed_tries": result.failed_tries,
                   "snes_reason": info.reason, "snes_reason_name": info.reason_name,
                   "solve_time_s": info.wall_time_s, "wall_time_s": result.wall_time_s,
                   "peak_rss_MB_max_rank": _peak_rss_mb(comm, MPI.MAX),
                   "peak_rss_MB_all_ranks": _peak_rss_mb(comm, MPI.SUM)},
        "belt_wrap_pressure_Pa": bwp,
        "traction_ratio": traction,
        "flying_height_m": h_f,
        "flying_height_point_m": [x_f, y_f],
        "min_land_clearance_m": h_min,
        "max_penetration_m": max(0.0, -h_min),
        "air_overpressure_over_bwp_centre": metrics.centre_line_overpressure(p),
        **_air_extremes(p, bwp),
        "contact_pressure_max_over_bwp": pc_max / bwp,
        "force_balance_residual": balance.residual,
        "force_balance_N": dataclasses.asdict(balance),
        "lands": [dataclasses.asdict(land) for land in lands],
        "dry_contact_closed_form": _closed_form(result.scene),
        **({"transient": {**dataclasses.asdict(result.transient),
                          "speed_fraction": p.speed_fraction,
                          "tension_fraction": p.c["tension_factor"].value}}
           if getattr(result, "transient", None) is not None else {}),
    }




def _exit_resolution(result: SteadyResult, h_f: float) -> dict:
    """The wrap exit's length sqrt(2 R h_f) [m] (where the roller falls away from the tape by
    the flying height h_f) and how many cells of the exit size (solver.mesh.wrap_exit_size) it holds. Below
    EXIT_CELLS the exit pressure spike is under-resolved: the flying-height sweep stalled with
    0.9-2.3 cells and two stress cases fell below vacuum with 3.0-3.4 (one of them, on dolfinx
    0.9, with 6.0 too; physical with 12.5 on both releases): runs/recorded/flying_height.txt,
    stress_test_rerun.txt. A warning only: the vacuum check refuses what it must.
    Empty without air."""
    if not result.problem.with_air or not h_f > 0:
        return {}
    size = wrap_exit_size(result.scene)
    length = float(np.sqrt(2 * result.scene.roller.radius * h_f))
    return {"wrap_exit_length_m": length, "h_wrap_exit_m": size, "wrap_exit_cells": length / size}


def _air_extremes(problem, bwp: float) -> dict:
    """Summary keys of the smallest and largest air pressure (none without air)."""
    ext = metrics.air_pressure_extremes(problem)
    if not ext:
        return {}
    pa = problem.scene.air.ambient_pressure
    return {"air_overpressure_max_over_bwp": (ext["max"]["p_Pa"] - pa) / bwp,
            "air_overpressure_min_over_bwp": (ext["min"]["p_Pa"] - pa) / bwp,
            "air_pressure_min_Pa": ext["min"]["p_Pa"],
            "air_pressure_min_point_m": ext["min"]["point_m"]}


def _clearance_function(problem) -> fem.Function:
    h = fem.Function(problem.V)
    h.interpolate(compat.expression(problem.clearance(), problem.V))
    return h


def _max_contact_pressure(result: SteadyResult) -> float:
    local = metrics.nodal_contact_pressure(result.problem, result.data)
    return result.domain.comm.allreduce(float(local.max(initial=0.0)), op=MPI.MAX)


def _free_pressure_dofs(problem) -> int:
    """Pressure unknowns that are not known (ambient) a priori."""
    if not problem.with_air:
        return 0
    _, owned_known = problem.bcs[-1].dof_indices()
    known = problem.domain.comm.allreduce(int(owned_known), op=MPI.SUM)
    return problem.Q.dofmap.index_map.size_global - known


def _peak_rss_mb(comm, op) -> float:
    """Peak resident memory of this process so far [MB], reduced with ``op``."""
    return comm.allreduce(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, op=op)


def _closed_form(scene: Scene) -> dict | None:
    """The Ch. 3 closed form of the same roller (what interior lands approach at speed 0 with
    rigid contact); None for a smooth roller, {"unavailable": why} where the closed form
    cannot be evaluated (a land-groove cell narrower than about 0.01 of the bending length,
    a thick web on a large roller: a comparison lost, not the solve)."""
    if not scene.roller.grooved:
        return None
    t, r = scene.tape, scene.roller
    try:
        exact = dry_contact(t.youngs_modulus, t.poisson_ratio, t.thickness, r.radius,
                            scene.operation.tension, t.width, r.land_width, r.groove_width)
    except RuntimeError as err:  # the closed form's own refusals say why
        return {"unavailable": str(err)}
    except (ArithmeticError, np.linalg.LinAlgError) as err:
        return {"unavailable": f"{type(err).__name__}: {err}"}
    return {"state": exact.state, "land_line_load_N_per_m": exact.land_line_load,
            "corner_force_N_per_m": exact.corner_force, "inner_force_N_per_m": exact.inner_force,
            "half_patch_width_m": exact.half_patch_width}
