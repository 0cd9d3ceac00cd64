"""Verification: the zero-speed shell with rigid contact against the Ch. 3 closed form.

Full width with every land, Ch. 5 tape (Table 5.1: E 9 GPa, c 6.4 um, R 7.615 mm, T 0.5 N). At
the wrap centre each interior land must carry the closed form's line load within 1% (measured: 0.02-0.1 %), and the
contact pattern across it (corners only / corners and centre line / corners and a patch) must be
the closed form's state. "Interior" = the whole land more than 4 C from either tape edge (the
free edges perturb the two outermost lands on each side by up to ~40%; see test output). Also
the single-land cell's three states, and the summary where the closed form cannot be evaluated.
"""
import numpy as np
import pytest
from mpi4py import MPI

from solver import metrics
from solver.analytic import dry_contact
from solver.pipeline import solve_steady, summary
from solver.scene import load_scene

CH5_TAPE = ["tape.youngs_modulus=9 GPa", "tape.poisson_ratio=0.3", "tape.density=3000",
            "tape.thickness=6.4 um", "tape.width=12.7 mm", "tape.length=7.23 mm",
            "roller.radius=7.615 mm", "operation.tension=0.5 N", "operation.tape_speed=0"]
# Coarser than the run default (10 um at land edges) to keep the suite quick; still < 0.3 %.
# growth 1.3 (the default until 2026-12-15): at 1.5 this mesh's cells inside a 600 um land grow to
# 60 um, too coarse for the contact pattern there to read as the closed form's (state 3, a
# 96 um half patch: it reads as edge contact, state 2)
TEST_MESH = ["numerics.h_land_edge=15 um", "numerics.h_land=60 um", "numerics.h_groove=150 um",
             "numerics.h_wrap_line=100 um", "numerics.h_wrap=1 mm", "numerics.h_free=1 mm",
             "numerics.growth=1.3"]


def dry_scene(land_um, groove_um, *extra):
    return load_scene(None, CH5_TAPE + TEST_MESH + [
        "contact.model=rigid", f"roller.land_width={land_um} um",
        f"roller.groove_width={groove_um} um", *extra])


def closed_form(scene):
    t, r = scene.tape, scene.roller
    return dry_contact(t.youngs_modulus, t.poisson_ratio, t.thickness, r.radius,
                       scene.operation.tension, t.width, r.land_width, r.groove_width)


def interior_lands(lands, width, margin):
    return [k for k, (_, y0, y1) in enumerate(lands) if y0 > margin and y1 < width - margin]


@pytest.mark.slow
@pytest.mark.parametrize("land_um, groove_um", [(50, 300), (300, 50), (600, 600), (137, 245)])
def test_full_width_matches_closed_form(land_um, groove_um):
    scene = dry_scene(land_um, groove_um)
    exact = closed_form(scene)
    result = solve_steady(scene, MPI.COMM_WORLD)
    figures = summary(result)
    assert figures["converged"] and figures["force_balance_residual"] < 1e-6
    lands = result.domain.lands
    inner = interior_lands(lands, scene.tape.width, 4 * exact.C)
    assert len(inner) >= 3
    loads = np.array([figures["lands"][k]["contact_line_load_N_per_m"] for k in inner])
    errors = loads / exact.land_line_load - 1
    assert np.abs(errors).max() < 0.01, (exact.state, exact.land_line_load, errors)
    # rigid (penalty) limit: the worst penetration, at the edge-contact corners of the outermost
    # lands, stays a small fraction of the asperity height (90 nm)
    assert figures["max_penetration_m"] < 20e-9
    x_centre = 0.5 * (scene.roller.wrap_start + scene.roller.wrap_end)
    for k in inner:
        pattern = metrics.contact_pattern(result.problem, result.data, k, x_centre)
        assert pattern.corners
        assert pattern.state == exact.state, (pattern, exact.state, exact.half_patch_width)
        if exact.state == 3:
            assert abs(pattern.patch_width_m - 2 * exact.half_patch_width) <= 2 * pattern.cell_size_m


@pytest.mark.parametrize("land_bar, groove_bar, state", [(0.5, 1.0, 1), (1.0, 1.5, 2), (1.0, 0.5, 3)])
def test_single_land_cell_states(land_bar, groove_bar, state):
    """The text's three example geometries (Ch. 3) on the symmetric single-land cell."""
    c = closed_form(dry_scene(300, 500)).C
    scene = dry_scene(2e6 * land_bar * c, 2e6 * groove_bar * c, "analysis.domain=single-land",
                      "numerics.h_land_edge=4 um", "numerics.h_land=8 um", "numerics.h_groove=30 um")
    exact = closed_form(scene)
    assert exact.state == state
    result = solve_steady(scene, MPI.COMM_WORLD)
    figures = summary(result)
    load = figures["lands"][0]["contact_line_load_N_per_m"]
    assert load == pytest.approx(exact.land_line_load, rel=0.01)
    x_centre = 0.5 * (scene.roller.wrap_start + scene.roller.wrap_end)
    pattern = metrics.contact_pattern(result.problem, result.data, 0, x_centre)
    assert pattern.corners and pattern.state == state, (pattern, exact)


def test_summary_says_where_the_closed_form_cannot_be_evaluated():
    """A 1 mm board on a 100 mm roller with 50 um lands and grooves: the cell is 0.003 of the
    bending length, too narrow for the closed form's round-off. The summary's comparison says
    so instead of the run ending in a traceback after its solve (exit 4, no summary)."""
    from solver.pipeline import _closed_form
    scene = load_scene(None, ["tape.thickness=1 mm", "roller.radius=100 mm",
                              "roller.land_width=50 um", "roller.groove_width=50 um"])
    with pytest.raises(RuntimeError, match="too narrow"):
        closed_form(scene)
    assert set(_closed_form(scene)) == {"unavailable"}
    assert "too narrow for the closed form" in _closed_form(scene)["unavailable"]
    assert _closed_form(dry_scene(300, 500))["state"] in (1, 2, 3)
