"""Work done on rank 0 alone whose error every rank must raise, or the others wait in a
collective call for ever (serially and under mpirun -n 2): solver.mpi_main.on_root, the gmsh
builder of build_domain, a sweep's table, a transient restart's history."""
from pathlib import Path

import pytest
from mpi4py import MPI

from solver import mesh, sweep, transient_output
from solver.mpi_main import on_root
from solver.scene import load_scene


def _shared_tmp(tmp_path: Path) -> Path:
    """rank 0's tmp_path on every rank (pytest gives each rank its own)."""
    return Path(MPI.COMM_WORLD.bcast(str(tmp_path), root=0))


def _on_rank_0(text: str):
    if MPI.COMM_WORLD.rank == 0:
        raise ValueError(text)
    return "rank 1 never runs this"


class Unpicklable(Exception):
    def __reduce__(self):
        raise TypeError("no pickling")


def _unpicklable():
    raise Unpicklable("held a lock")


def test_the_result_is_rank_0s_on_every_rank():
    assert on_root(MPI.COMM_WORLD, lambda: f"from rank {MPI.COMM_WORLD.rank}") == "from rank 0"


def test_an_error_on_rank_0_is_raised_on_every_rank():
    with pytest.raises(ValueError, match="refused there"):
        on_root(MPI.COMM_WORLD, _on_rank_0, "refused there")


def test_an_error_that_does_not_pickle_arrives_as_its_type_and_message():
    with pytest.raises((RuntimeError, Unpicklable), match="held a lock") as err:
        on_root(MPI.COMM_WORLD, _unpicklable)
    if MPI.COMM_WORLD.rank > 0:
        assert err.type is RuntimeError and "Unpicklable: held a lock" in str(err.value)


def test_a_geometry_the_builder_refuses_on_rank_0_is_refused_on_every_rank(monkeypatch):
    """gmsh runs on rank 0 only: its builder's ValueError (e.g. graded_nodes' 1e7 cells) used to
    leave the other ranks in model_to_mesh."""
    monkeypatch.setattr(mesh, "build_full_width", lambda model, params: _on_rank_0("too many cells"))
    scene = load_scene(None, [])
    with pytest.raises(ValueError, match="too many cells"):
        mesh.build_domain(mesh.geometry_params(scene), MPI.COMM_WORLD)


def test_a_corrupt_sweep_table_is_refused_on_every_rank_naming_it(tmp_path):
    out = _shared_tmp(tmp_path)
    if MPI.COMM_WORLD.rank == 0:
        (out / f"{sweep.TABLE_NAME}.json").write_text("{")
    MPI.COMM_WORLD.barrier()
    with pytest.raises(ValueError, match=f"{sweep.TABLE_NAME}.json is not a sweep table"):
        on_root(MPI.COMM_WORLD, sweep.read_table, out)


@pytest.mark.parametrize("tail, kept", [("", 2), ("3.0e-04,1e-4,1,1", 2), ("3.0e-0", 2),
                                        ("garbage", 2)])
def test_a_restart_keeps_the_whole_history_rows_up_to_its_start(tmp_path, tail, kept):
    """A run killed while appending a row leaves it short or unreadable: the rows before it are
    kept (rank 0 reads and writes it, every rank waits for it)."""
    out = _shared_tmp(tmp_path)
    path = out / transient_output.HISTORY
    row = ",".join(["{t}"] + ["1.0e+00"] * (len(transient_output.COLUMNS) - 1))
    if MPI.COMM_WORLD.rank == 0:
        lines = [",".join(transient_output.COLUMNS)] + [row.format(t=t) for t in (1e-4, 2e-4, 4e-4)]
        path.write_text("\n".join(lines[:3] + ([tail] if tail else lines[3:])) + "\n")
    MPI.COMM_WORLD.barrier()
    on_root(MPI.COMM_WORLD, transient_output._start_history, path, 3e-4)
    rows = path.read_text().splitlines()
    assert rows[0] == ",".join(transient_output.COLUMNS) and len(rows) == 1 + kept
