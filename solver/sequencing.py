"""Mesh sequencing: a converged state on a coarser mesh of the same scene, carried over to the
scene's mesh as the Newton starting point there.

Both meshes are conforming tensor products of graded node lines (geometry.builders), so a
Lagrange field of degree k on the coarse mesh is, in each rectangle, the tensor product of 1D
degree-k polynomials through the cell's k + 1 node lines in x and in y. It is gathered onto
that global table of node lines (every rank gets the whole coarse field: a few MB) and evaluated
exactly at the fine mesh's dof coordinates; no point location across ranks is needed.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from geometry import mesh_counts
from solver import continuation
from solver.contact import PENALTY_DEPTHS
from solver.mesh import EXIT_CELLS, build_domain, geometry_params, wrap_exit_size
from solver.nonlinear import OutOfReach, SolveInfo, SolverError, SteadySolver, log
from solver.problem import TapeProblem
from solver.refinement import scaled_sizes
from solver.scene import Scene, build_scene

COARSE_FACTOR = 2.0  # every mesh size of the coarse level, relative to the scene's
# The coarse level's grading (numerics.growth, where the scene's is gentler). The grading, not
# the sizes, sets most of the count of node lines across the width (each of the lands' edges
# grades from h_land_edge to h_land and h_groove): at growth 1.5 doubling every size keeps 387
# of the default scene's 515 lines, at 2.0 290, and the coarse level's factorisations, which
# grow faster than its unknowns, cost half as much. Its state is only the start of Newton on
# the scene's mesh, which takes as many steps from it (4 on the default scene: docs/performance.md).
COARSE_GROWTH = 2.0
# numerics.coarse_mesh = "auto" sequences meshes of at least this many cells: there the
# factorisation (2-5 s a Newton step on 2 ranks) dominates and the 20-40 continuation steps
# cost a quarter as much on the coarse mesh; below, the direct path is as quick.
MIN_CELLS = 10_000
# Where doubling the wrap exit's cells would leave fewer than EXIT_CELLS per exit length
# sqrt(2 R h0), the coarse level's exit holds this many instead (the default scene's coarse
# level holds 4.9; with 2.4, the previous default mesh's, it fell below vacuum). Before, such a
# scene was not sequenced at all and its own mesh took the whole speed path: 1.3-2.9 times the
# time at 1.414 and 2 times the default sizes and at tape speeds of 0.5-2 m/s
# (runs/recorded/sequencing_coarse_exit.txt).
COARSE_EXIT_CELLS = 4.5
FOIL_BEARING = 0.643  # h0 = 0.643 R (6 mu U / T')^(2/3), the classical foil bearing (Eq. 1.5.4)
# Coordinates [m] closer than this are one node line. Rounding them to 1e-12 m instead (until
# 2026-12-22) split a line whose coordinates, a rounding error apart, straddled a rounding
# boundary: (500, 300) um at 0.707 of the default sizes, 742 node lines found for 741.
_LINE_GAP = 1e-10


def _owned(space, values):
    """(coordinates (n, 2), values) of the dofs this rank owns (scalar space)."""
    n = space.dofmap.index_map.size_local
    return space.tabulate_dof_coordinates()[:n, :2], values[:n]


def _lines(t):
    """The distinct node lines of the coordinates ``t`` [m] (the mean of each group of
    coordinates less than _LINE_GAP apart, in increasing order) and each coordinate's line index."""
    order = np.argsort(t, kind="stable")
    sorted_index = np.cumsum(np.r_[True, np.diff(t[order]) > _LINE_GAP]) - 1
    index = np.empty(len(t), dtype=np.int64)
    index[order] = sorted_index
    return np.bincount(index, weights=t) / np.bincount(index), index


class TensorField:
    """A scalar Lagrange field of degree ``degree`` on a tensor-product mesh with cell vertex
    lines ``x_nodes``, ``y_nodes`` [m], held on every rank as the table of its nodal values."""

    def __init__(self, comm, space, values, x_nodes, y_nodes, degree: int):
        coords, vals = _owned(space, values)
        coords = np.concatenate(comm.allgather(coords))
        vals = np.concatenate(comm.allgather(vals))
        self.k = degree
        self.xv, self.yv = np.asarray(x_nodes), np.asarray(y_nodes)
        self.X, ix = _lines(coords[:, 0])
        self.Y, iy = _lines(coords[:, 1])
        expected = (degree * (len(self.xv) - 1) + 1, degree * (len(self.yv) - 1) + 1)
        if (len(self.X), len(self.Y)) != expected or len(vals) != expected[0] * expected[1]:
            raise ValueError(f"TensorField: {len(self.X)} x {len(self.Y)} node lines and "
                             f"{len(vals)} dofs, expected {expected[0]} x {expected[1]}: not a "
                             f"degree-{degree} Lagrange field on this tensor-product mesh")
        self.table = np.zeros(expected)
        self.table[ix, iy] = vals

    def _weights(self, nodes, vertices, t):
        """Cell indices and the k + 1 1D Lagrange weights at the points ``t``."""
        k = self.k
        cell = np.clip(np.searchsorted(vertices, t, side="right") - 1, 0, len(vertices) - 2)
        pts = nodes[k * cell[:, None] + np.arange(k + 1)[None, :]]      # (n, k + 1)
        w = np.ones_like(pts)
        for a in range(k + 1):
            for b in range(k + 1):
                if a != b:
                    w[:, a] *= (t - pts[:, b]) / (pts[:, a] - pts[:, b])
        return cell, w

    def __call__(self, points):
        """The field at the (n, 2) ``points`` [m] (inside the mesh)."""
        k = self.k
        cx, wx = self._weights(self.X, self.xv, points[:, 0])
        cy, wy = self._weights(self.Y, self.yv, points[:, 1])
        out = np.zeros(len(points))
        for a in range(k + 1):
            for b in range(k + 1):
                out += self.table[k * cx + a, k * cy + b] * wx[:, a] * wy[:, b]
        return out


def _parts(problem):
    """[(collapsed space, map into u's local array, degree)] of the problem's unknown."""
    n = problem.scene.numerics
    if not problem.with_air:
        return [(problem.V, np.arange(len(problem.u.x.array)), n.degree)]
    return [(problem.V, np.asarray(problem.w_map), n.degree),
            (problem.Q, np.asarray(problem.p_map), n.pressure_degree)]


def transfer(coarse, fine) -> None:
    """Set ``fine.u`` (a TapeProblem) to the state of ``coarse.u`` (a TapeProblem of the same
    scene on another tensor-product mesh of the same domain), evaluated at fine's dof
    coordinates. Both must carry the same fields (with or without air)."""
    if coarse.with_air != fine.with_air:
        raise ValueError("transfer: the coarse and fine problems must both carry air or neither")
    comm = fine.domain.comm
    tc = coarse.domain.tags
    u_c = coarse.u.x.array
    for (space_c, map_c, degree), (space_f, map_f, _) in zip(_parts(coarse), _parts(fine)):
        field = TensorField(comm, space_c, u_c[map_c], tc.x_nodes, tc.y_nodes, degree)
        coords = space_f.tabulate_dof_coordinates()[:, :2]
        fine.u.x.array[map_f] = field(coords)
    fine.u.x.scatter_forward()
    fine.sync()


def coarse_scene(scene: Scene) -> Scene | None:
    """The scene with every mesh size times COARSE_FACTOR and its growth (and growth_x, where
    set) at least COARSE_GROWTH; in a moving scene whose doubled wrap exit cells would hold fewer
    than EXIT_CELLS per exit length, the exit's cells 1 / COARSE_EXIT_CELLS of it instead (never
    finer than the scene's own). None where that mesh is not valid (a size too coarse for the
    pattern or the wrap). A film floor below numerics.path_film_floor is that floor there."""
    n = scene.numerics
    overrides = scaled_sizes(n, COARSE_FACTOR)
    overrides.append(f"numerics.growth={max(n.growth, COARSE_GROWTH)!r}")
    if n.growth_x is not None:
        overrides.append(f"numerics.growth_x={max(n.growth_x, COARSE_GROWTH)!r}")
    length, exit_size = exit_length(scene), wrap_exit_size(scene)
    if COARSE_FACTOR * exit_size * EXIT_CELLS > length > 0:
        overrides.append(f"numerics.h_wrap_exit={max(exit_size, length / COARSE_EXIT_CELLS)!r}")
    if continuation.thin_floor(scene):  # the floor comes down on the scene's mesh (_finish)
        overrides.append(f"air.film_floor={scene.numerics.path_film_floor!r}")
    try:
        coarse = build_scene(scene.to_dict(), overrides)
        geometry_params(coarse)  # validates the sizes against the pattern and the wrap
    except ValueError:
        return None
    return coarse


def foil_bearing_clearance(scene: Scene) -> float:
    """h0 = 0.643 R (6 mu U / T')^(2/3) [m], U = Vt + Vr: the classical foil bearing's
    clearance for the scene's roller, air, speeds and tension (0 at rest)."""
    speed = scene.operation.tape_speed + scene.roller_speed
    return FOIL_BEARING * scene.roller.radius * (6 * scene.air.viscosity * speed
                                                 / scene.tension_per_width) ** (2 / 3)


def exit_length(scene: Scene) -> float:
    """sqrt(2 R h0) [m]: where the roller falls away from the tape by the foil-bearing
    clearance h0 past the wrap exit, the length of the exit's pressure spike (0 at rest)."""
    return float(np.sqrt(2 * scene.roller.radius * foil_bearing_clearance(scene)))


def applies(scene: Scene) -> bool:
    """Whether :func:`solve` sequences this scene: numerics.coarse_mesh; never with the rigid
    VI, whose active-set Newton needs its own path; with "auto" only on meshes of MIN_CELLS
    cells or more whose coarse mesh still holds EXIT_CELLS cells along the wrap exit's length
    (an unresolved exit spike falls below vacuum: doubling the previous default's 50 um exit
    cells did, on the default scene)."""
    n = scene.numerics
    if n.coarse_mesh == "off" or (scene.contact.model == "rigid" and n.rigid_vi):
        return False
    coarse = coarse_scene(scene)
    if coarse is None:
        return False
    if n.coarse_mesh == "auto":
        nx, ny = mesh_counts(geometry_params(scene))
        moving = scene.operation.tape_speed + scene.roller_speed > 0
        if nx * ny < MIN_CELLS or (moving and wrap_exit_size(coarse) * EXIT_CELLS > exit_length(scene)):
            return False
    return True


def solve(problem, scene: Scene, say=lambda text: None) -> SolveInfo:
    """The steady state of ``problem`` (a TapeProblem of ``scene``, at its initial guess):
    :func:`continuation.solve` on the coarse mesh (to STEP_RTOL), :func:`transfer`, then Newton
    at the scene's speed and compliance on this mesh (and its film floor: :func:`_finish`).
    Where either stage fails, the direct continuation on this mesh (what :func:`applies` False
    does), and ``say`` tells why; the iterations reported are then the direct path's, the wall
    time includes the failed try. Not after OutOfReach (the compliance and film-floor paths),
    which is raised: the direct path reaches less far. After a state at vacuum on this mesh it
    does retry: near an under-resolved exit the discrete problem can have a second, spurious
    solution that one Newton path reaches and another does not (README, stress test)."""
    start = time.perf_counter()
    coarse = coarse_scene(scene)
    fine_start = problem.u.x.array.copy()  # initial_guess() sets w only, not the pressure
    stage, c_problem = "on its coarse mesh", None
    try:
        c_problem = TapeProblem(build_domain(geometry_params(coarse), problem.domain.comm), coarse)
        log.info("mesh sequencing: the path on a coarse mesh of %d cells, then Newton on the "
                 "scene's", c_problem.domain.mesh.topology.index_map(2).size_global)
        c_problem.initial_guess()
        first = continuation.solve(c_problem, coarse, loose=True)
        transfer(c_problem, problem)
        c_problem = None
        stage = "on the scene's mesh"
        last = _finish(problem, scene)
    except OutOfReach as err:
        # the soft-asperity path on the full width: the finer mesh stops sooner (P0 = 100 Pa on
        # the default scene: 5.5 kPa on the coarse mesh, 54 kPa on the direct path)
        where = "the coarse mesh" if stage == "on its coarse mesh" else "the scene's mesh"
        raise OutOfReach(f"on {where} of the mesh sequencing: {err}", finer_exit=err.finer_exit,
                         thicker_path=err.thicker_path) from None
    except SolverError as err:
        failure = err.diagnosis  # the advice is for the direct path's failure, if it fails too
    else:
        return _sequenced(first, last, start)
    # out of the except block, so that its traceback holds no frame of the coarse problem, and
    # that problem gone: the direct path does not carry the coarse mesh, forms and vectors
    c_problem = None
    say(f"mesh sequencing, {stage}: {failure} Solving on the scene's mesh from rest instead.")
    problem.u.x.array[:] = fine_start
    problem.u.x.scatter_forward()
    info = continuation.solve(problem, scene)
    return dataclasses.replace(info, wall_time_s=time.perf_counter() - start)


def _sequenced(first: SolveInfo, last: SolveInfo, start: float) -> SolveInfo:
    """The SolveInfo of the coarse path ``first`` and the finish ``last``, timed from ``start``."""
    return SolveInfo(True, last.reason, last.reason_name,
                     first.newton_iterations + last.newton_iterations,
                     first.linear_iterations + last.linear_iterations,
                     time.perf_counter() - start,
                     continuation_steps=first.continuation_steps + last.continuation_steps,
                     rejected_steps=first.rejected_steps + last.rejected_steps,
                     coarse_newton_iterations=first.newton_iterations,
                     reused_jacobians=first.reused_jacobians + last.reused_jacobians)


def _finish(problem, scene: Scene) -> SolveInfo:
    """Newton on the scene's mesh at its full speed (the last penalty depth if rigid), then, with
    a film floor below numerics.path_film_floor, the floor's path down to the scene's on this
    mesh from that floor, where the coarse mesh ran: on the (250, 250) um full width at 2.5 nm,
    Newton from the coarse mesh's state at 2.5 nm ran out of iterations (50, 181 s)."""
    if problem.rigid:
        problem.set_penalty_depth(PENALTY_DEPTHS[-1])
    problem.set_speed(1.0 if problem.with_air else 0.0)
    problem.set_compliance(scene.contact.compliance)
    thin = continuation.thin_floor(scene)
    problem.set_film_floor(scene.numerics.path_film_floor if thin else scene.air.film_floor)
    n = scene.numerics
    solver = SteadySolver(problem, rtol=n.rtol, max_it=n.max_it, reuse=n.jacobian_reuse)
    steps, rejected = [], []
    try:
        steps.append(solver.solve("steady solve on the scene's mesh from the coarse mesh's state",
                                  rtol=continuation.STEP_RTOL if thin else None))
        if problem.with_air:
            continuation.check_pressure(problem)
        if thin:
            steps += continuation.film_floor_path(problem, solver, scene.air.film_floor, rejected)
    finally:
        solver.destroy()
        problem.set_film_floor(scene.air.film_floor)
    return continuation.path_info(steps, rejected)
