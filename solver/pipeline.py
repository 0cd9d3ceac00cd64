"""Scene -> mesh -> problem -> solve -> metrics: the steady data path in one place."""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
from dolfinx import fem
from mpi4py import MPI

from solver import compat, metrics
from solver.mesh import Domain, build_domain, geometry_params
from solver.contact import PENALTY_DEPTHS
from solver.nonlinear import VI_PREFIX, SolveInfo, SteadySolver
from solver.problem import TapeProblem
from solver.scene import Scene


@dataclass
class SteadyResult:
    scene: Scene
    domain: Domain
    problem: TapeProblem
    info: SolveInfo
    data: metrics.Owned
    wall_time_s: float


def solve_steady(scene: Scene, comm) -> SteadyResult:
    """Mesh the scene, solve the steady problem and gather the nodal data (raises on failure)."""
    start = time.perf_counter()
    domain = build_domain(geometry_params(scene), comm)
    problem = TapeProblem(domain, scene)
    problem.initial_guess()
    info = _solve(problem, scene)
    data = metrics.owned_data(problem)
    return SteadyResult(scene, domain, problem, info, data, time.perf_counter() - start)


def _solve(problem: TapeProblem, scene: Scene) -> SolveInfo:
    """Newton; for rigid contact a penalty continuation, then optionally the VI (solver.contact)."""
    n = scene.numerics
    solver = SteadySolver(problem, rtol=n.rtol, max_it=n.max_it)
    if not problem.rigid:
        return solver.solve()
    steps = []
    for depth in PENALTY_DEPTHS:
        problem.set_penalty_depth(depth)
        steps.append(solver.solve(f"rigid contact, penalty step delta = {depth:g} m", rtol=1e-6))
    steps[-1] = solver.solve(f"rigid contact, penalty step delta = {PENALTY_DEPTHS[-1]:g} m")
    if n.rigid_vi:
        vi = SteadySolver(problem, rtol=n.rtol, max_it=n.max_it, prefix=VI_PREFIX, vi=True)
        steps.append(vi.solve("rigid contact, variational inequality"))
    return SolveInfo(True, steps[-1].reason, steps[-1].reason_name,
                     sum(s.newton_iterations for s in steps), sum(s.linear_iterations for s in steps),
                     sum(s.wall_time_s for s in steps), continuation_steps=len(steps) - 1)


def contact_area(result: SteadyResult) -> float:
    """A_c: the apparent contact (wrap) area [m^2]."""
    t = result.domain.tags
    return (t.wrap_end - t.wrap_start) * (t.y_max - t.y_min)


def flying_point(result: SteadyResult) -> tuple[float, float]:
    """(x, y) of the flying height: wrap centre, centre of the land nearest the tape centre."""
    t = result.domain.tags
    y_mid = 0.5 * (t.y_min + t.y_max)
    centres = [0.5 * (y0 + y1) for _, y0, y1 in t.lands]
    return 0.5 * (t.wrap_start + t.wrap_end), min(centres, key=lambda y: abs(y - y_mid))


def summary(result: SteadyResult) -> dict:
    """The summary.json dictionary (every value reduced over the communicator)."""
    p, d, data, comm = result.problem, result.domain, result.data, result.domain.comm
    bwp = result.scene.belt_wrap_pressure
    lands = metrics.land_loads(p, data)
    balance = metrics.force_balance(p, data)
    t = d.tags
    chi = metrics.wrap_weight(data.x, t.wrap_start, t.wrap_end)
    in_wrap = (data.land >= 0) & (chi > 0)
    traction = comm.allreduce(float(np.sum(data.contact * chi)), op=MPI.SUM) / (bwp * contact_area(result))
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
                 "dofs": {"w": imap.size_global * p.V.dofmap.index_map_bs, "p": 0},
                 "ranks": comm.size},
        "solver": {"kind": result.scene.analysis.kind, "contact_model": result.scene.contact.model,
                   "newton_iterations": info.newton_iterations,
                   "linear_iterations": info.linear_iterations, "continuation_steps": info.continuation_steps,
                   "snes_reason": info.reason, "snes_reason_name": info.reason_name,
                   "solve_time_s": info.wall_time_s, "wall_time_s": result.wall_time_s},
        "belt_wrap_pressure_Pa": bwp,
        "traction_ratio": traction,
        "flying_height_m": h_f,
        "flying_height_point_m": [x_f, y_f],
        "min_land_clearance_m": h_min,
        "max_penetration_m": max(0.0, -h_min),
        "air_overpressure_over_bwp_centre": 0.0,
        "contact_pressure_max_over_bwp": pc_max / bwp,
        "force_balance_residual": balance.residual,
        "force_balance_N": dataclasses.asdict(balance),
        "lands": [dataclasses.asdict(land) for land in lands],
    }


def _clearance_function(problem) -> fem.Function:
    h = fem.Function(problem.V)
    h.interpolate(compat.expression(problem.clearance(), problem.V))
    return h


def _max_contact_pressure(result: SteadyResult) -> float:
    local = metrics.nodal_contact_pressure(result.problem, result.data)
    return result.domain.comm.allreduce(float(local.max(initial=0.0)), op=MPI.MAX)
