"""The flying-height sweep on the experimental roller (runs/flying_height.py) run as a user would.

The single-land cell, coarse along x (150 um wrap lines, 1 mm outside the wrap; inside it the
scene file's 400 um: with 1 mm there the 0.3 N cases crept and stalled, or went below vacuum at
the exit, since the smooth SUPG tau of 2026-12-22), keeps each case to seconds. These
tests start their own MPI jobs, so they are skipped inside an MPI-launched pytest (the unit test
of the findings check runs everywhere).
"""
import json
import shutil
import sys
from pathlib import Path

import pytest
from launch import mpirun
from mpi4py import MPI

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "runs" / "flying_height.py"
SMALL = ["--set", "numerics.h_land_edge=15 um", "--set", "numerics.h_wrap_line=150 um",
         "--set", "numerics.h_wrap=400 um", "--set", "numerics.h_free=1 mm"]
QUICK = ["--quick", *SMALL]  # T in {0.3, 0.9} N, V in {2, 4} m/s on (2LL, 2LG) = (137, 245) um
FIGURES = ("traction_ratio", "flying_height_m", "min_land_clearance_m",
           "air_overpressure_over_bwp_centre")

spawns_mpi = pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="starts its own MPI jobs")


def run(args, ranks):
    return mpirun(SCRIPT, args, ranks)


def by_case(out: Path) -> dict:
    rows = json.loads((out / "flying_height.json").read_text())["rows"]
    return {(r["tension_N"], r["tape_speed_m_s"]): r for r in rows}


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    proc = run([*QUICK, "--out", str(out)], ranks=1)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    return out, proc


@spawns_mpi
@pytest.mark.serial_only
def test_quick_grid_writes_the_table_and_the_plot(serial):
    out, proc = serial
    table = by_case(out)
    assert set(table) == {(0.3, 2.0), (0.3, 4.0), (0.9, 2.0), (0.9, 4.0)}
    for (tension, speed), r in table.items():
        assert r["converged"] and r["message"] == "", r["message"]
        assert (r["land_width_m"], r["groove_width_m"]) == (137e-6, 245e-6)
        assert r["warm_start"] == (speed == 4.0)  # 4 m/s starts from 2 m/s
        assert 0 < r["flying_height_m"] < 1e-5 and r["newton_iterations"] > 0
    header = (out / "flying_height.csv").read_text().splitlines()[0].split(",")
    assert {"tension_N", "tape_speed_m_s", "flying_height_m", "converged"} <= set(header)
    assert (out / "flying_height.png").stat().st_size > 0 and (out / "flying_height.pdf").exists()
    assert "progress: 4/4 cases done" in proc.stdout and not list(out.glob("*.tmp*"))
    assert "flying height [nm] at the wrap centre" in proc.stdout
    assert "findings check" in proc.stdout


@spawns_mpi
@pytest.mark.serial_only
def test_flying_height_grows_with_speed(serial):
    """Sec. 5.4.1: the clearance grows with speed (air entrainment), at both tensions."""
    table = by_case(serial[0])
    for tension in (0.3, 0.9):
        slow, fast = table[tension, 2.0]["flying_height_m"], table[tension, 4.0]["flying_height_m"]
        assert fast > 1.05 * slow, (tension, slow, fast)
    assert "flying height grows with speed: yes" in serial[1].stdout


@spawns_mpi
@pytest.mark.serial_only
def test_two_ranks_match_serial(serial, tmp_path):
    """mpirun -n 2: one tension per sub-communicator of 1 rank, the same numbers as serially."""
    proc = run([*QUICK, "--out", str(tmp_path)], ranks=2)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    one, two = by_case(serial[0]), by_case(tmp_path)
    assert one.keys() == two.keys()
    assert {r["sub_communicator"] for r in two.values()} == {0, 1}
    for key, r in one.items():
        for name in FIGURES:
            assert two[key][name] == pytest.approx(r[name], rel=1e-6, abs=1e-12), (key, name)
    assert (tmp_path / "flying_height.png").stat().st_size > 0


@spawns_mpi
@pytest.mark.serial_only
def test_resume_skips_the_finished_cases(serial, tmp_path):
    """Drop the (0.9 N, 4 m/s) row: the rerun solves it alone and keeps the three others."""
    out = tmp_path / "resume"
    shutil.copytree(serial[0], out)
    path = out / "flying_height.json"
    data = json.loads(path.read_text())
    data["rows"] = [r for r in data["rows"] if (r["tension_N"], r["tape_speed_m_s"]) != (0.9, 4.0)]
    path.write_text(json.dumps(data))
    proc = run([*QUICK, "--out", str(out)], ranks=1)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert "skipping 3 finished cases" in proc.stdout
    after = by_case(out)
    old_runs = {r["run_id"] for r in data["rows"]}
    assert {k for k, r in after.items() if r["run_id"] not in old_runs} == {(0.9, 4.0)}
    assert after[0.9, 4.0]["flying_height_m"] == pytest.approx(
        by_case(serial[0])[0.9, 4.0]["flying_height_m"], rel=1e-6)  # cold = warm
    again = run([*QUICK, "--out", str(out)], ranks=1)
    assert again.returncode == 0 and "skipping 4 finished cases" in again.stdout


@spawns_mpi
@pytest.mark.serial_only
@pytest.mark.parametrize("args, message", [
    (["--speeds", "2,-4"], "expected positive numbers"),
    (["--tensions", "0.5,x"], "expected comma-separated numbers"),
    (["--set", "operation.tension=0.5 N"], "operation.tension is swept"),
    (["--set", "roller.land_width=100 um"], "roller.land_width is swept"),
    (["--set", "analysis.domain=half"], "analysis.domain"),
    (["--speeds", "60"], "tape_speed"),
    (["--group-size", "2"], "--group-size"),
    (["no_such_scene.toml"], "does not exist"),
])
def test_bad_input_is_refused(tmp_path, args, message):
    proc = run([*QUICK, *args, "--out", str(tmp_path)], ranks=1)
    assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert message in proc.stderr
    assert not (tmp_path / "flying_height.json").exists()


def _rows(heights: dict) -> list[dict]:
    return [dict(tension_N=t, tape_speed_m_s=v, converged=h is not None, flying_height_m=h,
                 land_width_m=137e-6, groove_width_m=245e-6) for (t, v), h in heights.items()]


def test_findings_check_reports_where_and_by_how_much():
    """The check names each step that does not grow, with the change in nm and %."""
    sys.path.insert(0, str(ROOT / "runs"))
    try:
        from flying_height import check_findings
    finally:
        sys.path.remove(str(ROOT / "runs"))
    good = check_findings(_rows({(0.3, 2.0): 1e-7, (0.3, 4.0): 2e-7, (0.5, 2.0): 1.5e-7,
                                 (0.5, 4.0): 2.5e-7}))
    assert "grows with speed: yes (2 steps checked)" in good[1]
    assert "grows with tension: yes (2 steps checked)" in good[2] and len(good) == 3
    bad = "\n".join(check_findings(_rows({(0.3, 2.0): 2e-7, (0.3, 4.0): 1e-7, (0.5, 2.0): 3e-7,
                                          (0.5, 4.0): None})))
    assert "grows with speed: NO, 1 of 1 steps" in bad
    assert "NOT at T = 0.3 N: V 2 -> 4 m/s, 200.0 -> 100.0 nm (-100.0 nm, -50.0 %)" in bad
    assert "grows with tension: yes (1 steps checked)" in bad  # the failed case is left out
