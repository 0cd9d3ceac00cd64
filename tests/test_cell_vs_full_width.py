"""runs/cell_vs_full_width.py run as a user would: the single-land cell against the centre land
of a full-width tape of the same geometry, on a small problem.

(2LL, 2LG) = (50, 450) um at 2 m/s on a 5 mm wide tape (11 lands, the centre one five pitches,
2.5 mm, from each outermost land) with T scaled to 0.5 N x 5/12.7, so that the belt-wrap
pressure T/(R Ly) and T' are those of the 12.7 mm scene; coarse along x. At 2 m/s the land
carries a real air film ((p - pa)/BWP 0.47 at the wrap centre, q_a 0.11 N/m against q_c
1.8 N/m), so the air figures are compared as well as the contact ones. The script starts its own
MPI job, so this test is skipped inside an MPI-launched pytest.

Tolerance. Across the width the tape is a plate on the hoop foundation k = E c / (R^2 (1 - nu^2))
(in the wrap): a disturbance from the free edges decays like exp(-d / (sqrt(2) l)) with
l = (D / k)^(1/4) = sqrt(c R / sqrt(12)) = 0.12 mm, and the air film of each land is closed off
by the ambient grooves on both sides. At speed the edges reach further than that estimate: on
a 2.5 mm tape (5 lands, the centre one two pitches from the outermost) the centre land's
overpressure is 27-37 % below the cell's at 2 m/s (1-2 % in traction share and h), while on this
5 mm tape every figure agrees to 1e-4 (measured 2026-12-25; this test used the 2.5 mm tape at
0.5 m/s, where the air figures are near 0 and checked little). The lateral mesh of the cell is
that of one pitch of the full width, so what remains is the discretisation difference between
the cell's Nitsche symmetry lines and the continuous groove. 2 % (1 % for the flying height) is
therefore a loose bound that still catches a wrong land, a wrong normalisation (the traction
share over the pitch against the tape's traction ratio, a factor 11 here) or a lost edge term.
"""
import json
from pathlib import Path

import pytest
from launch import mpirun
from mpi4py import MPI

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "runs" / "cell_vs_full_width.py"
WIDTH = 5e-3
SPEED = "2"  # [m/s], as the script's --speeds
SMALL = ["--set", f"tape.width={WIDTH}", "--set", f"operation.tension={0.5 * WIDTH / 12.7e-3!r}",
         "--set", "numerics.h_wrap_line=150 um", "--set", "numerics.h_wrap=1 mm",
         "--set", "numerics.h_free=1 mm"]
TOLERANCE = {"traction_share": 0.02, "flying_height_m": 0.01, "overpressure_over_bwp": 0.02,
             "contact_line_load_N_per_m": 0.02, "air_line_load_N_per_m": 0.02}

pytestmark = [pytest.mark.serial_only,
              pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="starts its own MPI job")]


def run(args, ranks=2):
    return mpirun(SCRIPT, args, ranks, timeout=3600)


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    out = tmp_path_factory.mktemp("cell")
    proc = run(["--geometries", "50_450", "--speeds", SPEED, *SMALL, "--out", str(out)])
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    rows = json.loads((out / "cell_vs_full_width.json").read_text())["rows"]
    return out, proc, {r["domain"]: r for r in rows}


def test_the_script_solves_both_and_prints_the_table(record):
    out, proc, rows = record
    assert set(rows) == {"single-land", "full-width"}
    assert all(r["converged"] and r["wall_time_s"] > 0 for r in rows.values())
    cell, full = rows["single-land"], rows["full-width"]
    assert cell["lands"] == 1 and full["lands"] == 11 and full["land_index"] == 5
    assert full["land_y_m"] == pytest.approx([WIDTH / 2 - 25e-6, WIDTH / 2 + 25e-6], abs=1e-12)
    # the cell is one pitch wide: its traction share is its traction ratio
    assert cell["traction_share"] == pytest.approx(cell["traction_ratio"], rel=1e-9)
    # for the cell the line maximum of the overpressure is the land's (grooves ambient)
    assert cell["overpressure_over_bwp"] == pytest.approx(cell["overpressure_over_bwp_line_max"], rel=1e-12)
    assert "| (50, 450) | 2 |" in proc.stdout
    assert "done: 2 solves on record; of this run's cases 2 on record, 0 failed" in proc.stdout


@pytest.mark.parametrize("name", sorted(TOLERANCE))
def test_centre_land_of_the_full_width_matches_the_cell(record, name):
    cell, full = record[2]["single-land"], record[2]["full-width"]
    if name == "overpressure_over_bwp":  # the air figures are not ~0: the comparison means something
        assert cell[name] > 0.1
    if name == "air_line_load_N_per_m":
        assert cell[name] > 0.05 * cell["contact_line_load_N_per_m"]
    assert full[name] == pytest.approx(cell[name], rel=TOLERANCE[name]), \
        (name, cell[name], full[name])


def test_rerun_skips_the_solves_on_record(record):
    out, _, _ = record
    proc = run(["--geometries", "50_450", "--speeds", SPEED, *SMALL, "--out", str(out)], ranks=1)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert "2 converged solves on record" in proc.stdout and "| (50, 450) | 2 |" in proc.stdout
    assert len(json.loads((out / "cell_vs_full_width.json").read_text())["rows"]) == 2


def test_the_table_shows_only_the_rows_of_this_runs_scene(record):
    """The record holds the SMALL scene's rows; a --table-only run with another --set has none
    of its own: its table must not show the other scene's figures (it did: rows were taken by
    geometry, domain and speed alone)."""
    out, _, _ = record
    proc = run(["--geometries", "50_450", "--speeds", SPEED, *SMALL, "--set", "numerics.h_land=60 um",
                "--table-only", "--out", str(out)], ranks=1)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert "| (50, 450) | 2 |" not in proc.stdout
    assert "of this run's cases 0 on record, 0 failed" in proc.stdout


@pytest.mark.parametrize("args, message", [
    (["--geometries", "60_60"], "expected one of 50_50, 50_450, 600_50"),
    (["--speeds", "-1"], "expected positive numbers"),
    (["--speeds", "0.5,,2"], "expected comma-separated numbers"),
    (["--speeds", "nan"], "expected positive numbers"),
    (["--domains", "single-land,"], "expected one of single-land, full-width"),
    (["--set", "analysis.domain=full-width"], "is set by the script"),
    (["--set", "tape.width=-1 mm"], "tape.width"),
])
def test_bad_input_is_refused(tmp_path, args, message):
    proc = run([*args, "--out", str(tmp_path)], ranks=1)
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr[-2000:]
