"""Output of a transient run: XDMF time series, CSV time histories and atomic checkpoints.

* ``series.xdmf`` + ``series.h5``: w [m], h [m], pc [Pa] and (with air) p_minus_pa [Pa] as
  degree-1 fields (the vertex values of the solution) at the start, at the first accepted step
  at or past every ``transient.output_interval``, and at the end (times as taken). Written under
  ``series.tmp.*`` and renamed when the run ends (or fails: then up to the failure), so a
  series that is there has every entry it names.
* ``history.csv``: one row per accepted step: t_s, dt_s, speed_fraction, tension_fraction,
  traction_ratio, flying_height_m, min_land_clearance_m, rate_per_s (max|U_t| / max|U|), with the
  definitions of ``summary.json``. A restart keeps the rows up to its start time.
* ``checkpoint.npz``: t, dt and U, U_t keyed by (sub-space, x, y) of each dof, so that it can be
  read on any number of ranks; written every ``transient.checkpoint_interval`` and at the end
  (also after a failure: the last accepted state), to ``checkpoint.tmp.npz`` then renamed.
"""
from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem import petsc as fem_petsc
from dolfinx.io import XDMFFile
from mpi4py import MPI
from petsc4py import PETSc

from solver import compat, metrics
from solver.mpi_main import on_root
from solver.contact import guide_recess
from solver.nonlinear import log
from solver.problem import LENGTH_SCALE

HISTORY, SERIES, CHECKPOINT = "history.csv", "series", "checkpoint.npz"
COLUMNS = ("t_s", "dt_s", "speed_fraction", "tension_fraction", "traction_ratio",
           "flying_height_m", "min_land_clearance_m", "rate_per_s")
KEY_RESOLUTION = 1e-10  # [m]: dof coordinates are matched on this grid


class Figures:
    """Traction ratio, flying height [m] and minimum land clearance in the wrap [m] of the
    current state, as in ``summary.json``, with forms compiled once."""

    def __init__(self, problem, point: tuple[float, float]):
        self.problem, self.point = problem, np.array([point])
        V, t = problem.V, problem.domain.tags
        n = V.dofmap.index_map.size_local * V.dofmap.index_map_bs
        x = V.tabulate_dof_coordinates()[:n]
        dxq = ufl.dx(domain=problem.domain.mesh,
                     metadata={"quadrature_degree": problem.scene.numerics.quadrature_degree})
        self.contact = fem.form(problem.contact_pressure() * ufl.TestFunction(V) * dxq)
        self.chi = metrics.wrap_weight(x[:, 0], t.wrap_start, t.wrap_end)
        on_land = np.zeros(n, dtype=bool)
        for _, y0, y1 in problem.domain.lands:
            on_land |= (x[:, 1] >= y0 - 1e-9) & (x[:, 1] <= y1 + 1e-9)
        self.in_wrap = on_land & (self.chi > 0)
        self.recess = guide_recess(x[:, 0], t.wrap_start, t.wrap_end, problem.scene.roller.radius)
        self.n = n
        self.h = fem.Function(V)
        self.h_expr = compat.expression(problem.clearance(), V)
        self.area = (t.wrap_end - t.wrap_start) * (t.y_max - t.y_min)

    def __call__(self) -> tuple[float, float, float]:
        comm = self.problem.domain.comm
        vec = fem_petsc.assemble_vector(self.contact)
        vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        traction = metrics.traction_ratio(comm.allreduce(float(np.dot(vec.array[: self.n], self.chi)), op=MPI.SUM),
                                          self.problem.belt_wrap_pressure * self.area)
        vec.destroy()
        h = self.problem.w.x.array[: self.n] * LENGTH_SCALE + self.recess
        h_min = comm.allreduce(float(h[self.in_wrap].min(initial=np.inf)), op=MPI.MIN)
        self.h.interpolate(self.h_expr)
        h_f = float(metrics.point_values(self.h, self.point)[0])
        return traction, h_f, h_min


class TransientOutput:
    """Observer of a :class:`~solver.transient.TransientSolver` writing into ``out_dir``."""

    def __init__(self, problem, settings, out_dir: Path, point: tuple[float, float]):
        self.problem, self.settings, self.out_dir = problem, settings, Path(out_dir)
        self.comm = problem.domain.comm
        self.figures = Figures(problem, point)
        self.V1 = compat.functionspace(problem.domain.mesh, "Lagrange", 1)
        self.fields = self._field_expressions()
        self.xdmf = None
        self.next_output = self.next_checkpoint = 0.0
        self.last = self.series_t = None

    def _field_expressions(self) -> list[tuple[fem.Function, fem.Expression]]:
        p, V1 = self.problem, self.V1
        exprs = [("w", p.c["W"] * p.w_hat), ("h", p.clearance()), ("pc", p.contact_pressure())]
        if p.with_air:
            exprs.append(("p_minus_pa", p.c["bwp"] * p.p_hat))
        return [(fem.Function(V1, name=name), compat.expression(e, V1)) for name, e in exprs]

    def start(self, t0: float) -> None:
        """Open the series and the history (keeping the history rows up to t0 on a restart)."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.last = on_root(self.comm, _start_history, self.out_dir / HISTORY, t0)
        self.xdmf = XDMFFile(self.comm, str(self.out_dir / f"{SERIES}.tmp.xdmf"), "w")
        self.xdmf.write_mesh(self.problem.domain.mesh)
        self.next_output = t0
        # a restart's start state is its checkpoint (rewriting it there would store the short
        # first step, RESTART_STEP dt, as the step to go on with)
        self.next_checkpoint = t0 + self.settings.checkpoint_interval if t0 > 0 else t0

    def __call__(self, solver, t: float) -> None:
        """After every accepted step (and at the start): history row, series, checkpoint."""
        traction, h_f, h_min = self.figures()
        c = self.problem.c
        # on a restart the history already holds the start's row (kept by _start_history)
        new_row = self.last is None or t > self.last
        dt = 0.0 if self.last is None else t - self.last
        self.last = t
        row = (t, dt, self.problem.speed_fraction,
               c["tension_factor"].value, traction, h_f, h_min, min(solver.rate, 1e300))
        if new_row:
            on_root(self.comm, _append_row, self.out_dir / HISTORY, row)
        if t >= self.next_output * (1 - 1e-12):
            self.write_series(t)
            self.next_output = t + self.settings.output_interval
            rate = f", step {dt:.3g} s, max|du/dt| / max|u| {row[7]:.3g} /s" if dt > 0 else ""
            log.info("t = %.4g s: speed %.3g and tension %.3g of the scene's, traction ratio "
                     "%.4f, flying height %.1f nm%s", t, row[2], row[3], traction, h_f * 1e9, rate)
        if t > 0 and t >= self.next_checkpoint * (1 - 1e-12):
            save_checkpoint(self.out_dir / CHECKPOINT, self.problem, solver.u_t, t, solver.ts.getTimeStep())
            self.next_checkpoint = t + self.settings.checkpoint_interval

    def write_series(self, t: float) -> None:
        self.series_t = t
        for f, expr in self.fields:
            f.interpolate(expr)
            self.xdmf.write_function(f, t)

    def close(self, solver) -> None:
        """Last series entry and checkpoint, then the series is renamed into place."""
        t = solver.ts.getTime()
        if t != self.series_t:  # one entry per time: HDF5 refuses a second dataset of that name
            self.write_series(t)
        save_checkpoint(self.out_dir / CHECKPOINT, self.problem, solver.u_t, t, solver.ts.getTimeStep())
        self.xdmf.close()
        self.comm.barrier()
        on_root(self.comm, _series_into_place, self.out_dir)


def _series_into_place(out_dir: Path) -> None:
    """Rename the closed series (SERIES.tmp.xdmf + .h5) to SERIES.xdmf + .h5."""
    tmp = out_dir / f"{SERIES}.tmp.xdmf"
    text = tmp.read_text().replace(f"{SERIES}.tmp.h5", f"{SERIES}.h5")
    os.replace(out_dir / f"{SERIES}.tmp.h5", out_dir / f"{SERIES}.h5")
    _atomic_text(out_dir / f"{SERIES}.xdmf", text)
    tmp.unlink()


# relative: a history row within this of a restart's t0 is the checkpoint's own (rows written
# before 2026-12-25 held 11 digits, 5e-11 relative; since, 17, which read back exactly)
SAME_TIME = 1e-10


def _append_row(path: Path, row: tuple) -> None:
    with open(path, "a") as f:
        f.write(",".join(f"{v:.16e}" for v in row) + "\n")  # 17 digits: t read back exactly


def _start_history(path: Path, t0: float) -> float | None:
    """Write the history's header and, on a restart at t0 > 0 [s], the rows of the earlier run
    up to t0 (its checkpoint's row included); a row that a killed run left short or unreadable
    ends them. Returns the time of the last row kept [s], None where none is."""
    rows, last = [], None
    if t0 > 0 and path.exists():
        for line in path.read_text().splitlines()[1:]:
            try:
                values = [float(v) for v in line.split(",")]
            except ValueError:
                break
            if len(values) != len(COLUMNS) or values[0] > t0 * (1 + SAME_TIME):
                break
            rows.append(line)
            last = t0 if abs(values[0] - t0) <= SAME_TIME * t0 else values[0]
    _atomic_text(path, ",".join(COLUMNS) + "\n" + "".join(r + "\n" for r in rows))
    return last


def _atomic_text(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _dof_keys(problem) -> tuple[np.ndarray, np.ndarray]:
    """(indices into W's local arrays, integer keys (sub, x, y)) of every local dof."""
    if problem.with_air:
        parts = [(0, problem.V, problem.w_map), (1, problem.Q, problem.p_map)]
    else:
        imap = problem.V.dofmap.index_map
        parts = [(0, problem.V, np.arange(imap.size_local + imap.num_ghosts))]
    index, keys = [], []
    for sub, space, dof_map in parts:
        xy = space.tabulate_dof_coordinates()[:, :2]
        index.append(np.asarray(dof_map, dtype=np.int64))
        keys.append(np.column_stack([np.full(xy.shape[0], sub), np.rint(xy / KEY_RESOLUTION)]).astype(np.int64))
    return np.concatenate(index), np.concatenate(keys)


def _owned(problem, index: np.ndarray) -> np.ndarray:
    """Which of ``index`` (into W's local arrays) this rank owns."""
    return index < problem.W.dofmap.index_map.size_local * problem.W.dofmap.index_map_bs


def save_checkpoint(path: Path, problem, u_t: fem.Function, t: float, dt: float) -> None:
    """Write U, U_t at time t [s] (and the next step dt [s]) atomically (collective)."""
    comm = problem.domain.comm
    path = Path(path)
    index, keys = _dof_keys(problem)
    owned = _owned(problem, index)
    index, keys = index[owned], keys[owned]
    parts = comm.gather((keys, problem.u.x.array[index], u_t.x.array[index]), root=0)
    if comm.rank == 0:
        keys, u, v = (np.concatenate(a) for a in zip(*parts))
        tmp = path.with_name(path.stem + ".tmp.npz")
        with open(tmp, "wb") as f:
            np.savez(f, keys=keys, u=u, u_t=v, t=t, dt=dt)
        os.replace(tmp, path)
    comm.barrier()


def checkpoint_time(path: Path) -> float:
    """The time [s] a checkpoint file holds (ValueError naming transient.initial_state)."""
    return float(_read_checkpoint(Path(path), ("t",))["t"])


def _read_checkpoint(path: Path, keys=("keys", "u", "u_t", "t", "dt")) -> dict:
    """The arrays ``keys`` of a checkpoint file (ValueError naming transient.initial_state)."""
    if not path.exists():
        raise ValueError(f"transient.initial_state = {str(path)!r}: no such checkpoint")
    try:
        with np.load(path) as f:
            return {k: f[k] for k in keys}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as err:
        raise ValueError(f"transient.initial_state = {str(path)!r}: not a checkpoint of a "
                         f"transient run ({type(err).__name__}: {err}); give 'rest', 'dry' or "
                         "the checkpoint.npz a transient run wrote") from None


def load_checkpoint(path: Path, problem) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(U, U_t as local arrays on W, t [s], dt [s]) from a checkpoint of the same mesh."""
    comm = problem.domain.comm
    data = on_root(comm, _read_checkpoint, Path(path))
    lookup = {tuple(k): i for i, k in enumerate(data["keys"].tolist())}
    index, keys = _dof_keys(problem)
    rows = np.array([lookup.get(tuple(k), -1) for k in keys.tolist()], dtype=np.int64)
    missing = comm.allreduce(int((rows < 0).sum()), op=MPI.SUM)
    size = comm.allreduce(int(_owned(problem, index).sum()), op=MPI.SUM)
    if missing or size != len(data["keys"]):
        raise ValueError(f"transient.initial_state = {str(path)!r}: written for {len(data['keys'])} "
                         f"dofs, this mesh has {size}"
                         + (f", {missing} of them not in the checkpoint" if missing else "")
                         + " (was it written for another scene or mesh?)")
    u, u_t = np.zeros(problem.u.x.array.shape), np.zeros(problem.u.x.array.shape)
    u[index], u_t[index] = data["u"][rows], data["u_t"][rows]
    return u, u_t, float(data["t"]), float(data["dt"])
