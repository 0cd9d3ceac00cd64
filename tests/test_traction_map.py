"""The traction-map sweep (runs/traction_map.py) run as a user would, under mpirun.

A narrow tape (1.5 mm) on a coarse mesh keeps each case to seconds. These tests start their own
MPI jobs, so they are skipped inside an MPI-launched pytest. Beside them, in-process: the
problem's retarget from case to case, the Rice & Gans validity flag and the findings check.
"""
import dataclasses
import json
import shutil
from pathlib import Path

import pytest
from coarse import COARSE_ARGS
from launch import mpirun
from mpi4py import MPI

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "runs" / "traction_map.py"
SMALL = [*COARSE_ARGS, "--set", "tape.width=1.5 mm", "--set", "analysis.domain=full-width"]
QUICK = ["--quick", *SMALL]  # (2LL, 2LG) in {(300, 600), (600, 600)} um, V in {1, 2} m/s, T 0.5 N
FIGURES = ("traction_ratio", "flying_height_m", "min_land_clearance_m",
           "air_overpressure_over_bwp_centre")
RG_COLUMNS = ("rice_gans_traction", "rice_gans_B", "rice_gans_valid")
# The Rice & Gans inputs of a case of this tape, written out: runs/ch5_traction_map.toml with
# SMALL (width 1.5 mm), wrap Lx/4..3Lx/4 over R, and the sweep's default --rg-* values.
RG_TAPE = dict(groove_depth=50e-6, tension=0.5, width=1.5e-3, radius=7.615e-3,
               wrap_angle=(5.4225e-3 - 1.8075e-3) / 7.615e-3, friction=0.3,
               asperity_height=0.5e-6, thickness=6.4e-6, density=3000.0, E=9e9, nu=0.3,
               viscosity=1.81e-5)

pytestmark = [pytest.mark.serial_only,
              pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="starts its own MPI jobs")]


def run(args, ranks):
    return mpirun(SCRIPT, args, ranks)


def rows(out: Path) -> list[dict]:
    return json.loads((out / "traction_map.json").read_text())["rows"]


def by_case(table: list[dict]) -> dict:
    return {(r["land_width_m"], r["groove_width_m"], r["tension_N"], r["tape_speed_m_s"]): r
            for r in table}


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    proc = run([*QUICK, "--out", str(out)], ranks=1)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    return out, proc


def test_quick_sweep_writes_the_table_and_the_map(serial):
    out, proc = serial
    table = rows(out)
    assert len(table) == 4 and all(r["converged"] for r in table)
    assert {(r["land_width_m"], r["groove_width_m"]) for r in table} == {(3e-4, 6e-4), (6e-4, 6e-4)}
    for r in table:
        assert 0 < r["traction_ratio"] < 1 and r["flying_height_m"] > 0
        assert r["warm_start"] == (r["tape_speed_m_s"] == 2.0)  # 2 m/s starts from 1 m/s
        assert r["newton_iterations"] > 0 and r["wall_time_s"] > 0 and r["message"] == ""
    header = (out / "traction_map.csv").read_text().splitlines()[0].split(",")
    assert {"tension_N", "tape_speed_m_s", "traction_ratio", "converged", "run_id",
            *RG_COLUMNS} <= set(header)
    assert (out / "traction_map.png").stat().st_size > 0 and (out / "traction_map.pdf").exists()
    assert "progress: 4/4 cases done" in proc.stdout and not list(out.glob("*.tmp*"))


def test_rice_gans_column_equals_the_closed_form(serial):
    """Each row's Rice & Gans traction and B are rice_gans(...) of its case called directly;
    these pitches (900, 1200 um) are far outside the model's range (B >= 38.4)."""
    from solver.analytic import rice_gans
    table = by_case(rows(serial[0]))
    for (land, groove, tension, speed), r in table.items():
        direct = rice_gans(land_width=land, groove_width=groove, speed=speed, **RG_TAPE)
        assert r["rice_gans_traction"] == pytest.approx(direct.traction, rel=1e-12)
        assert r["rice_gans_B"] == pytest.approx(direct.B, rel=1e-12)
        assert r["rice_gans_valid"] is False and r["rice_gans_B"] >= 38.4
    data = json.loads((serial[0] / "traction_map.json").read_text())
    assert data["rice_gans_inputs"] == {"groove_depth": 50e-6, "friction": 0.3,
                                        "asperity_height": 0.5e-6}


@pytest.mark.parametrize("land, groove, valid", [(50e-6, 50e-6, True), (50e-6, 300e-6, False),
                                                 (600e-6, 600e-6, False)])
def test_rice_gans_validity_flag(land, groove, valid):
    """with_rice_gans on a bare row (no solve): B = (T/R) p^4 / (c D) against 38.4 (Eq. 1.5.10),
    by hand for the Table 5.1 tape: (50, 50) um gives 0.40, (50, 300) um 56.1."""
    from solver.scene import load_scene
    from solver.sweep import RiceGansInputs, with_rice_gans
    scene = load_scene(ROOT / "runs" / "ch5_traction_map.toml")
    row = dict(land_width_m=land, groove_width_m=groove, tension_N=0.5, tape_speed_m_s=2.0)
    (out,) = with_rice_gans([row], scene, RiceGansInputs())
    D = 9e9 * 6.4e-6**3 / (12 * (1 - 0.3**2))
    B = 0.5 / 12.7e-3 / 7.615e-3 * (land + groove) ** 4 / (6.4e-6 * D)
    assert out["rice_gans_B"] == pytest.approx(B, rel=1e-12)
    assert out["rice_gans_valid"] is valid and (B < 38.4) is valid
    assert 0.0 <= out["rice_gans_traction"] <= 1.0 and "rice_gans_B" not in row


def test_two_sub_communicators_match_serial(serial, tmp_path):
    """2 ranks in 2 sub-communicators of 1 rank: the same numbers as the serial sweep."""
    proc = run([*QUICK, "--group-size", "1", "--out", str(tmp_path)], ranks=2)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    one, two = by_case(rows(serial[0])), by_case(rows(tmp_path))
    assert one.keys() == two.keys()
    assert {r["sub_communicator"] for r in two.values()} == {0, 1}  # both groups ran at once
    for key, r in one.items():
        for name in FIGURES:
            assert two[key][name] == pytest.approx(r[name], rel=1e-6, abs=1e-12), (key, name)


def test_resume_solves_only_the_missing_case_and_warm_equals_cold(serial, tmp_path):
    """Delete the warm-started (300, 600) um, 2 m/s row; the rerun solves it alone (from rest)
    and leaves the three others untouched. The cold result equals the warm one."""
    out = tmp_path / "resume"
    shutil.copytree(serial[0], out)
    data = json.loads((out / "traction_map.json").read_text())
    key = (3e-4, 6e-4, 0.5, 2.0)
    warm = by_case(data["rows"])[key]
    # a table of the version before the Rice & Gans columns: they are recomputed on resume
    data["rows"] = [{k: v for k, v in r.items() if k not in RG_COLUMNS}
                    for r in data["rows"] if r is not warm]
    data.pop("rice_gans_inputs")
    (out / "traction_map.json").write_text(json.dumps(data))
    proc = run([*QUICK, "--out", str(out)], ranks=1)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert "skipping 3 finished cases" in proc.stdout
    after = by_case(rows(out))
    assert len(after) == 4 and all(r["converged"] for r in after.values())
    assert all(r["rice_gans_traction"] is not None for r in after.values())
    old_runs = {r["run_id"] for r in data["rows"]}
    assert {k for k, r in after.items() if r["run_id"] not in old_runs} == {key}
    cold = after[key]
    assert warm["warm_start"] and not cold["warm_start"]
    for name in FIGURES:
        assert cold[name] == pytest.approx(warm[name], rel=1e-6, abs=1e-12), name
    again = run([*QUICK, "--out", str(out)], ranks=1)  # nothing left to do
    assert again.returncode == 0 and "skipping 4 finished cases" in again.stdout


def test_failed_cases_are_recorded_and_the_sweep_goes_on(tmp_path):
    """numerics.max_it = 6 lets the dry solve of (600, 100) um converge (4 Newton iterations on
    this mesh) and stops that of (600, 600) um (11): its two speeds fail, the others complete.
    One sub-communicator of 2 ranks (--group-size 2) solves both groups."""
    args = ["--group-size", "2", "--land-widths", "600", "--groove-widths", "100,600", "--speeds", "1,2", "--tensions",
            "0.5", *SMALL, "--set", "numerics.max_it=6", "--out", str(tmp_path)]
    proc = run(args, ranks=2)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    table = by_case(rows(tmp_path))
    assert len(table) == 4
    for (land, groove, _, speed), r in table.items():
        assert r["ranks"] == 2
        if groove == 6e-4:
            assert not r["converged"] and "did not converge" in r["message"]
            assert r["traction_ratio"] is None and not r["warm_start"]  # 2 m/s restarted from rest
        else:
            assert r["converged"] and r["traction_ratio"] > 0
    assert "2 failed" in proc.stdout
    strict = run([*args, "--strict"], ranks=2)  # resumes (nothing to solve), then exits 3
    assert strict.returncode == 3 and "skipping 4 finished cases (2 of them failed" in strict.stdout


def test_bad_grid_is_refused(tmp_path):
    proc = run([*QUICK, "--set", "roller.land_width=100 um", "--out", str(tmp_path)], ranks=1)
    assert proc.returncode == 2 and "roller.land_width is swept" in proc.stderr
    proc = run([*QUICK, "--group-size", "2", "--out", str(tmp_path)], ranks=1)
    assert proc.returncode == 2 and "--group-size 2: ranks per case, a divisor of the 1 MPI ranks (1)" in proc.stderr
    proc = run([*QUICK, "--rg-friction", "0", "--out", str(tmp_path)], ranks=1)
    assert proc.returncode == 2 and "friction = 0.0" in proc.stderr
    (tmp_path / "a_file").write_text("")  # an output directory that cannot be made
    proc = run([*QUICK, "--out", str(tmp_path / "a_file" / "map")], ranks=2)
    assert proc.returncode == 2 and "cannot write there" in proc.stderr, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    proc = run([*QUICK, "--set", "analysis.kind=transient", "--out", str(tmp_path)], ranks=1)
    assert proc.returncode == 2 and "a sweep solves steady states" in proc.stderr
    (tmp_path / "corrupt").mkdir()  # a table a killed run left half written: rank 0 reads it
    (tmp_path / "corrupt" / "traction_map.json").write_text("{")
    proc = mpirun(SCRIPT, [*QUICK, "--out", str(tmp_path / "corrupt")], 2, timeout=120)
    assert proc.returncode == 2 and "traction_map.json is not a sweep table" in proc.stderr


def test_retarget_changes_operation_constants_only():
    """TapeProblem.retarget: new speed and tension in the constants, anything else refused."""
    import dataclasses

    from solver.mesh import build_domain, geometry_params
    from solver.problem import TapeProblem
    from solver.scene import load_scene

    overrides = [a for a in SMALL if a != "--set"]
    scene = load_scene(ROOT / "runs" / "ch5_traction_map.toml", overrides)
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_SELF), scene)
    faster = load_scene(ROOT / "runs" / "ch5_traction_map.toml",
                        overrides + ["operation.tape_speed=4", "operation.tension=0.7"])
    problem.retarget(faster)
    assert problem.scene is faster
    assert problem.c["U"].value == pytest.approx(8.0)
    assert problem.c["bwp"].value == pytest.approx(faster.belt_wrap_pressure)
    assert problem.c["tension_eff"].value == pytest.approx(
        faster.tension_per_width - faster.tape.mass_per_area * 16.0)
    with pytest.raises(ValueError, match="tape"):
        problem.retarget(dataclasses.replace(faster, tape=dataclasses.replace(faster.tape, thickness=7e-6)))
    with pytest.raises(ValueError, match="air film"):
        problem.retarget(load_scene(ROOT / "runs" / "ch5_traction_map.toml",
                                    overrides + ["operation.tape_speed=0"]))


def _map_rows(values: dict) -> list[dict]:
    """Rows of a map from {(2LL um, 2LG um, T, V): traction ratio or None (failed)}."""
    return [{"land_width_m": lw * 1e-6, "groove_width_m": gw * 1e-6, "tension_N": t,
             "tape_speed_m_s": v, "converged": r is not None, "traction_ratio": r}
            for (lw, gw, t, v), r in values.items()]


def test_findings_check_of_the_map():
    """Each finding of Sec. 5.4 is checked and can come out NO (pure function, no solve)."""
    import sys
    sys.path.insert(0, str(ROOT / "runs"))
    try:
        from traction_map import check_findings
    finally:
        sys.path.remove(str(ROOT / "runs"))
    text = {(50, 50, 0.3, 1): 0.99, (50, 50, 0.3, 2): 0.9, (50, 50, 0.5, 1): 0.98, (50, 50, 0.5, 2): 0.95,
            (600, 50, 0.3, 1): 0.01, (600, 50, 0.3, 2): 0.0, (600, 50, 0.5, 1): 0.2, (600, 50, 0.5, 2): 0.0}
    lines = "\n".join(check_findings(_map_rows(text)))
    assert "traction falls with speed: yes (4 steps checked)" in lines
    assert "traction ratio grows with tension: NO in 1 of 4 steps" in lines  # (50, 50) at 1 m/s
    assert "traction force (ratio x T) grows with tension: yes (4 steps checked)" in lines
    assert "lose traction first: yes: first lost (ratio < 0.05) at 1 m/s by (600, 50) um" in lines
    assert "2LL = 50 um keeps traction at all speeds: yes (smallest ratio 0.900)" in lines
    other = {**text, (50, 50, 0.3, 2): 0.995, (50, 50, 0.5, 1): 0.02, (50, 50, 0.5, 2): 0.01,
             (600, 50, 0.3, 1): 0.3, (600, 50, 0.5, 1): None}
    lines = "\n".join(check_findings(_map_rows(other)))
    assert "traction falls with speed: NO in 1 of 3 steps" in lines  # the failed case is left out
    assert "lose traction first: NO: first lost (ratio < 0.05) at 1 m/s by (50, 50) um" in lines
    assert "2LL = 50 um keeps traction at all speeds: NO (smallest ratio 0.010)" in lines


def test_a_value_error_while_solving_aborts_instead_of_exit_2(tmp_path, monkeypatch):
    """A ValueError raised inside a group's solve (math.sqrt(-1), numpy 2's LinAlgError) or rank 0's write
    is not bad input: the scripts' exit 2 for it returned on the ranks that raised it while the
    others waited in the round's gather for ever. drive raises it as a SweepError (a
    RuntimeError), which mpi_main.run aborts every rank on; bad input keeps its ValueError."""
    from solver import sweep as sw
    cases = [sw.Case(300e-6, 600e-6, 0.5, 1.0)]
    scene = str(ROOT / "runs" / "ch5_traction_map.toml")
    sweep = sw.load_sweep(scene, [], cases, 1, 1)

    def broken(*args, **kwargs):
        raise ValueError("math domain error")
    monkeypatch.setattr(sw, "solve_group", broken)
    with pytest.raises(sw.SweepError, match="ValueError: math domain error"):
        sw.drive(sweep, cases, tmp_path, say=lambda *a, **k: None)
    other = sw.load_sweep(scene, ["tape.thickness=8 um"], cases, 1, 1)
    (tmp_path / "traction_map.json").write_text(json.dumps({"scene_id": "another", "rows": []}))
    with pytest.raises(ValueError, match="another scene") as err:
        sw.drive(other, cases, tmp_path, say=lambda *a, **k: None)
    assert not isinstance(err.value, sw.SweepError)


@pytest.mark.parametrize("text", ['[1, 2]', '{"rows": [{"scene_id": "x"}]}', '{"scene_id": "x"}'])
def test_a_table_of_another_shape_is_refused_as_input(tmp_path, text):
    """Valid JSON that is no sweep table (a list, rows without their keys) is bad input (exit
    2), not an AttributeError or KeyError in the middle of the run (exit 4)."""
    from solver import sweep as sw
    (tmp_path / "traction_map.json").write_text(text)
    with pytest.raises(ValueError, match="is not a sweep table"):
        sw.read_table(tmp_path)


def test_a_scene_file_with_its_own_roller_speed_is_refused(tmp_path):
    """A sweep runs the roller at each case's tape speed: a scene file's roller_speed (a slip
    setting) was overwritten without a word, and left out of the table's scene id."""
    from solver import sweep as sw
    from solver.scene import SceneError
    text = (ROOT / "runs" / "ch5_traction_map.toml").read_text()
    scene = tmp_path / "slip.toml"
    scene.write_text(text.replace("[operation]", "[operation]\nroller_speed = \"3 m/s\"", 1))
    assert '[operation]\nroller_speed = "3 m/s"' in scene.read_text()
    with pytest.raises(SceneError, match="operation.roller_speed"):
        sw.load_sweep(str(scene), [], [sw.Case(300e-6, 600e-6, 0.5, 1.0)], 1, 1)


def test_a_case_that_cannot_be_meshed_is_a_failed_row_and_the_sweep_goes_on(tmp_path, monkeypatch):
    """gmsh failing on one geometry (raised on every rank of its sub-communicator) used to stop
    the whole sweep (exit 4), and every rerun at the same case; it is now that case's failed
    row, and the other geometry's case is solved."""
    from solver import mesh, sweep as sw
    scene = str(ROOT / "runs" / "ch5_traction_map.toml")
    cases = [sw.Case(300e-6, 600e-6, 0.5, 1.0), sw.Case(600e-6, 600e-6, 0.5, 1.0)]
    sweep = sw.load_sweep(scene, [], cases, 1, 1)
    real = mesh.build_full_width, mesh.build_single_land

    def refuse(builder):
        def build(model, params):
            if abs(params.land_width - 600e-6) < 1e-12:
                raise Exception("Could not mesh (test)")  # what gmsh's API raises
            return builder(model, params)
        return build
    monkeypatch.setattr(mesh, "build_full_width", refuse(real[0]))
    monkeypatch.setattr(mesh, "build_single_land", refuse(real[1]))
    result = sw.drive(sweep, cases, tmp_path, say=lambda *a, **k: None)
    rows = {r["land_width_m"]: r for r in result.rows}
    assert rows[600e-6]["converged"] is False and "no mesh for this case" in rows[600e-6]["message"]
    assert "Could not mesh (test)" in rows[600e-6]["message"]
    assert rows[300e-6]["converged"] and result.failed == 1


@pytest.mark.parametrize("cure, retries", [("exit", 1), ("exit", 0), ("path", 1)])
def test_a_failed_case_is_solved_again_with_what_cures_it(tmp_path, monkeypatch, cure, retries):
    """A case whose path gives up with a failure that finer wrap-exit cells cure (here made to,
    at the sweep's own solve) is solved again from rest on a mesh of its own with half the exit's
    cells (numerics.exit_refinements): the row has that solve's figures and says so; with
    numerics.exit_refinements = 0 it is the failure's row, and the sweep goes on either way. A
    failure that a thicker path cures is solved again with the paths' floor at 40 nm
    (numerics.path_floor_retries) the same way."""
    from solver import sweep as sw
    from solver.mesh import wrap_exit_size
    from solver.nonlinear import SolverError
    from solver.pipeline import solve_steady, summary
    scene_file = str(ROOT / "runs" / "ch5_traction_map.toml")
    cases = [sw.Case(300e-6, 600e-6, 0.5, 1.0), sw.Case(600e-6, 600e-6, 0.5, 1.0)]
    key = "exit_refinements" if cure == "exit" else "path_floor_retries"
    sweep = sw.load_sweep(scene_file, [f"numerics.{key}={retries}"], cases, 1, 1)
    real = sw.solve_case

    def stopped(problem, scene, start_fraction):
        if abs(scene.roller.land_width - 300e-6) < 1e-12:
            raise SolverError("speed continuation stopped (test). Try a finer wrap exit.",
                              finer_exit=cure == "exit", thicker_path=cure == "path")
        return real(problem, scene, start_fraction)
    monkeypatch.setattr(sw, "solve_case", stopped)
    result = sw.drive(sweep, cases, tmp_path, say=lambda *a, **k: None)
    rows = {r["land_width_m"]: r for r in result.rows}
    assert rows[600e-6]["converged"]
    row = rows[300e-6]
    if retries == 0:
        assert not row["converged"] and row["message"].startswith("speed continuation stopped (test).")
        return
    scene = sweep.scene(cases[0])
    if cure == "exit":
        half = wrap_exit_size(scene) / 2
        changed, note = {"h_wrap_exit": half}, f"after 1 wrap-exit refinement(s): {half * 1e6:g} um exit cells"
    else:
        changed, note = {"path_film_floor": 40e-9}, "after 1 path-floor retry(s): the paths' film floor at 40 nm"
    assert row["converged"] and not row["warm_start"]
    assert row["message"] == f"solved from rest on a mesh of its own {note}"
    asked = dataclasses.replace(scene, numerics=dataclasses.replace(scene.numerics, **changed))
    direct = summary(solve_steady(asked, MPI.COMM_WORLD))
    assert direct["solver"]["exit_refinements"] == direct["solver"]["path_floor_retries"] == 0
    for key in FIGURES:
        assert row[key] == pytest.approx(direct[key], rel=1e-9, abs=1e-15), key
