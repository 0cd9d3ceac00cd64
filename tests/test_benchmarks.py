"""The work-precision benchmark's reference and error arithmetic (runs/benchmarks/work_precision.py),
two_core_ceiling.py's commands and log reading, sequencing_check.py's cases, film_floor_study.py's
and traction_budget.py's tables and input checks, refinement_study.py's choice of levels."""
import importlib.util
import math
import re
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "runs" / "benchmarks" / "work_precision.py"
spec = importlib.util.spec_from_file_location("work_precision", SCRIPT)
wp = importlib.util.module_from_spec(spec)
spec.loader.exec_module(wp)


def _script(name: str, folder: Path = SCRIPT.parent):
    spec = importlib.util.spec_from_file_location(name, folder / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("order", [1.0, 1.47, 2.0, 4.0])
def test_richardson_recovers_order_and_limit(order):
    limit, c, r = 0.35, 0.02, 2 ** 0.5
    values = [limit + c * h**order for h in (1.0, 1 / r, 0.5)]
    got_order, extrapolated = wp.richardson(values, r)
    assert got_order == pytest.approx(order, rel=1e-9)
    assert extrapolated == pytest.approx(limit, rel=1e-9)


@pytest.mark.parametrize("values", [[1.0, 1.1, 1.05], [1.0, 1.0, 1.0], [1.0, 1.5, 1.51]])
def test_richardson_outside_the_asymptotic_range_keeps_the_finest(values):
    order, extrapolated = wp.richardson(values, 2 ** 0.5)
    assert extrapolated == values[-1]
    assert math.isnan(order) or not 0.5 <= order <= 8


def _summary(traction, forces):
    return {"traction_ratio": traction, "flying_height_m": 2.6e-6,
            "air_overpressure_over_bwp_centre": 1.09,
            "lands": [{"contact_force_N": f} for f in forces]}


def test_errors_relative_per_figure_and_land_loads_against_the_largest():
    ref = {"traction_ratio": 0.35, "flying_height_m": 2.6e-6, "air_overpressure_over_bwp_centre": 1.09,
           "lands": [1.0, 2.0, 4.0]}
    err = wp.errors(_summary(0.357, [1.0, 2.2, 4.0]), ref)
    assert err["traction_ratio"] == pytest.approx(0.02)
    assert err["flying_height_m"] == 0.0
    assert err["land_contact_force"] == pytest.approx(0.2 / 4.0)
    assert err["max"] == pytest.approx(0.05)


def test_reference_uncertainty_counts_against_the_budget():
    """Where the finest level stands for the limit, the largest change of the coarser levels
    from it is its uncertainty (changes that grow: the last one alone understated it), added to
    every setting's error; an extrapolated figure adds a quarter of its correction (GCI 1.25)."""
    ref = {"traction_ratio": 0.35, "flying_height_m": 2.6e-6, "air_overpressure_over_bwp_centre": 1.09,
           "lands": [1.0, 2.0, 4.0],
           "how": {"traction_ratio": "finest level (order -1.84: not asymptotic)",
                   "flying_height_m": "Richardson, order 1.50",
                   "air_overpressure_over_bwp_centre": "finest level (order nan: not asymptotic)"}}
    first = _summary(0.3514, [1.0, 2.0, 4.04])   # changes 0.4 % and 0.2 %: not shrinking
    second = _summary(0.3507, [1.0, 2.0, 4.02])
    finest = _summary(0.35, [1.0, 2.0, 4.0])
    for level, h in ((first, 2.66e-6), (second, 2.63e-6), (finest, 2.62e-6)):
        level["flying_height_m"] = h
    ref["uncertainty"] = wp.uncertainty([first, second, finest], ref)
    assert ref["uncertainty"]["traction_ratio"] == pytest.approx(0.004)
    assert ref["uncertainty"]["flying_height_m"] == pytest.approx(0.25 * 0.02e-6 / 2.6e-6)
    assert ref["uncertainty"]["land_contact_force"] == pytest.approx(0.01)
    err = wp.errors(_summary(0.3525, [1.0, 2.0, 4.0]), ref)   # traction 0.71 % off
    assert err["max"] < wp.BUDGET < wp.bound(err, ref)
    assert wp.bound(err, ref) == pytest.approx(0.0025 / 0.35 + 0.004, rel=1e-9)


def test_a_figure_that_cannot_be_compared_fails_the_budget():
    """Another land count gives a nan land error: it must not pass as within the budget."""
    ref = {"traction_ratio": 0.35, "flying_height_m": 2.6e-6, "air_overpressure_over_bwp_centre": 1.09,
           "lands": [1.0, 2.0, 4.0], "uncertainty": {}}
    err = wp.errors(_summary(0.35, [1.0, 2.0]), ref)
    assert math.isnan(err["land_contact_force"]) and err["max"] == math.inf
    assert wp.bound(err, ref) == math.inf


def test_a_stored_run_of_another_request_is_not_reused(tmp_path):
    """Rerunning into a DIR goes on only with the same scene, ranks, --set and PETSc options."""
    request = {"scene": None, "ranks": 2, "overrides": ["numerics.growth=1.3"], "petsc": []}
    wp.check_same_request(tmp_path / "wp.json", "default", {"request": dict(request)}, request)
    for stored in ({"request": {**request, "overrides": []}}, {}):
        with pytest.raises(SystemExit, match="of another request"):
            wp.check_same_request(tmp_path / "wp.json", "default", stored, request)


def test_every_setting_has_a_unique_name_and_valid_overrides():
    from solver.scene import load_scene
    base = load_scene(None, []).numerics
    sizes = {k: getattr(base, k) for k in wp.SIZES}
    names = [name for name, _, _ in wp.settings(sizes, base.growth)]
    assert len(names) == len(set(names)) and names[0] == "default"
    assert f"growth {base.growth:g}" not in names  # the default's own grading is the default
    for name, overrides, _ in wp.settings(sizes, base.growth):
        load_scene(None, overrides)  # raises SceneError on a bad override


def _run(scene, traction=0.35, converged=True):
    return {**_summary(traction, [1.0, 2.0]), "converged": converged, "scene": scene}


def _scene(tension=0.7, growth=1.5):
    return {"tape": {}, "roller": {}, "operation": {"tension": tension}, "air": {},
            "contact": {}, "analysis": {}, "numerics": {"growth": growth}, "output": {}}


def _write(tmp_path, sweep):
    path = tmp_path / "work_precision.json"
    path.write_text(__import__("json").dumps(sweep))
    return path


def test_borrowed_reference_levels_of_the_same_scene_and_discretisation(tmp_path):
    """A sweep about another mesh takes an earlier sweep's three levels; where that sweep ran
    this sweep's default too, the figures must agree (the same code)."""
    earlier = {name: _run(_scene(growth=1.3), 0.353) for name, _ in wp.REFERENCE}
    earlier["growth 1.5"] = _run(_scene(growth=1.5), 0.35545)
    levels, note = wp.borrowed_reference(_write(tmp_path, earlier), _run(_scene(), 0.35545))
    assert list(levels) == [name for name, _ in wp.REFERENCE]
    assert "'growth 1.5' is this default" in note
    del earlier["growth 1.5"]
    _, note = wp.borrowed_reference(_write(tmp_path, earlier), _run(_scene(), 0.35545))
    assert "not checked" in note


@pytest.mark.parametrize("case, why", [("another tension", "ref 0.5"),
                                       ("another code", "the code changed"),
                                       ("default failed", "did not converge")])
def test_borrowed_reference_refused(tmp_path, case, why):
    earlier = {name: _run(_scene(growth=1.3), 0.353) for name, _ in wp.REFERENCE}
    earlier["growth 1.5"] = _run(_scene(growth=1.5), 0.35545)
    default = _run(_scene(), 0.35545)
    if case == "another tension":
        earlier["ref 0.5"]["scene"] = _scene(tension=0.5, growth=1.3)
    elif case == "another code":
        earlier["growth 1.5"]["traction_ratio"] = 0.35546
    else:
        default = {"converged": False, "message": "stalled"}
    with pytest.raises(SystemExit, match=why):  # each case for its own reason
        wp.borrowed_reference(_write(tmp_path, earlier), default)


@pytest.mark.parametrize("job_s, cheaper", [(12.0, True), (13.0, False), (14.0, False), (16.0, False)])
def test_a_setting_is_cheaper_only_when_quicker_than_every_run_of_the_default(job_s, cheaper):
    table = [{"setting": name, "converged": True, "job_s": t}
             for name, t in zip(("default", *wp.REPEATS), (15.7, 13.9, 14.6))]
    note = wp.noise_note({"setting": "h_wrap, h_free x2", "job_s": job_s}, table)
    assert ("Quicker than every run" in note) == cheaper  # by more than 15.7 - 13.9 s
    assert "13.9-15.7 s over its 3 runs" in note
    assert "not known" in wp.noise_note({"setting": "x", "job_s": 1.0}, table[:1])


def test_two_core_ceiling_pins_the_1_rank_jobs_and_reads_the_factorisations():
    """two_core_ceiling.py: a 1-rank job is pinned to its CPU (mpirun's binding off, taskset
    on), the 2-rank job keeps mpirun's; the factorisations' time is MUMPS's LU and LDL^T
    numeric events of -log_view, summed."""
    ceiling = _script("two_core_ceiling")
    solo = ceiling._command(1, 1, "/tmp/x", ["numerics.growth=1.3"])
    assert solo[:7] == ["mpirun", "-n", "1", "--bind-to", "none", "taskset", "-c"] and solo[7] == "1"
    assert solo[-2:] == ["--set", "numerics.growth=1.3"]
    assert "taskset" not in ceiling._command(2, None, "/tmp/x", [])
    log = ("MatLUFactorSym         2 1.0 1.3584e+00 1.0 0.00e+00 0.0\n"
           "MatLUFactorNum        14 1.0 6.1340e+00 1.0 4.62e+08 1.0\n"
           "MatCholFctrNum         6 1.0 6.1464e-01 1.0 0.00e+00 0.0\n")
    assert ceiling.factor_time(log) == pytest.approx(6.1340 + 0.61464)


def test_failure_reason_is_the_error_line_not_a_progress_line():
    """work_precision._reason: the solver's 'error:' line, though progress lines (which say
    CONVERGED) come first."""
    from types import SimpleNamespace
    proc = SimpleNamespace(stdout="mesh: 5100 cells\ndry contact at rest: CONVERGED_FNORM_RELATIVE "
                                  "after 8 Newton iterations, 1.2 s\n",
                           stderr="error: speed continuation stopped at 1.5 m/s\nPrimary job terminated\n")
    assert wp._reason(proc) == "error: speed continuation stopped at 1.5 m/s"


@pytest.mark.parametrize("failed, expect", [
    (None, (1.0, 0.707, 0.5)), (4, (1.414, 1.0, 0.707)), (3, None), (0, (1.0, 0.707, 0.5))])
def test_refinement_study_takes_the_finest_three_converged_levels(failed, expect):
    """A failed level (None) is left out; the three must be refined by one ratio (factors 2,
    1.414, 1, 0.707, 0.5 without 0.707 leave 1.414, 1, 0.5: two ratios, no estimate)."""
    rs = _script("refinement_study", SCRIPT.parents[1])
    factors = [2.0, 1.414, 1.0, 0.707, 0.5]
    rows = [{"traction_ratio": 0.35 + 0.02 * f**2, "factor": f} for f in factors]
    if failed is not None:
        rows[failed] = None
    converged = [(r, f) for r, f in zip(rows, factors) if r is not None]
    got = rs.finest_three(converged)
    if expect is None:
        assert got is None
        return
    levels, ratio = got
    assert tuple(r["factor"] for r in levels) == expect
    assert ratio == pytest.approx(1.414, rel=1e-3)
    text = rs.error_estimate(levels, converged, "traction_ratio", ratio)
    order, limit, default = re.search(
        r"observed order ([\d.]+), extrapolated ([\d.]+), default mesh ([\d.]+)", text).groups()
    assert float(order) == pytest.approx(2.0, abs=0.01)  # 1.414 and 0.707: ratios within 3e-4
    assert float(limit) == pytest.approx(0.35, abs=1e-4)
    assert float(default) == pytest.approx(0.37)


@pytest.mark.parametrize("factors", [["0.707", "1", "2"], ["2", "2"], ["1", "0"]])
def test_refinement_study_refuses_factors_that_do_not_refine(monkeypatch, capsys, factors):
    """Factors must decrease, coarse to fine: finest_three takes the last three converged as
    the finest (ascending factors labelled the coarsest three so)."""
    rs = _script("refinement_study", SCRIPT.parents[1])
    monkeypatch.setattr(rs.sys, "argv", ["refinement_study.py", "--factors", *factors])
    monkeypatch.setattr(rs, "level", lambda *_: pytest.fail("a level was solved"))
    with pytest.raises(SystemExit) as exit_info:
        rs.main()
    assert exit_info.value.code == 2 and "decreasing, coarse to fine" in capsys.readouterr().err


@pytest.mark.parametrize("speed, tension, factor, expected", [
    (6.0, 0.7, 1.0, "50.0 um"),   # the default scene: doubled
    (1.0, 0.7, 1.0, "29.9 um"),   # 134 um exit length: capped at a 4.5th of it
    (1.0, 0.7, 2.0, "direct"),    # the scene's own 50 um cells hold 2.7 per length
])
def test_sequencing_check_says_how_auto_treats_each_case(speed, tension, factor, expected):
    """sequencing_check.py's cases: the default scene at the speed, tension and sizes times the
    factor, and the coarse wrap exit "auto" gives it (or that it goes direct)."""
    check = _script("sequencing_check")
    overrides = check.case_overrides(speed, tension, factor, [])
    assert f"operation.tape_speed={speed!r}" in overrides
    assert check.coarse_exit(check.load_scene(None, overrides)) == expected


@pytest.mark.parametrize("argv, name", [
    (["--speeds", "-1"], "operation.tape_speed"),
    (["--factors", "0"], "numerics.h_land_edge"),
    (["--set", "numerics.max_it=-3"], "numerics.max_it"),
])
def test_sequencing_check_refuses_bad_input_before_any_run(monkeypatch, capsys, argv, name):
    check = _script("sequencing_check")
    monkeypatch.setattr(check.sys, "argv", ["sequencing_check.py", *argv])
    monkeypatch.setattr(check.benchmark_default, "job", lambda *_: pytest.fail("a run started"))
    with pytest.raises(SystemExit) as exit_info:
        check.main()
    assert exit_info.value.code == 2 and name in capsys.readouterr().err


def _film_floor_study(monkeypatch):
    monkeypatch.syspath_prepend(str(SCRIPT.parents[1]))  # it imports refinement_study from runs/
    return _script("film_floor_study", SCRIPT.parents[1])


def _figures(traction, forces, low=-3.0):
    return {"traction_ratio": traction, "flying_height_m": 2.6e-6, "air_overpressure_over_bwp_centre": 1.08,
            "lands": [{"contact_force_N": v} for v in forces], "air_overpressure_min_over_bwp": low,
            "air_pressure_min_point_m": [5.4e-3, 1.26e-2], "mesh": {"dofs": {"w": 3, "p": 2}},
            "solver": {"newton_iterations": 24}}


def test_film_floor_study_changes_are_relative_to_the_scenes_own_floor(monkeypatch):
    """film_floor_study.relative: each figure's relative change, and the land forces' largest
    change over the lands relative to the largest force; the row marks the reference."""
    ffs = _film_floor_study(monkeypatch)
    ref, other = _figures(0.35, [2.0, 4.0, 2.0]), _figures(0.357, [2.1, 4.0, 1.8])
    change = ffs.relative(other, ref)
    assert change["traction_ratio"] == pytest.approx(0.02)
    assert change["flying_height_m"] == pytest.approx(0.0)
    assert change["lands"] == pytest.approx(0.2 / 4.0)
    assert ffs.relative(ref, None) == {}
    assert "0.3570 (+2.00 %)" in ffs.row(40.0, 1.0, other, change, -0.5, 12.0)
    assert "0.3500 (ref)" in ffs.row(10.0, 1.0, ref, {}, None, 12.0, own=True)
    assert "0.3570 (-)" in ffs.row(40.0, 0.5, other, {}, None, 12.0)  # own floor failed there


def test_film_floor_study_solves_the_scenes_own_floor_first(monkeypatch, capsys):
    """The reference (the scene's 10 nm) is solved first even where --floors leaves it out, and
    each other floor's row is relative to it at the same factor."""
    ffs = _film_floor_study(monkeypatch)
    calls = []

    def level(scene, overrides, factor):
        floor = float(overrides[-1].split("=")[1].split()[0])
        calls.append((floor, factor))
        return _figures(0.35 * (1 + 0.001 * floor), [2.0, 4.0], low=-9.0 + floor / 10), 1.0, ""
    monkeypatch.setattr(ffs, "level", level)
    monkeypatch.setattr(ffs.sys, "argv", ["film_floor_study.py", "--floors", "40", "--factors", "1", "0.707"])
    assert ffs.main() == 0
    assert calls == [(10.0, 1.0), (10.0, 0.707), (40.0, 1.0), (40.0, 0.707)]
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| 40 | 1 |")]
    if ffs.MPI.COMM_WORLD.rank == 0:  # the table is printed there
        assert len(lines) == 1 and f"({100 * (1.040 / 1.010 - 1):+.2f} %)" in lines[0]


def test_film_floor_study_says_a_change_from_zero_in_absolute_terms(monkeypatch):
    """A reference of 0 (a land the air lifts: traction 0, no contact force) gives the absolute
    change, not a division by zero (the (600, 50) um cell's 0 traction did)."""
    ffs = _film_floor_study(monkeypatch)
    ref, other = _figures(0.0, [0.0, 0.0]), _figures(0.002, [0.0, 0.001])
    change = ffs.relative(other, ref)
    assert change["traction_ratio_abs"] == pytest.approx(0.002) and change["lands_abs"] == pytest.approx(0.001)
    assert change["flying_height_m"] == pytest.approx(0.0)
    text = ffs.row(40.0, 1.0, other, change, None, 1.0)
    assert "0.0020 (+0.002 from 0)" in text and "| 0.001 from 0 |" in text


def _traction_budget(monkeypatch):
    monkeypatch.syspath_prepend(str(SCRIPT.parents[1]))  # it imports refinement_study from runs/
    return _script("traction_budget", SCRIPT.parents[1])


def _budget_figures(contact, air, hoop=0.005, belt_wrap=0.33, width=4e-6):
    return {"force_balance_N": {"belt_wrap": belt_wrap, "contact": contact, "air": air, "hoop": hoop,
                                "supports": belt_wrap - contact - air - hoop},
            "traction_ratio": contact / belt_wrap, "mesh": {"dofs": {"w": 3, "p": 2}},
            "solver": {"newton_iterations": 30},
            "edge": {"clearance_m": -12e-9, "width_m": width, "seal_width_m": 0.7e-6, "edge_cell_m": 5e-6}}


def test_traction_budget_amplifies_the_airs_change_by_air_over_contact(monkeypatch):
    """traction_budget.budget: the shares of the belt-wrap load and air / contact; row: where the
    air takes load from the contact (the supports and the hoop unchanged) the traction ratio
    changes by -(air / contact) times the air's relative change."""
    tb = _traction_budget(monkeypatch)
    coarse, fine = _budget_figures(0.033, 0.2915), _budget_figures(0.0317, 0.2928)
    b = tb.budget(coarse)
    assert b["air"] == pytest.approx(0.2915 / 0.33) and b["contact"] == pytest.approx(0.1)
    assert b["amplification"] == pytest.approx(0.2915 / 0.033)
    assert sum(b[k] for k in ("air", "contact", "hoop", "supports")) == pytest.approx(1.0)
    d_tr, d_air = 0.0317 / 0.033 - 1, 0.2928 / 0.2915 - 1
    text = tb.row(0.5, fine, coarse, 1.0)
    assert f"| {100 * d_tr:+.2f} % | {100 * d_air:+.3f} % | {d_tr / d_air:.1f} |" in text
    assert d_tr / d_air == pytest.approx(-b["amplification"], rel=0.01)
    assert "| 4.00 | 0.70 | 5.00 (0.80) |" in text and "| - | - | - |" in tb.row(1.0, coarse, None, 1.0)
    assert tb.budget(_budget_figures(0.0, 0.3))["amplification"] == math.inf


def test_traction_budget_scales_the_sizes_it_is_told(monkeypatch):
    from solver.scene import load_scene
    tb = _traction_budget(monkeypatch)
    n = load_scene(None).numerics
    edges = tb.size_overrides(n, 0.5, "edges")
    assert edges == [f"numerics.h_land_edge={n.h_land_edge * 0.5!r}"]  # h_groove_edge unset
    assert len(tb.size_overrides(n, 0.5, "all")) == 6
    calls = []
    monkeypatch.setattr(tb, "refinement_level", lambda *args, extra: calls.append(args) or (None, 0.0, ""))
    tb.level(None, ["operation.tension=0.5 N"], 0.5, "edges")
    tb.level(None, ["operation.tension=0.5 N"], 0.5, "all")
    assert calls == [(None, ["operation.tension=0.5 N", *edges], 1.0),
                     (None, ["operation.tension=0.5 N"], 0.5)]


@pytest.mark.parametrize("script, argv, name", [
    ("film_floor_study", ["--floors", "0"], "air.film_floor"),
    ("film_floor_study", ["--factors", "0"], "numerics.h_land_edge"),
    ("film_floor_study", ["--set", "operation.tension=-1"], "operation.tension"),
    ("traction_budget", ["--factors", "0"], "--factors"),
    ("traction_budget", ["--set", "numerics.h_land_edge=-1 um"], "numerics.h_land_edge"),
    ("traction_budget", ["--set", "operation.tension=-1"], "operation.tension"),
    ("traction_budget", ["--sizes", "lands"], "--sizes"),
])
def test_studies_refuse_bad_input_before_any_run(monkeypatch, capsys, script, argv, name):
    """film_floor_study.py and traction_budget.py: exit 2, naming the parameter, before a solve."""
    module = {"film_floor_study": _film_floor_study, "traction_budget": _traction_budget}[script](monkeypatch)
    monkeypatch.setattr(module.sys, "argv", [f"{script}.py", *argv])
    monkeypatch.setattr(module, "level", lambda *_: pytest.fail("a run started"))
    with pytest.raises(SystemExit) as exit_info:
        module.main()
    assert exit_info.value.code == 2 and name in capsys.readouterr().err


def test_traction_budget_says_which_level_failed_and_exits_1(monkeypatch, capsys):
    tb = _traction_budget(monkeypatch)
    results = iter([(_budget_figures(0.033, 0.29), 1.0, ""), (None, 2.0, "DIVERGED_LINE_SEARCH"),
                    (_budget_figures(0.032, 0.291), 1.0, "")])
    monkeypatch.setattr(tb, "level", lambda *_: next(results))
    monkeypatch.setattr(tb.sys, "argv", ["traction_budget.py", "--factors", "1", "0.707", "0.5"])
    assert tb.main() == 1
    out = capsys.readouterr().out
    if tb.MPI.COMM_WORLD.rank == 0:
        assert "| 0.707 | did not converge after 2.0 s: DIVERGED_LINE_SEARCH |" in out
        assert "1 of 3 levels did not converge" in out
        last = [line for line in out.splitlines() if line.startswith("| 0.5 |")][0]
        assert "| - | - | - |" in last  # no change across the failed level
