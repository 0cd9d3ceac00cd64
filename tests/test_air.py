"""The air film: the classical foil-bearing limit, and the coupled grooved problem at speed."""
import dataclasses
import logging

import numpy as np
import pytest
from mpi4py import MPI

from solver import air, metrics
from solver.pipeline import solve_steady, summary
from solver.scene import load_scene
from solver.sequencing import foil_bearing_clearance

SMOOTH = ["roller.grooved=false", "tape.width=40 mm", "numerics.h_land_edge=200 um",
          "numerics.h_land=4 mm", "numerics.h_wrap_line=25 um", "numerics.h_wrap=300 um",
          "numerics.h_free=300 um", "numerics.growth=1.25"]
CLASSICAL = ["air.compressible=false", "air.slip=none", "analysis.hoop_stiffness=false"]
COARSE = ["numerics.h_land_edge=30 um", "numerics.h_land=75 um", "numerics.h_groove=200 um",
          "numerics.h_wrap_line=100 um", "numerics.h_wrap=400 um", "numerics.h_free=400 um"]


@pytest.mark.parametrize("peclet", [1e-3, 0.1, 1.0, 3.0, 6.0, 30.0, 1e3])
def test_supg_tau_is_near_the_1d_optimum(peclet):
    """tau against (hx / 2b)(coth Pe - 1/Pe), Pe = b hx / (2 K): at most 7.3 % above it, and
    its limits hx^2 / (12 K) and hx / (2b) at both ends. The min of the two limits, the form
    until 2026-12-22, is 49 % above it at Pe = 3 and has a kink there that stalled Newton."""
    hx, b = 5e-6, 2e-9
    K = b * hx / (2 * peclet)
    optimum = hx / (2 * b) * (1 / np.tanh(peclet) - 1 / peclet)
    tau = air.supg_tau(K, b, hx)
    assert 1.0 - 1e-6 <= tau / optimum <= 1.074
    if peclet <= 1e-3:
        assert tau == pytest.approx(hx**2 / (12 * K), rel=1e-5)
    if peclet >= 1e3:
        assert tau == pytest.approx(hx / (2 * b), rel=1e-5)


def test_supg_tau_is_smooth_across_the_switch():
    """d tau / d K is continuous where the two limits cross (Pe = 3): one-sided differences
    agree to 1 % (the min's jump from 0 to -hx^2 / (12 K^2) failed this)."""
    hx, b = 5e-6, 2e-9
    K, dK = b * hx / 6, 1e-6 * b * hx / 6
    left = (air.supg_tau(K, b, hx) - air.supg_tau(K - dK, b, hx)) / dK
    right = (air.supg_tau(K + dK, b, hx) - air.supg_tau(K, b, hx)) / dK
    assert right == pytest.approx(left, rel=1e-2)


@pytest.mark.slow
def test_classical_foil_bearing_clearance():
    """Smooth roller, wide tape, incompressible, no slip, no hoop: h0 = 0.643 R (6 mu U/T')^(2/3)."""
    scene = load_scene(None, SMOOTH + CLASSICAL + ["operation.tape_speed=4 m/s"])
    figures = summary(solve_steady(scene, MPI.COMM_WORLD))
    assert figures["converged"]
    assert figures["flying_height_m"] == pytest.approx(foil_bearing_clearance(scene), rel=0.03)
    # the film carries the belt-wrap pressure: (p - pa) ~ T'/R at the centre, no contact left
    assert figures["air_overpressure_over_bwp_centre"] == pytest.approx(1.0, abs=0.1)
    assert figures["traction_ratio"] < 0.01


@pytest.mark.slow
def test_lift_off_at_low_tension_goes_on_without_the_stall_test(caplog):
    """Regression: the classical foil bearing at 0.35 N on the 40 mm tape (runs/
    verify_foil_bearing.py's second triple). The first Newton steps of the lift-off creep
    (1.95e-4 -> 1.94e-4 over 3 iterations) before they converge; the stall test stopped every
    try and the speed path gave up at 0.0004 of the speed (since c166f51). It now goes on from
    there without the stall test and reaches the classical clearance within 3 %."""
    scene = load_scene(None, SMOOTH + CLASSICAL + ["operation.tension=0.35 N",
                                                   "operation.tape_speed=6 m/s"])
    with caplog.at_level(logging.INFO, logger="groovefoil"):
        figures = summary(solve_steady(scene, MPI.COMM_WORLD))
    assert figures["converged"]
    assert figures["flying_height_m"] == pytest.approx(foil_bearing_clearance(scene), rel=0.03)
    assert any("on from there without the stall test" in r.getMessage() for r in caplog.records)


@pytest.fixture(scope="module")
def grooved():
    scene = load_scene(None, COARSE)  # the default Ch. 4 scene, 6 m/s, on a coarse mesh
    result = solve_steady(scene, MPI.COMM_WORLD)
    return scene, result, summary(result)


@pytest.mark.slow
def test_grooved_default_scene_converges_with_air_on_every_land(grooved):
    scene, result, figures = grooved
    assert figures["converged"] and figures["solver"]["continuation_steps"] >= 1
    assert figures["mesh"]["dofs"]["p"] > 0
    assert figures["force_balance_residual"] < 1e-3
    balance = figures["force_balance_N"]
    assert balance["air"] > 0.05 * balance["belt_wrap"] and balance["contact"] > 0
    assert 0 < figures["traction_ratio"] < 1
    assert 0.2 < figures["air_overpressure_over_bwp_centre"] < 3
    full = [land for land in figures["lands"]
            if land["y_max_m"] - land["y_min_m"] > 0.99 * scene.roller.land_width]
    assert all(land["air_line_load_N_per_m"] > 0 for land in full)
    assert all(land["contact_line_load_N_per_m"] > 0 for land in full)


@pytest.mark.slow
def test_pressure_is_ambient_over_grooves_and_edges(grooved):
    scene, result, _ = grooved
    p = result.problem
    xc = 0.5 * (scene.roller.wrap_start + scene.roller.wrap_end)
    lands = result.domain.lands
    groove_centre = 0.5 * (lands[1][2] + lands[2][1])
    land_centre = 0.5 * (lands[2][1] + lands[2][2])
    values = metrics.point_values(p.p, np.array([[xc, groove_centre], [xc, 0.0], [xc, land_centre]]))
    assert values[0] == pytest.approx(0.0, abs=1e-12) and values[1] == pytest.approx(0.0, abs=1e-12)
    assert values[2] > 0.1


@pytest.mark.slow
def test_air_pressure_extremes_in_summary(grooved):
    scene, result, figures = grooved
    # the grooves are ambient (p_hat = 0 there), the wrap centre is above it
    assert figures["air_overpressure_min_over_bwp"] <= 0.0 <= figures["air_overpressure_max_over_bwp"]
    assert figures["air_overpressure_max_over_bwp"] >= figures["air_overpressure_over_bwp_centre"]
    p_min = result.problem.domain.comm.allreduce(float(result.problem.p.x.array.min()), op=MPI.MIN)
    assert figures["air_pressure_min_Pa"] == pytest.approx(  # the pressure's own smallest dof
        scene.air.ambient_pressure + scene.belt_wrap_pressure * p_min, rel=1e-12)
    assert figures["air_pressure_min_Pa"] > 0
    assert len(figures["air_pressure_min_point_m"]) == 2


@pytest.mark.slow
def test_a_state_below_vacuum_is_refused(grooved):
    """A converged state with p <= 0 somewhere is not a solution: SolverError names the mesh
    setting to change (the check every steady solve ends with)."""
    from solver.continuation import check_pressure
    from solver.nonlinear import SolverError
    scene, result, _ = grooved
    problem = result.problem
    saved = problem.p.x.array.copy()
    check_pressure(problem)  # the real state passes
    comm = problem.domain.comm
    n = problem.Q.dofmap.index_map.size_local
    if comm.rank == comm.size - 1 and n:
        problem.p.x.array[n // 2] = -2 * scene.air.ambient_pressure / scene.belt_wrap_pressure
    try:
        with pytest.raises(SolverError, match=r"Pa <= 0 at .*numerics\.h_wrap_exit.*air\.film_floor = 10 nm"):
            check_pressure(problem)
    finally:
        problem.p.x.array[:] = saved


@pytest.mark.slow
def test_the_film_floor_enters_the_reynolds_coefficients(grooved):
    """air.film_floor (the problem's h_floor) is what the film sees where the tape rests on the
    asperities: from the converged state, Newton with the floor 4 times larger lifts the smallest
    pressure (the suction past the edge land's contact spot) by far more than it moves the
    traction ratio. On this coarse mesh the suction is weak (-1.202 -> -1.182 BWP, 1.7 %, against
    traction 0.41191 -> 0.41272, 0.2 %; the test read the first state's traction again until
    2026-12-25, so its change was 0); on the default mesh 10 -> 40 nm gave -8.9 -> -3.2 BWP against +1.75 % traction
    (README, Film floor; runs/recorded/film_floor_default.txt)."""
    from solver.nonlinear import SteadySolver
    scene, result, figures = grooved
    problem = result.problem
    saved = problem.u.x.array.copy()
    problem.c["h_floor"].value = 4 * scene.air.film_floor
    solver = SteadySolver(problem, rtol=scene.numerics.rtol)
    try:
        info = solver.solve("the floor times 4")
        # the summary of the new state (result.data is the snapshot of the first solve's)
        raised = summary(dataclasses.replace(result, data=metrics.owned_data(problem)))
    finally:
        solver.destroy()
        problem.c["h_floor"].value = scene.air.film_floor
        problem.u.x.array[:] = saved
        problem.sync()
    assert info.converged
    low, low4 = figures["air_overpressure_min_over_bwp"], raised["air_overpressure_min_over_bwp"]
    traction, traction4 = figures["traction_ratio"], raised["traction_ratio"]
    assert low < low4 < 0
    change = abs(traction4 / traction - 1)
    assert 0 < change < 0.1
    assert (low4 - low) / abs(low) > 5 * change


@pytest.mark.parametrize("edge_clearance, slope, width, seal", [
    (-20e-9, 30e-3, 110e-9 / 30e-3, 1e-6),  # sunk 20 nm into the land edge, 30 nm per um
    (5e-9, 10e-3, 8.5e-6, 0.5e-6),          # touching, the film below its floor
    (60e-9, 10e-3, 3e-6, 0.0),              # touching, the film above its floor
    (120e-9, 10e-3, 0.0, 0.0),              # clear of the land: no contact
])
def test_edge_contact_width_is_where_the_clearance_reaches_sigma(edge_clearance, slope, width, seal):
    """metrics.edge_contact on a column of nodes with h linear across the land: the clearance at
    the edge, the exact crossings of sigma = 90 nm (contact) and of the 10 nm film floor (seal),
    the edge cell (two node gaps), the nodes of the land's upper half and of other columns and
    lands left out."""
    from types import SimpleNamespace
    y0 = 1e-3
    s = np.array([0, 1, 2, 3.5, 5, 7, 9, 50, 100, 150]) * 1e-6
    h = edge_clearance + slope * s
    h[s > 100e-6] = -1.0  # the upper half: its edge is not this one
    x = np.full(s.size, 2e-3)
    data = SimpleNamespace(x=np.r_[x, x + 1e-4, x], y=np.r_[y0 + s, y0 + s, y0 + s],
                           h=np.r_[h, h - 1.0, h - 1.0], land=np.r_[np.zeros(s.size, int),
                                                                    np.zeros(s.size, int),
                                                                    np.ones(s.size, int)])
    problem = SimpleNamespace(domain=SimpleNamespace(comm=MPI.COMM_WORLD,
                                                     lands=[(0, y0, y0 + 200e-6), (1, y0, y0 + 200e-6)]),
                              scene=SimpleNamespace(contact=SimpleNamespace(engagement_height=90e-9),
                                                    air=SimpleNamespace(film_floor=10e-9),
                                                    numerics=SimpleNamespace(degree=2)))
    e = metrics.edge_contact(problem, data, 0, 2.01e-3)
    assert e.clearance_m == pytest.approx(edge_clearance)
    assert e.width_m == pytest.approx(width, rel=1e-12, abs=1e-18)
    assert e.seal_width_m == pytest.approx(seal, rel=1e-12, abs=1e-18)
    assert e.edge_cell_m == pytest.approx(2e-6)
    problem.scene.numerics.degree = 3  # three node gaps per cell (it took two whatever the degree)
    assert metrics.edge_contact(problem, data, 0, 2.01e-3).edge_cell_m == pytest.approx(3.5e-6)


@pytest.mark.parametrize("degree, y_um, largest", [
    (2, [0, 1, 2, 4, 6], 4e-6), (3, [0, 1, 2, 3, 5, 8, 9], 6e-6),
    (4, [0, 0.5, 1, 1.5, 2, 4, 6, 7, 10], 8e-6), (2, [0, 1], 0.0)])
def test_the_largest_cell_of_a_node_column_spans_degree_node_gaps(degree, y_um, largest):
    """metrics._largest_cell, what contact_pattern tells a line contact from a patch by: every
    degree-th node is a vertex, the nodes inside a cell need not be evenly spaced (dolfinx 0.9's
    GLL points at degree 3 and 4)."""
    assert metrics._largest_cell(np.array(y_um) * 1e-6, degree) == pytest.approx(largest)


@pytest.mark.slow
def test_edge_contact_of_the_solved_state(grooved):
    """On the coarse default scene the centre land at the wrap centre rests on its edge: the
    clearance there is the clearance field's, below sigma, and the field reaches sigma where the
    edge contact ends (the P2 field against the linear crossing: within 15 % of sigma)."""
    from solver.pipeline import _clearance_function, flying_point
    scene, result, _ = grooved
    t = result.domain.tags
    _, y_f = flying_point(result)
    land = next(k for k, (_, y0, y1) in enumerate(result.domain.lands) if y0 <= y_f <= y1)
    x_c = 0.5 * (t.wrap_start + t.wrap_end)
    e = metrics.edge_contact(result.problem, result.data, land, x_c)
    sigma = scene.contact.engagement_height
    assert e.clearance_m < sigma and 0 < e.width_m < e.edge_cell_m * 4
    assert (e.seal_width_m > 0) == (e.clearance_m < scene.air.film_floor) and e.seal_width_m < e.width_m
    y0 = result.domain.lands[land][1]
    xs = np.concatenate(MPI.COMM_WORLD.allgather(result.data.x))
    x_col = xs[np.argmin(np.abs(xs - x_c))]
    h = metrics.point_values(_clearance_function(result.problem),
                             np.array([[x_col, y0], [x_col, y0 + e.width_m]]))
    assert h[0] == pytest.approx(e.clearance_m, rel=1e-9, abs=1e-15)
    assert h[1] == pytest.approx(sigma, rel=0.15)
