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


@pytest.mark.parametrize("restart", [False, True])
def test_an_earlier_runs_results_are_removed_and_nothing_else(tmp_path, restart):
    """solver.output.remove_stale: fields, CSVs, summary, a transient's series, history and
    checkpoint (kept for a restart from it) and postprocess.py's figures of them; a user's
    files stay (history.csv, checkpoint.npz and the figures used to survive a new run)."""
    from solver.output import remove_stale
    root = _shared_tmp(tmp_path)
    ours = ["summary.json", "fields.xdmf", "fields.h5", "lateral_wrap_centre.csv",
            "longitudinal_centre_land.csv", "series.xdmf", "series.h5", "series.tmp.h5",
            "lateral.png", "longitudinal.pdf", "map_p.png", "map_pc.svg"]
    restart_files, users = ["history.csv", "checkpoint.npz"], ["notes.txt", "map_p.txt", "lateral.csv"]
    if MPI.COMM_WORLD.rank == 0:
        for name in ours + restart_files + users:
            (root / name).write_text("")
    MPI.COMM_WORLD.barrier()
    remove_stale(root, MPI.COMM_WORLD, restart=restart)
    left = sorted(p.name for p in root.iterdir())
    assert left == sorted(users + (restart_files if restart else []))


@pytest.mark.parametrize("kind, start, expected", [
    ("transient", "{out}/checkpoint.npz", True), ("transient", "{out}/../out/checkpoint.npz", True),
    ("transient", "elsewhere/checkpoint.npz", False), ("transient", "rest", False),
    ("steady", "{out}/checkpoint.npz", False)])
def test_a_restart_from_the_directorys_own_checkpoint_keeps_it(tmp_path, kind, start, expected):
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "runs"))
    from run_full_width import restarts_in
    from solver.scene import load_scene
    out = tmp_path / "out"
    scene = load_scene(None, [f"analysis.kind={kind}",
                              f"transient.initial_state={start.format(out=out)!r}"])
    assert restarts_in(scene, out) is expected
