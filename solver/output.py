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
from solver.metrics import nodal_contact_pressure

FIELD_FILES = ("fields.xdmf", "fields.h5")


def remove_stale(out_dir: Path, comm) -> None:
    """Delete results of an earlier run in ``out_dir`` before a new solve starts."""
    if comm.rank == 0:
        out_dir.mkdir(parents=True, exist_ok=True)
        for name in FIELD_FILES + ("summary.json",):
            (out_dir / name).unlink(missing_ok=True)
    comm.barrier()


def _nodal_field(V1, values_q: np.ndarray, Vq, name: str) -> fem.Function:
    """A degree-1 Function (for XDMF) from nodal values on the solution space."""
    fq = fem.Function(Vq)
    fq.x.array[: values_q.size] = values_q
    fq.x.scatter_forward()
    f1 = fem.Function(V1, name=name)
    f1.interpolate(fq)
    return f1


def write_fields(problem, data, out_dir: Path) -> None:
    """Write w [m], h [m], pc [Pa] and pc/BWP to ``fields.xdmf``/``fields.h5``."""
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

