"""Run a script of runs/ under mpirun as a user would (the tests that start their own MPI jobs)."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def mpirun(script: Path, args: list[str], ranks: int, timeout: float = 600, cwd: Path = ROOT):
    """``mpirun -n ranks python script args`` with the root/loopback/oversubscribe settings of the
    Makefile and this checkout first on PYTHONPATH; the CompletedProcess (text output)."""
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_btl_tcp_if_include="lo", OMPI_MCA_oob_tcp_if_include="lo",
               OMPI_MCA_rmaps_base_oversubscribe="1", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               PRTE_MCA_rmaps_default_mapping_policy=":oversubscribe",
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    cmd = ["mpirun", "-n", str(ranks), sys.executable, str(script), *args]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
