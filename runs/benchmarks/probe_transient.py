#!/usr/bin/env python3
"""Where a transient's state changes fastest: benchmark_transient.py with a line per accepted step.

    mpirun -n 2 ../../.venv/bin/python -u probe_transient.py [benchmark_transient.py's arguments]

Each line gives t, the step, the rate max|du/dt|/max|u|, the largest |w_t| [um/s] and |p_t|
[BWP/s] with the point (x, y) [mm] where each sits, the step's Newton iterations and the TS's
rejected steps and Newton failures so far. Recorded output: runs/recorded/benchmark_transient.txt
(its commands with a "$ ... probe_transient.py" line; the probe's lines quoted as "#  t ...").
"""
from __future__ import annotations

import runpy
import sys
import time
from pathlib import Path

import numpy as np
from petsc4py import PETSc

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))
from solver import transient  # noqa: E402

_post_step = transient.TransientSolver._post_step
START = time.perf_counter()


def _largest(values, coords, comm):
    """(value, (x, y)) of the largest of ``values`` over the ranks."""
    i = int(np.argmax(values)) if len(values) else 0
    mine = (float(values[i]), tuple(coords[i][:2])) if len(values) else (-1.0, (0.0, 0.0))
    return max(comm.allgather(mine))


def probed(self, ts) -> None:
    _post_step(self, ts)
    p, rates = self.problem, self.u_t.x.array
    comm = p.domain.comm
    n_w = p.V.dofmap.index_map.size_local * p.V.dofmap.index_map_bs
    n_p = p.Q.dofmap.index_map.size_local
    w_t, x_w = _largest(np.abs(rates[p.w_map][:n_w]), p.V.tabulate_dof_coordinates()[:n_w], comm)
    p_t, x_p = _largest(np.abs(rates[p.p_map][:n_p]), p.Q.tabulate_dof_coordinates()[:n_p], comm)
    t = ts.getTime()
    PETSc.Sys.Print(
        f"PROBE t {t:.4e} dt {t - ts.getPrevTime():.3e} rate {self.rate:.3e} |w_t| {w_t:.3e} at "
        f"({x_w[0] * 1e3:.3f}, {x_w[1] * 1e3:.3f}) mm |p_t| {p_t:.3e} at ({x_p[0] * 1e3:.3f}, "
        f"{x_p[1] * 1e3:.3f}) mm newton {ts.getSNES().getIterationNumber()} rejects "
        f"{ts.getStepRejections()} snesfail {ts.getSNESFailures()} wall {time.perf_counter() - START:.0f}")


if __name__ == "__main__":
    transient.TransientSolver._post_step = probed
    sys.argv = [str(HERE / "benchmark_transient.py")] + sys.argv[1:]
    sys.path.insert(0, str(HERE))
    runpy.run_path(str(HERE / "benchmark_transient.py"), run_name="__main__")
