"""Fields (XDMF + HDF5) and the JSON summary, written so that a partial file never looks final.

Fields are written under temporary names and renamed when complete; the summary is written
last, atomically, on rank 0.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
from dolfinx import fem
from dolfinx.io import XDMFFile

from solver import compat
from solver import metrics
from solver.metrics import nodal_contact_pressure
from solver.outdir import make_writable

FIELD_FILES = ("fields.xdmf", "fields.h5")
CSV_FILES = ("lateral_wrap_centre.csv", "longitudinal_centre_land.csv")


SERIES_FILES = ("series.xdmf", "series.h5", "series.tmp.xdmf", "series.tmp.h5")
RESTART_FILES = ("history.csv", "checkpoint.npz")
# postprocess.py's figures (lateral, longitudinal, map_<field>), in the formats matplotlib writes
FIGURE_STEMS = ("lateral", "longitudinal", "map_*")
FIGURE_SUFFIXES = ("eps", "jpeg", "jpg", "pdf", "pgf", "png", "ps", "raw", "rgba", "svg", "svgz",
                   "tif", "tiff", "webp")


def remove_stale(out_dir: Path, comm, what: str = "--out", restart: bool = False) -> None:
    """Make ``out_dir`` and delete an earlier run's results in it before a new solve starts:
    fields, CSVs, summary, a transient's series, history and checkpoint (kept where ``restart``:
    a transient run from that checkpoint goes on with its history), the figures postprocess.py
    drew of them; solver.outdir.OutputDirError (a ValueError) on every rank if it cannot be
    written."""
    make_writable(out_dir, comm, what)
    if comm.rank == 0:
        names = FIELD_FILES + CSV_FILES + ("summary.json",) + SERIES_FILES
        for name in names + (() if restart else RESTART_FILES):
            (out_dir / name).unlink(missing_ok=True)
        for stem in FIGURE_STEMS:
            for suffix in FIGURE_SUFFIXES:
                for path in out_dir.glob(f"{stem}.{suffix}"):
                    path.unlink(missing_ok=True)
    comm.barrier()


def _nodal_field(V1, values_q: np.ndarray, Vq, name: str) -> fem.Function:
    """A degree-1 Function (for XDMF) from nodal values on the solution space."""
    fq = fem.Function(Vq)
    fq.x.array[: values_q.size] = values_q
    fq.x.scatter_forward()
    f1 = fem.Function(V1, name=name)
    f1.interpolate(fq)
    return f1


def write_fields(problem, data, out_dir: Path, centre_point: tuple[float, float]) -> None:
    """Write w [m], h [m], pc [Pa], pc/BWP and (with air) p - pa [Pa] and (p - pa)/BWP to
    ``fields.xdmf``/``fields.h5``, and their lateral cross-section at the wrap centre and
    longitudinal one along the centre land through ``centre_point`` (x, y) as CSV."""
    mesh, comm = problem.domain.mesh, problem.domain.comm
    V1 = compat.functionspace(mesh, "Lagrange", 1)
    bwp = problem.scene.belt_wrap_pressure
    pc = nodal_contact_pressure(problem, data)
    fields = [
        _nodal_field(V1, data.w, problem.V, "w"),
        _nodal_field(V1, data.h, problem.V, "h"),
        _nodal_field(V1, pc, problem.V, "pc"),
        _nodal_field(V1, pc / bwp, problem.V, "pc_over_bwp"),
    ]
    if problem.with_air:
        fields += [_pressure_field(V1, problem.p, bwp, "p_minus_pa"),
                   _pressure_field(V1, problem.p, 1.0, "p_over_bwp")]
    tmp = out_dir / "fields.tmp.xdmf"
    with XDMFFile(comm, str(tmp), "w") as xdmf:
        xdmf.write_mesh(mesh)
        for f in fields:
            xdmf.write_function(f, 0.0)
    comm.barrier()
    if comm.rank == 0:
        text = (out_dir / "fields.tmp.xdmf").read_text().replace("fields.tmp.h5", "fields.h5")
        os.replace(out_dir / "fields.tmp.h5", out_dir / "fields.h5")
        _atomic_text(out_dir / "fields.xdmf", text)
        (out_dir / "fields.tmp.xdmf").unlink()
    comm.barrier()
    tags = problem.domain.tags
    x_c, y_c = centre_point
    write_cross_section(fields, np.column_stack([np.full(tags.y_nodes.size, x_c), tags.y_nodes]),
                        out_dir / "lateral_wrap_centre.csv", comm)
    write_cross_section(fields, np.column_stack([tags.x_nodes, np.full(tags.x_nodes.size, y_c)]),
                        out_dir / "longitudinal_centre_land.csv", comm)


def write_cross_section(fields, points: np.ndarray, path: Path, comm) -> None:
    """Values of the (degree-1) fields at (n, 2) points, one CSV row per point (rank 0)."""
    columns = [metrics.point_values(f, points) for f in fields]
    if comm.rank == 0:
        header = "x_m,y_m," + ",".join(f.name for f in fields)
        table = np.column_stack([points, *columns])
        tmp = path.with_suffix(".csv.tmp")
        np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.9e")
        os.replace(tmp, path)
    comm.barrier()


def _pressure_field(V1, p_hat: fem.Function, factor: float, name: str) -> fem.Function:
    f = fem.Function(V1, name=name)
    f.interpolate(p_hat)
    f.x.array[:] *= factor
    return f


def _atomic_text(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_summary(summary: dict, out_dir: Path, comm) -> None:
    """Write ``summary.json`` atomically on rank 0."""
    if comm.rank == 0:
        _atomic_text(out_dir / "summary.json", json.dumps(summary, indent=2, default=_jsonable) + "\n")
    comm.barrier()


def _jsonable(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")

