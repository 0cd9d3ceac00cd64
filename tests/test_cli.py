"""The user's entry point, run as a user would: under mpirun, on 1 and 2 ranks.

These tests start their own MPI jobs, so they are skipped inside an MPI-launched pytest.
"""
import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest
from coarse import COARSE_ARGS as COARSE_MESH
from mpi4py import MPI

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "runs" / "run_full_width.py"
COARSE = ["--set", "operation.tape_speed=0", *COARSE_MESH]

pytestmark = [pytest.mark.serial_only,
              pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="starts its own MPI jobs")]


def run(args, ranks=2, cwd=ROOT):
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_btl_tcp_if_include="lo", OMPI_MCA_oob_tcp_if_include="lo",
               OMPI_MCA_rmaps_base_oversubscribe="1",
               PRTE_MCA_rmaps_default_mapping_policy=":oversubscribe")
    cmd = ["mpirun", "-n", str(ranks), sys.executable, str(SCRIPT), *args]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def two_rank_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("two")
    proc = run([*COARSE, "--out", str(out)], ranks=2)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, proc


def test_writes_summary_with_every_key(two_rank_run):
    out, proc = two_rank_run
    summary = json.loads((out / "summary.json").read_text())
    for key in ("converged", "scene", "mesh", "solver", "belt_wrap_pressure_Pa", "traction_ratio",
                "flying_height_m", "min_land_clearance_m", "air_overpressure_over_bwp_centre",
                "contact_pressure_max_over_bwp", "force_balance_residual", "lands"):
        assert key in summary
    assert summary["converged"] is True and summary["mesh"]["ranks"] == 2
    assert set(summary["mesh"]["dofs"]) == {"w", "p"}
    for key in ("kind", "newton_iterations", "linear_iterations", "continuation_steps",
                "snes_reason", "wall_time_s"):
        assert key in summary["solver"]
    assert summary["scene"]["operation"]["tape_speed"] == 0.0
    assert summary["scene"]["numerics"]["h_land_edge"] == pytest.approx(30e-6)
    assert summary["scene"]["output"]["directory"] == str(out)  # --out, not the scene's "results"
    assert summary["force_balance_residual"] < 1e-6
    land = summary["lands"][len(summary["lands"]) // 2]
    assert {"index", "y_min_m", "y_max_m", "contact_line_load_N_per_m", "air_line_load_N_per_m",
            "contact_force_N", "air_force_N"} <= set(land)
    assert "traction ratio" in proc.stdout
    contact = summary["force_balance_N"]["contact"] / summary["force_balance_N"]["belt_wrap"]
    assert f"belt-wrap load carried by: air 0.0 %, contact {100 * contact:.1f} %" in proc.stdout
    assert "remainder" not in proc.stdout  # no air at rest


@pytest.mark.parametrize("air, contact, remainder", [
    (0.2915, 0.033, "about 8.83 times the air load's"),  # (250, 250) um: 88 % air, 10 % contact
    (0.139, 0.119, None),                                # (300, 500) um: 1.16
    (0.3, 0.0, None),                                    # lifted off: no traction to err in
])
def test_report_says_who_carries_the_load_and_when_traction_is_a_remainder(air, contact, remainder):
    sys.path.insert(0, str(SCRIPT.parent))
    from run_full_width import load_line
    balance = {"belt_wrap": 0.33, "air": air, "contact": contact, "hoop": 0.005,
               "supports": 0.33 - air - contact - 0.005}
    line = load_line(balance)
    assert line.startswith(f"belt-wrap load carried by: air {100 * air / 0.33:.1f} %, "
                           f"contact {100 * contact / 0.33:.1f} %, hoop stiffness 1.5 %")
    assert (remainder in line) if remainder else "remainder" not in line


def test_progress_lines_once_from_rank_0(two_rank_run):
    """The mesh, then each Newton solve with its reason, iterations and time, printed once on
    2 ranks (rank 0), before the final report."""
    _, proc = two_rank_run
    lines = proc.stdout.splitlines()
    mesh = [line for line in lines if line.startswith("mesh: ")]
    dry = [line for line in lines if line.startswith("dry contact at rest: CONVERGED")]
    assert len(mesh) == 1 and "unknowns (w) on 2 rank(s)" in mesh[0]
    assert len(dry) == 1 and re.search(r"after \d+ Newton iterations, [\d.]+ s$", dry[0])
    assert lines.index(dry[0]) < next(i for i, line in enumerate(lines) if line.startswith("converged:"))


def test_fields_open_with_h5py_and_xdmf(two_rank_run):
    out, _ = two_rank_run
    tree = ET.parse(out / "fields.xdmf")
    names = {a.get("Name") for a in tree.iter("Attribute")}
    assert {"w", "h", "pc", "pc_over_bwp"} <= names
    with h5py.File(out / "fields.h5", "r") as h5:
        for item in tree.iter("DataItem"):
            if item.get("Format") == "HDF":
                filename, path = item.text.strip().split(":")
                assert filename == "fields.h5"
                dims = tuple(int(d) for d in item.get("Dimensions").split())
                assert h5[path].shape == dims
        n_nodes = h5["Mesh/mesh/geometry"].shape[0]
        values = [h5[item.text.strip().split(":")[1]][...] for item in tree.iter("DataItem")
                  if item.text and "/Function/pc/" in item.text]
        assert values and values[0].shape[0] == n_nodes
        assert values[0].min() >= -1e-9 * values[0].max()  # round-off of the Q2 -> Q1 transfer
    assert not list(out.glob("*.tmp*"))
    for name in ("lateral_wrap_centre.csv", "longitudinal_centre_land.csv"):
        header = (out / name).read_text().splitlines()[0].split(",")
        assert header[:6] == ["x_m", "y_m", "w", "h", "pc", "pc_over_bwp"]
        table = np.loadtxt(out / name, delimiter=",", skiprows=1)
        assert table.shape[1] == len(header) and np.isfinite(table).all() and table.shape[0] > 10


def test_one_and_two_ranks_agree(two_rank_run, tmp_path):
    out2, _ = two_rank_run
    proc = run([*COARSE, "--out", str(tmp_path)], ranks=1)
    assert proc.returncode == 0, proc.stderr[-3000:]
    one = json.loads((tmp_path / "summary.json").read_text())
    two = json.loads((out2 / "summary.json").read_text())
    for key in ("traction_ratio", "flying_height_m", "min_land_clearance_m",
                "contact_pressure_max_over_bwp"):
        assert one[key] == pytest.approx(two[key], rel=1e-6, abs=1e-15), key
    for a, b in zip(one["lands"], two["lands"]):
        assert a["contact_line_load_N_per_m"] == pytest.approx(b["contact_line_load_N_per_m"], rel=1e-6)
    assert one["mesh"]["dofs"] == two["mesh"]["dofs"]


@pytest.mark.parametrize("args, words", [
    (["--set", "analysis.kind=quasi-static"], ["analysis.kind", "steady"]),
    (["--set", "analysis.kind=transient", "--set", "transient.dt_initial=1 s"], ["transient.dt_initial"]),
    (["--set", "analysis.kind=transient", "--set", "transient.dt_min=1 ms"],
     ["transient.dt_min = 0.001 s must be <= transient.dt_max"]),
    (["--set", "air.slip=maybe"], ["air.slip", "pressure-dependent"]),
    (["--set", "tape.thicknes=7 um"], ["tape.thicknes", "unknown key"]),
    (["--set", "roller.land_width=3 GPa"], ["roller.land_width", "unit"]),
    (["--set", "operation.tape_speed=0", "--set", "roller.wrap_start=6 mm"], ["roller.wrap_start"]),
    (["missing_scene.toml"], ["missing_scene.toml"]),
])
def test_bad_input_exits_nonzero_with_named_parameter(args, words, tmp_path):
    proc = run([*args, "--out", str(tmp_path)], ranks=1)
    assert proc.returncode == 2
    for word in words:
        assert word in proc.stderr
    assert not (tmp_path / "summary.json").exists()


@pytest.mark.parametrize("args, words", [
    (["--set", "numerics.h_land_edge=200 um"],
     ["numerics.h_land_edge = 0.0002 m must be <= roller.land_width/2"]),
    (["--set", "analysis.kind=transient", "--set", "transient.initial_state=Dry"],
     ["transient.initial_state = 'Dry': not 'rest', 'dry' nor a checkpoint file"]),
])
def test_input_the_geometry_or_the_start_refuses_is_refused_before_the_old_results_go(args, words,
                                                                                      tmp_path):
    """Like every bad input, before anything is removed or solved: the geometry's bounds (they
    were checked as the mesh was built, after the earlier run's results were removed, with
    geometry/'s names) and a start state that is no checkpoint (refused after the meshing)."""
    (tmp_path / "summary.json").write_text('{"converged": true}')  # an earlier run's
    proc = run([*args, "--out", str(tmp_path)], ranks=1)
    assert proc.returncode == 2
    for word in words:
        assert word in proc.stderr
    assert (tmp_path / "summary.json").exists()


@pytest.mark.parametrize("option, words", [
    (["-steady_ksp_type", "gmress"], ["-steady_ksp_type gmress", "PETSc refused"]),
    (["-dry_snes_max_it", "ten"], ["-dry_snes_max_it ten", "PETSc refused"]),
    # read only at the first factorisation: it was a PETSc error and an MPI abort there
    (["-dry_reduced_mat_mumps_icntl_4", "x"], ["-dry_reduced_mat_mumps_icntl_4 x: not an integer"]),
    # PETSc ignored these without a word
    (["-snes_monitor"], ["-snes_monitor has no prefix", "-dry_ for the dry contact at rest"]),
    (["-dyr_snes_monitor"], ["under -dyr_;", "(-dry_snes_monitor?)"]),
])
def test_bad_petsc_option_exits_2_naming_it(option, words, tmp_path):
    """A PETSc option PETSc refuses, or one that reaches no solver, is bad input: exit 2 before
    any solve, the option named, no results (a refused one was a PETSc error and an MPI abort,
    status 4, from inside the solve)."""
    proc = run([*COARSE, "--out", str(tmp_path), *option], ranks=2)
    assert proc.returncode == 2, proc.stderr[-3000:]
    for word in words:
        assert word in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "summary.json").exists()


@pytest.mark.parametrize("where", ["a file", "under a file"])
def test_output_directory_that_cannot_be_written_exits_2_before_solving(where, tmp_path):
    """--out naming a file, or a directory under one: exit 2 on every rank with the directory
    and the reason, before any solve (it was a traceback and an MPI abort, status 4)."""
    (tmp_path / "a_file").write_text("")
    out = tmp_path / "a_file" if where == "a file" else tmp_path / "a_file" / "results"
    proc = run([*COARSE, "--out", str(out)], ranks=2)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert f"--out = '{out}': cannot write there" in proc.stderr
    assert "Traceback" not in proc.stderr and "converged" not in proc.stdout


def test_failed_solve_writes_no_results(tmp_path):
    (tmp_path / "summary.json").write_text('{"converged": true}')  # a stale result
    # a scene at rest is the dry contact alone, whose solver has the prefix dry_
    proc = run([*COARSE, "--out", str(tmp_path), "-dry_snes_max_it", "1"], ranks=2)
    assert proc.returncode == 3
    assert "DIVERGED" in proc.stderr and "dry_snes_monitor" in proc.stderr
    assert "numerics.penalty" not in proc.stderr  # the default penalty: no word of it
    assert not (tmp_path / "summary.json").exists()
    assert not (tmp_path / "fields.xdmf").exists()


def test_a_failed_solve_with_a_small_interior_penalty_says_so(tmp_path):
    """Below the default penalty the C0-IP plate can lose its stability (the dry contact at
    rest diverged at 1 on this mesh, after 50 Newton iterations): the message names it."""
    proc = run([*COARSE, "--set", "numerics.penalty=1", "--out", str(tmp_path),
                "-dry_snes_max_it", "1"], ranks=1)
    assert proc.returncode == 3
    assert "numerics.penalty = 1 is below its default 8" in proc.stderr, proc.stderr[-2000:]


def test_petsc_options_read_at_initialisation_work_from_the_command_line(tmp_path):
    """-log_view :FILE (an option PETSc reads only when it starts) writes its log on 2 ranks,
    beside an ordinary prefixed option; put into the options database after PETSc had started,
    it left an empty file. A misspelt option under a solver's prefix is named at the end, and
    so are those of solvers the run did not make (a scene at rest makes the dry_ one alone)."""
    log = tmp_path / "log.txt"
    proc = run([*COARSE, "--out", str(tmp_path / "out"), "--set", "output.fields=false",
                "--quiet", "-log_view", f":{log}", "-dry_snes_monitor", "-dry_snes_linesearch_monitr",
                "-steady_snes_monitor", "-rigid_ksp_view"], ranks=2)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "SNES Function norm" in proc.stdout
    assert "dry contact at rest:" not in proc.stdout  # --quiet: no progress lines
    # what PETSc ignores is named after the run, once each; nothing else is
    warning = [line for line in proc.stderr.splitlines() if line.startswith("warning: no solver read")]
    assert warning == [
        "warning: no solver read -steady_snes_monitor: this run made no solver under -steady_ "
        "(the steady solve)",
        "warning: no solver read -rigid_ksp_view: this run made no solver under -rigid_ "
        "(the rigid model's VI)",
        "warning: no solver read -dry_snes_linesearch_monitr (misspelt? -help lists the options "
        "each solver reads)"]
    text = log.read_text()
    assert "SNESSolve" in text
    assert re.search(r"with 2 (MPI )?process", text)  # PETSc 3.18: processors, 3.22: MPI processes


@pytest.mark.slow
def test_one_and_two_ranks_agree_with_air(tmp_path):
    """The coupled (w, p) solve at 6 m/s gives the same figures on 1 and 2 ranks."""
    figures = []
    for ranks in (1, 2):
        out = tmp_path / str(ranks)
        proc = run([*COARSE_MESH, "--set", "output.fields=false", "--out", str(out)], ranks=ranks)
        assert proc.returncode == 0, proc.stderr[-3000:]
        figures.append(json.loads((out / "summary.json").read_text()))
    one, two = figures
    assert one["scene"]["operation"]["tape_speed"] == 6.0 and one["mesh"]["dofs"]["p"] > 0
    for key in ("traction_ratio", "flying_height_m", "air_overpressure_over_bwp_centre"):
        assert one[key] == pytest.approx(two[key], rel=1e-6), key


@pytest.mark.parametrize("text, values", [("300", [300.0]), ("1, 2.5,1e1", [1.0, 2.5, 10.0])])
def test_grid_lists_read_comma_separated_positive_numbers(text, values):
    sys.path.insert(0, str(SCRIPT.parent))
    from run_full_width import comma_numbers
    assert comma_numbers(text) == values


@pytest.mark.parametrize("text, words", [
    ("1,,2", "comma-separated"), ("1,", "comma-separated"), ("", "comma-separated"),
    ("abc", "comma-separated"), ("1,nan", "positive"), ("inf", "positive"), ("0,1", "positive"),
    ("-1", "positive")])
def test_grid_lists_refuse_empty_entries_and_non_finite_numbers(text, words):
    """A slip in a sweep's grid (an empty entry, nan) is refused, not read as a shorter grid or
    left to the scene's check under another name."""
    import argparse
    sys.path.insert(0, str(SCRIPT.parent))
    from run_full_width import comma_numbers
    with pytest.raises(argparse.ArgumentTypeError, match=words):
        comma_numbers(text)
