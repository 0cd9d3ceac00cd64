"""solver.outdir: the output directory is made and tried for writing on rank 0, and a failure
is the same OutputDirError on every rank (serially and under mpirun -n 2)."""
from pathlib import Path

import pytest
from mpi4py import MPI

from solver.outdir import OutputDirError, make_writable


def _shared_tmp(tmp_path: Path) -> Path:
    """rank 0's tmp_path on every rank (pytest gives each rank its own)."""
    return Path(MPI.COMM_WORLD.bcast(str(tmp_path), root=0))


def test_makes_a_nested_directory_and_leaves_it_empty(tmp_path):
    root = _shared_tmp(tmp_path)
    out = root / "a" / "b"
    make_writable(out, MPI.COMM_WORLD)
    assert out.is_dir() and not list(out.iterdir())


@pytest.mark.parametrize("where, reason", [("a_file", "a file of that name is in the way"),
                                           ("a_file/below", "a file is in the way on its path")])
def test_a_file_in_the_way_is_refused_on_every_rank(tmp_path, where, reason):
    root = _shared_tmp(tmp_path)
    if MPI.COMM_WORLD.rank == 0:
        (root / "a_file").write_text("")
    MPI.COMM_WORLD.barrier()
    with pytest.raises(OutputDirError) as err:
        make_writable(root / where, MPI.COMM_WORLD, what="--out")
    assert f"--out = '{root / where}': cannot write there ({reason})" == str(err.value)
    assert isinstance(err.value, ValueError)  # the scripts' bad-input exit (status 2)


def test_serially_without_a_communicator(tmp_path):
    with pytest.raises(OutputDirError, match="DIR = .*cannot write there"):
        (tmp_path / "f").write_text("")
        make_writable(tmp_path / "f", what="DIR")
    make_writable(tmp_path / "g")
    assert (tmp_path / "g").is_dir()
