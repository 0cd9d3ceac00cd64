"""Post-processing from the saved output (solver/fields_h5.py, runs/postprocess.py), no re-solve.

Two small outputs are made first, as a user would (run_full_width.py in a subprocess, serial,
coarse mesh, a 2.4 mm wide tape with three lands): one at 2 m/s (with air) and one dry. The
fields read back from HDF5 are checked against the CSV cross-sections and summary.json the
solver wrote; the CLI must write its figures, skip p of the dry run, and refuse bad input.
These tests start their own solver processes, so they are skipped inside an MPI-launched pytest.
"""
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest
from coarse import COARSE_ARGS
from mpi4py import MPI

from solver.fields_h5 import FieldsError, read_fields

ROOT = Path(__file__).resolve().parents[1]
SOLVER = ROOT / "runs" / "run_full_width.py"
CLI = ROOT / "runs" / "postprocess.py"
SMALL = [*COARSE_ARGS, "--set", "tape.width=2.4 mm"]
CSV_NAMES = ("lateral_wrap_centre.csv", "longitudinal_centre_land.csv")

pytestmark = [pytest.mark.serial_only,
              pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="starts its own solver processes")]


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
                OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
                OMPI_MCA_btl_tcp_if_include="lo", OMPI_MCA_oob_tcp_if_include="lo",
                OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")


@pytest.fixture(scope="module")
def outputs(tmp_path_factory) -> dict[str, Path]:
    """{"air": dir, "dry": dir}: the two solver runs, started side by side (serial each)."""
    dirs = {"air": tmp_path_factory.mktemp("air"), "dry": tmp_path_factory.mktemp("dry")}
    speeds = {"air": "2 m/s", "dry": "0"}
    procs = {}
    for key, out in dirs.items():
        log = (out.parent / f"{key}.log").open("w")  # files, not pipes: nothing can block
        procs[key] = (subprocess.Popen([sys.executable, str(SOLVER), *SMALL, "--set",
                                        f"operation.tape_speed={speeds[key]}", "--out", str(out)],
                                       cwd=ROOT, env=_env(), stdout=log, stderr=subprocess.STDOUT), log)
    for key, (proc, log) in procs.items():
        proc.wait(timeout=600)
        log.close()
        assert proc.returncode == 0, f"{key} run failed:\n{Path(log.name).read_text()[-3000:]}"
    return dirs


@pytest.fixture(scope="module")
def cli():
    """runs/postprocess.py as a module (it is a script, not part of a package)."""
    spec = importlib.util.spec_from_file_location("postprocess", CLI)
    module = importlib.util.module_from_spec(spec)
    sys.modules["postprocess"] = module  # dataclasses look their module up while defined
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop("postprocess", None)


def _csv(path: Path) -> tuple[list[str], np.ndarray]:
    header = path.read_text().splitlines()[0].split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1)


@pytest.mark.parametrize("kind", ["air", "dry"])
@pytest.mark.parametrize("csv_name", CSV_NAMES)
def test_hdf5_cuts_agree_with_solver_csv(outputs, kind, csv_name):
    """The solver evaluates its degree-1 Functions at the CSV points; the bilinear sampling of
    the HDF5 nodal values must give the same numbers (to the CSV's 10 digits)."""
    header, table = _csv(outputs[kind] / csv_name)
    names = header[2:]
    assert ("p_over_bwp" in names) == (kind == "air")
    fields = read_fields(outputs[kind])
    sampled = fields.sample(names, table[:, :2])
    for k, name in enumerate(names, start=2):
        scale = np.abs(table[:, k]).max()
        np.testing.assert_allclose(sampled[name], table[:, k], rtol=0,
                                   atol=1e-7 * scale + 1e-300, err_msg=f"{csv_name}: {name}")


def test_cli_cuts_are_the_solver_cuts(outputs, cli):
    """Default cut positions are the CSV's (wrap centre; the flying-height point's y), and the
    plotted curves, linear between the node coordinates they include, pass through the CSV."""
    out = outputs["air"]
    summary = json.loads((out / "summary.json").read_text())
    fields = read_fields(out)
    cuts = cli.cut_positions(fields, summary, None, None)
    for csv_name, axis, at in ((CSV_NAMES[0], 1, cuts.x_lateral), (CSV_NAMES[1], 0, cuts.y_longitudinal)):
        header, table = _csv(out / csv_name)
        assert table[:, 1 - axis] == pytest.approx(np.full(table.shape[0], at), abs=1e-12)
        s, values = cli.cut_samples(fields, axis, at, ["h", "p_over_bwp"])
        for name in ("h", "p_over_bwp"):
            column = table[:, header.index(name)]
            curve = np.interp(table[:, axis], s, values[name])
            np.testing.assert_allclose(curve, column, rtol=0, atol=1e-7 * np.abs(column).max())


@pytest.mark.parametrize("kind", ["air", "dry"])
def test_field_extrema_match_summary(outputs, kind):
    """summary.json takes its extrema over the Q2 nodes, the HDF5 file holds the Q1 vertices
    (a subset): the stored extremum may fall short of the summary's, never exceed it."""
    out = outputs[kind]
    s = json.loads((out / "summary.json").read_text())
    f = read_fields(out)
    x, y = f.points.T
    bwp = s["belt_wrap_pressure_Pa"]
    np.testing.assert_allclose(f.values["pc_over_bwp"] * bwp, f.values["pc"], rtol=1e-12, atol=1e-9)
    pc_max = f.values["pc_over_bwp"].max()
    assert 0.95 * s["contact_pressure_max_over_bwp"] <= pc_max <= s["contact_pressure_max_over_bwp"] * (1 + 1e-9)
    roller = s["scene"]["roller"]
    tol = 1e-12
    in_wrap = (x >= roller["wrap_start"] - tol) & (x <= roller["wrap_end"] + tol)
    on_land = np.zeros(x.size, bool)
    for land in s["lands"]:
        on_land |= (y >= land["y_min_m"] - tol) & (y <= land["y_max_m"] + tol)
    h_min = f.values["h"][in_wrap & on_land].min()
    assert s["min_land_clearance_m"] - 1e-15 <= h_min <= s["min_land_clearance_m"] + 0.02 * abs(s["min_land_clearance_m"]) + 1e-9
    # The flying height is the Q2 clearance at a land centre, mid-cell on this mesh: the Q1
    # interpolant there agrees only to the interpolation error of this coarse mesh.
    h_f = f.sample(["h"], np.array([s["flying_height_point_m"]]))["h"][0]
    assert h_f == pytest.approx(s["flying_height_m"], rel=0.15)
    if kind == "air":
        np.testing.assert_allclose(f.values["p_over_bwp"] * bwp, f.values["p_minus_pa"], rtol=1e-12, atol=1e-6)
        column = np.abs(x - 0.5 * (roller["wrap_start"] + roller["wrap_end"])) < tol
        assert column.sum() > 10
        p_centre = f.values["p_over_bwp"][column].max()
        centre = s["air_overpressure_over_bwp_centre"]
        assert centre - 0.05 * abs(centre) - 1e-9 <= p_centre <= centre + 1e-9
    else:
        assert "p_over_bwp" not in f.values and s["air_overpressure_over_bwp_centre"] == 0.0


def test_datasets_come_from_the_xdmf(outputs):
    out = outputs["air"]
    f = read_fields(out)
    refs = {item.text.strip().split(":")[1] for item in ET.parse(out / "fields.xdmf").iter("DataItem")}
    assert set(f.datasets.values()) <= refs
    assert {"geometry", "topology", "w", "h", "pc", "pc_over_bwp", "p_minus_pa", "p_over_bwp"} == set(f.datasets)
    with h5py.File(out / "fields.h5", "r") as h5:
        assert f.points.shape == (h5[f.datasets["geometry"]].shape[0], 2)
        assert f.quads.shape == h5[f.datasets["topology"]].shape


def test_cli_writes_every_figure(outputs, cli, tmp_path, capsys):
    assert cli.main([str(outputs["air"]), "--out", str(tmp_path / "figs")]) == 0
    stems = ["lateral", "longitudinal", "map_h", "map_p", "map_pc"]
    for stem in stems:
        for fmt in ("png", "pdf"):
            path = tmp_path / "figs" / f"{stem}.{fmt}"
            assert path.is_file() and path.stat().st_size > 1000, path
    assert capsys.readouterr().out.count("wrote ") == 2 * len(stems)


def test_cli_at_given_cuts_into_the_output_directory(outputs, cli, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(outputs["air"], out)
    assert cli.main([str(out), "--fields", "h", "--x", "3 mm", "--y", "0.0011", "--formats", "png"]) == 0
    assert sorted(p.name for p in out.glob("*.png")) == ["lateral.png", "longitudinal.png", "map_h.png"]


def test_dry_run_skips_p_without_dolfinx_or_mpi(outputs, tmp_path):
    """Plain python, no mpirun: the CLI must not import dolfinx, mpi4py or petsc4py."""
    code = (f"import runpy, sys; sys.argv = ['postprocess.py', {str(outputs['dry'])!r}, '--out', "
            f"{str(tmp_path)!r}, '--formats', 'png']\n"
            f"try:\n    runpy.run_path({str(CLI)!r}, run_name='__main__')\n"
            "except SystemExit as e:\n    code = e.code\n"
            "bad = [m for m in ('dolfinx', 'mpi4py', 'petsc4py') if m in sys.modules]\n"
            "sys.exit(f'imported {bad}' if bad else code)")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "skipping p" in proc.stdout and "no air" in proc.stdout
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["lateral.png", "longitudinal.png",
                                                             "map_h.png", "map_pc.png"]


def _drop_field(xdmf: Path, name: str) -> None:
    """Remove the temporal grid of one field from an XDMF file."""
    text = xdmf.read_text()
    start = text.index(f'<Grid Name="{name}" GridType="Collection"')
    end = text.index("</Grid>\n    </Grid>", start) + len("</Grid>\n    </Grid>")
    xdmf.write_text(text[:start] + text[end:])


@pytest.mark.parametrize("case, words", [
    ("no_directory", ["no such output directory"]),
    ("no_summary", ["summary.json", "not found"]),
    ("no_xdmf", ["fields.xdmf", "not found", "output.fields"]),
    ("field_not_in_xdmf", ["no field 'pc_over_bwp'", "--fields pc"]),
    ("pressure_missing_at_speed", ["no field 'p_over_bwp'", "--fields p"]),
    ("dataset_not_in_h5", ["no dataset /Function/h/0"]),
    ("unknown_field", ["--fields", "unknown q"]),
    ("cut_outside", ["--y", "outside the tape"]),
    ("only_p_of_dry_run", ["skipping p", "nothing to plot"]),
    ("bad_format", ["--formats", "unsupported xyz"]),
    ("file_in_the_way", ["--out = ", "cannot write there"]),
])
def test_bad_input_exits_nonzero_with_a_clear_message(outputs, cli, tmp_path, capsys, case, words):
    out = tmp_path / "out"
    shutil.copytree(outputs["air" if case == "pressure_missing_at_speed" else "dry"], out)
    args = [str(out), "--formats", "png"]
    if case == "no_directory":
        args[0] = str(tmp_path / "nowhere")
    elif case == "no_summary":
        (out / "summary.json").unlink()
    elif case == "no_xdmf":
        (out / "fields.xdmf").unlink()
    elif case == "field_not_in_xdmf":
        _drop_field(out / "fields.xdmf", "pc_over_bwp")
    elif case == "pressure_missing_at_speed":
        _drop_field(out / "fields.xdmf", "p_over_bwp")
    elif case == "dataset_not_in_h5":
        with h5py.File(out / "fields.h5", "a") as h5:
            del h5["/Function/h/0"]
    args += {"unknown_field": ["--fields", "h,q"], "cut_outside": ["--y", "1 m"],
             "only_p_of_dry_run": ["--fields", "p"], "bad_format": ["--formats", "png,xyz"],
             "file_in_the_way": ["--out", str(out / "summary.json")]}.get(case, [])
    try:
        code = cli.main(args)
    except SystemExit as exit_:  # argparse
        code = exit_.code
    assert code == 2
    captured = capsys.readouterr()
    for word in words:
        assert word in captured.out + captured.err, (word, captured.err)
    assert not list(out.glob("*.png"))


def test_reader_refuses_a_missing_field(outputs):
    with pytest.raises(FieldsError, match="no field p_over_bwp"):
        read_fields(outputs["dry"], ["h", "p_over_bwp"])
    with pytest.raises(FieldsError, match="no field"):
        read_fields(outputs["dry"], ["h"]).sample(["w"], np.zeros((1, 2)))
