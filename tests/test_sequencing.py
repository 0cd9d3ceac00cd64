"""Mesh sequencing (solver.sequencing): the exact transfer of Lagrange fields between tensor-product
meshes, when it applies, and a sequenced solve against the direct one; the dry contact on the
deflection alone against the mixed space."""
import numpy as np
import pytest
from dolfinx import fem
from mpi4py import MPI

from geometry import mesh_counts
from solver import continuation, sequencing
from solver.contact import PENALTY_DEPTHS
from solver.mesh import build_domain, geometry_params, wrap_exit_size
from solver.nonlinear import DRY_PREFIX, OutOfReach, SolverError, SteadySolver
from solver.pipeline import solve_steady, summary
from solver.problem import TapeProblem
from solver.refinement import mesh_sizes, scaled_sizes
from solver.scene import load_scene

# the default scene narrowed to 0.8 mm (one inner land) on a coarse mesh, its tension scaled
# (growth 1.3, the default until 2026-12-15: at the default 1.5 this coarse mesh's 50 um exit
# lands on a state below vacuum there, which the pipeline refuses)
NARROW = ["tape.width=0.8 mm", "operation.tension=0.0441 N", "numerics.h_land_edge=15 um",
          "numerics.h_land=40 um", "numerics.h_groove=100 um", "numerics.h_wrap_line=50 um",
          "numerics.h_wrap=500 um", "numerics.h_free=500 um", "numerics.growth=1.3"]
FINER = ["numerics.h_land_edge=10 um", "numerics.h_wrap_line=30 um", "numerics.h_wrap=300 um",
         "numerics.h_free=300 um"]


def _problem(overrides):
    scene = load_scene(None, NARROW + overrides)
    return TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)


def _poly(x, k):
    """A polynomial of degree k in x and in y separately (in the Q_k space), x in metres."""
    s, t = x[0] / 7.1e-3, x[1] / 0.8e-3
    return (1 + s + 2 * t) ** k * (1.5 - s * t) ** 0 + s**k * t**k - 3 * (s * t) ** (k - 1)


@pytest.mark.parametrize("degree", [2, 3])
def test_transfer_is_exact_for_tensor_polynomials(degree):
    """Q_k fields on one mesh, evaluated at another mesh's dofs: exact to round-off for a
    polynomial of degree k in x and y (also across ranks, whose partitions differ)."""
    extra = [f"numerics.degree={degree}", f"numerics.pressure_degree={degree}"]
    coarse, fine = _problem(extra), _problem(extra + FINER)
    for space, dofs in ((coarse.V, coarse.w_map), (coarse.Q, coarse.p_map)):
        f = fem.Function(space)
        f.interpolate(lambda x: _poly(x, degree))
        coarse.u.x.array[dofs] = f.x.array
    sequencing.transfer(coarse, fine)
    for space, part in ((fine.V, fine.w), (fine.Q, fine.p)):
        exact = _poly(space.tabulate_dof_coordinates().T, degree)
        err = MPI.COMM_WORLD.allreduce(float(np.abs(part.x.array - exact).max()), op=MPI.MAX)
        assert err < 1e-10 * np.abs(exact).max()


def test_node_lines_a_rounding_error_apart_are_one_line():
    """Coordinates one ulp apart across a 1e-12 m rounding boundary (2.5000000005 mm: the
    rounding to 12 digits, until 2026-12-22, made two lines of them and refused the transfer of
    (500, 300) um at 0.707 of the default sizes) are one line; lines 50 nm apart stay two."""
    a = 2.5000000005e-3
    t = np.array([np.nextafter(a, 0), 1e-3, a, np.nextafter(a, 1), 1e-3 + 5e-8, 0.0])
    lines, index = sequencing._lines(t)
    np.testing.assert_allclose(lines, [0.0, 1e-3, 1e-3 + 5e-8, a], rtol=1e-15, atol=0)
    assert index.tolist() == [3, 1, 3, 3, 2, 0]


def test_transfer_of_a_coarser_degree_is_refused():
    coarse = _problem([])
    with pytest.raises(ValueError, match="not a degree-3 Lagrange field"):
        sequencing.TensorField(MPI.COMM_WORLD, coarse.V, coarse.w.x.array, coarse.domain.tags.x_nodes,
                               coarse.domain.tags.y_nodes, 3)


@pytest.mark.parametrize("overrides, expected", [
    ([], True),                                              # the default scene: 3e4 cells
    (["numerics.coarse_mesh=off"], False),
    (["operation.tape_speed=0 m/s"], True),                  # dry: no wrap exit to resolve
    # auto: doubled, 100 um exit cells, 2.4 per foil-bearing exit length (the previous default
    # mesh); the coarse level's are 54 um instead (COARSE_EXIT_CELLS)
    (["numerics.h_land_edge=10 um", "numerics.h_wrap_line=50 um"], True),
    # auto: the scene's own 100 um exit cells, 2.4 per exit length, are the coarse level's too
    (["numerics.h_wrap_line=100 um"], False),
    (["numerics.h_land_edge=10 um", "numerics.h_wrap_line=50 um", "numerics.coarse_mesh=on"], True),
    (NARROW, False),                                         # auto: too few cells
    (NARROW + ["numerics.coarse_mesh=on"], True),
    (["contact.model=rigid", "numerics.rigid_vi=true", "operation.tape_speed=0 m/s"], False),
    # doubled, the land edge cells would not fit a 30 um land
    (["roller.land_width=30 um", "numerics.h_land_edge=10 um", "numerics.coarse_mesh=on"], False),
])
def test_when_it_applies(overrides, expected):
    assert sequencing.applies(load_scene(None, overrides)) == expected


@pytest.mark.parametrize("growth", [1.3, 1.5, 2.0])
def test_coarse_level_doubles_the_sizes_and_steepens_the_grading(growth):
    """Every mesh size doubled, the growth raised to COARSE_GROWTH (never lowered), and far
    fewer node lines across the width than the sizes alone would give."""
    scene = load_scene(None, [f"numerics.growth={growth}"])
    coarse = sequencing.coarse_scene(scene)
    for key, size in mesh_sizes(scene.numerics).items():
        assert getattr(coarse.numerics, key) == pytest.approx(sequencing.COARSE_FACTOR * size)
    assert coarse.numerics.growth == max(growth, sequencing.COARSE_GROWTH)
    sizes_only = load_scene(None, [f"numerics.growth={growth}"]
                            + scaled_sizes(scene.numerics, sequencing.COARSE_FACTOR))
    lines = [mesh_counts(geometry_params(s))[1] for s in (scene, sizes_only, coarse)]
    assert lines[2] <= lines[1] < lines[0]
    if growth < sequencing.COARSE_GROWTH:
        assert lines[2] < 0.85 * lines[1]


@pytest.mark.parametrize("overrides, cells", [
    ([], 244.1 / (2 * 25)),                                  # the default: doubled, 4.9 per length
    (["operation.tension=1 N"], 216.7 / (2 * 25)),           # doubled, 4.3 (>= EXIT_CELLS)
    (["numerics.h_wrap_line=35.35 um"], sequencing.COARSE_EXIT_CELLS),  # doubled, 3.5: capped
    (["operation.tape_speed=1 m/s"], sequencing.COARSE_EXIT_CELLS),     # 134 um long: capped
    # 106 um long: the scene's own 40 um, not the cap's 23.6 um
    (["operation.tape_speed=0.5 m/s", "numerics.h_wrap_line=40 um"], 106.6 / 40),
])
def test_coarse_wrap_exit_doubles_unless_that_leaves_too_few_cells(overrides, cells):
    """The coarse level's cells along the wrap exit's length sqrt(2 R h0): the scene's doubled,
    unless fewer than EXIT_CELLS, then COARSE_EXIT_CELLS of them, never finer than the scene's."""
    scene = load_scene(None, overrides)
    coarse = sequencing.coarse_scene(scene)
    length = sequencing.exit_length(scene)
    assert length / wrap_exit_size(coarse) == pytest.approx(cells, rel=2e-3)
    assert wrap_exit_size(scene) <= wrap_exit_size(coarse) <= 2 * wrap_exit_size(scene)


@pytest.mark.parametrize("growth_x", [None, 1.2, 2.0])
def test_coarse_level_steepens_an_x_grading_too(growth_x):
    """numerics.growth_x, where set, is raised to COARSE_GROWTH like growth; unset, it stays
    unset (x grades at the coarse growth)."""
    scene = load_scene(None, [f"numerics.growth_x={growth_x}"] if growth_x else [])
    coarse = sequencing.coarse_scene(scene)
    assert coarse.numerics.growth_x == (None if growth_x is None
                                        else max(growth_x, sequencing.COARSE_GROWTH))
    assert geometry_params(coarse).growth_x == sequencing.COARSE_GROWTH


def test_dry_contact_is_solved_on_the_deflection_alone(monkeypatch):
    """continuation.dry on a problem with air solves the deflection alone (LDL^T, prefix dry_)
    and gives the mixed (w, p) solve's state: w to solver tolerance, the ambient pressure."""
    factorisations = {}
    destroy = SteadySolver.destroy

    def seen(solver):  # the inner solve's factorisation, before the solver is gone
        inner = solver.snes.getKSP().getPC().getPythonContext().ksp
        factorisations[solver.prefix] = inner.getPC().getType()
        destroy(solver)
    monkeypatch.setattr(SteadySolver, "destroy", seen)
    scene = load_scene(None, NARROW)
    domain = build_domain(geometry_params(scene), MPI.COMM_WORLD)  # one mesh: the same dof layout
    mixed, lean = TapeProblem(domain, scene), TapeProblem(domain, scene)
    for problem in (mixed, lean):
        problem.initial_guess()
        problem.set_speed(0.0)
    solver = SteadySolver(mixed, rtol=1e-10)
    try:
        solver.solve("dry contact on the mixed space")
    finally:
        solver.destroy()
    continuation.dry(lean, lean.scene.numerics, final=True)
    assert lean.deflection_problem().with_air is False
    comm = MPI.COMM_WORLD
    scale = comm.allreduce(float(np.abs(mixed.w.x.array).max()), op=MPI.MAX)
    dw = comm.allreduce(float(np.abs(lean.w.x.array - mixed.w.x.array).max()), op=MPI.MAX)
    dp = comm.allreduce(float(np.abs(mixed.p.x.array).max() + np.abs(lean.p.x.array).max()), op=MPI.MAX)
    assert dw < 1e-8 * scale and dp < 1e-12
    assert factorisations[DRY_PREFIX] == "cholesky"


def test_rigid_contact_goes_on_at_the_penalty_depth_its_dry_stage_reached():
    """contact.model = "rigid" with air: continuation.dry continues the penalty law to its
    stiffest depth on the deflection alone, and the problem with air goes on at that depth, at
    an equilibrium of its own law. It used to keep the softest depth (90 nm), so the speed path
    of the direct path ran the rigid model at 100 times the penetration (on the default scene's
    coarse test mesh: traction 0.4112 against 0.4312, penetration 136 against 84 nm)."""
    problem = _problem(["contact.model=rigid"])
    problem.initial_guess()
    problem.set_speed(0.0)
    solver = SteadySolver(problem)
    try:
        start = solver.residual_norm()
        continuation.dry(problem, problem.scene.numerics, final=True)
        assert problem.c["delta"].value == PENALTY_DEPTHS[-1]
        assert solver.residual_norm() < 1e-8 * start
    finally:
        solver.destroy()


@pytest.fixture(scope="module")
def direct():
    return summary(solve_steady(load_scene(None, NARROW + ["numerics.coarse_mesh=off"]), MPI.COMM_WORLD))


@pytest.mark.slow
def test_sequenced_solve_is_the_direct_solve(direct):
    """The same state to solver tolerance, in fewer Newton iterations on the scene's mesh."""
    seq = summary(solve_steady(load_scene(None, NARROW + ["numerics.coarse_mesh=on"]), MPI.COMM_WORLD))
    assert seq["converged"] and seq["solver"]["coarse_mesh_newton_iterations"] > 0
    fine_its = seq["solver"]["newton_iterations"] - seq["solver"]["coarse_mesh_newton_iterations"]
    assert fine_its < direct["solver"]["newton_iterations"] / 2
    for key in ("traction_ratio", "flying_height_m", "air_overpressure_over_bwp_centre"):
        assert seq[key] == pytest.approx(direct[key], rel=1e-6), key
    assert seq["force_balance_residual"] < 1e-6


@pytest.mark.slow
def test_failed_finish_falls_back_to_the_direct_solve(direct, monkeypatch, capsys):
    def fail(problem, scene):
        raise SolverError("steady solve on the scene's mesh did not converge (test).")
    monkeypatch.setattr(sequencing, "_finish", fail)
    seq = summary(solve_steady(load_scene(None, NARROW + ["numerics.coarse_mesh=on"]), MPI.COMM_WORLD))
    assert seq["solver"]["coarse_mesh_newton_iterations"] == 0
    assert seq["traction_ratio"] == pytest.approx(direct["traction_ratio"], rel=1e-9)
    if MPI.COMM_WORLD.rank == 0:
        out = capsys.readouterr().out
        assert ("mesh sequencing, on the scene's mesh: steady solve on the scene's mesh did not "
                "converge (test). Solving on the scene's mesh from rest instead") in out
        assert "Try" not in out  # the coarse path's advice is not the user's to follow


@pytest.mark.parametrize("floor_nm, coarse_nm", [(2.5, 10.0), (10.0, 10.0), (40.0, 40.0)])
def test_coarse_level_runs_a_thin_film_floor_at_the_path_start(floor_nm, coarse_nm):
    """A film floor below continuation.FLOOR_START is FLOOR_START on the coarse level (the floor
    comes down on the scene's mesh); one at or above it is the scene's."""
    scene = load_scene(None, [f"air.film_floor={floor_nm} nm"])
    assert sequencing.coarse_scene(scene).air.film_floor == pytest.approx(coarse_nm * 1e-9)


@pytest.mark.slow
def test_thin_film_floor_comes_down_on_the_scene_mesh():
    """A sequenced solve at a 2.5 nm floor: the coarse level at FLOOR_START, Newton on the
    scene's mesh there, then the floor's path down on it in two halvings; the same state as the
    direct path (which takes the floor down after its own speed path) to solver tolerance."""
    thin = ["air.film_floor=2.5 nm"]
    runs = {mode: summary(solve_steady(load_scene(None, NARROW + thin + [f"numerics.coarse_mesh={mode}"]),
                                       MPI.COMM_WORLD)) for mode in ("on", "off")}
    seq, direct = runs["on"], runs["off"]
    assert seq["converged"] and seq["solver"]["coarse_mesh_newton_iterations"] > 0
    assert seq["solver"]["continuation_steps"] >= 2 + 2  # the speed path's, then two halvings
    for key in ("traction_ratio", "flying_height_m", "air_overpressure_over_bwp_centre"):
        assert seq[key] == pytest.approx(direct[key], rel=1e-6), key


def test_out_of_reach_on_the_coarse_mesh_is_not_retried(monkeypatch, capsys):
    """The soft-asperity path's give-up is final: the direct path on the finer mesh reaches less
    far (full-width P0 = 100 Pa: 5.5 kPa coarse, 54 kPa direct), so no fallback runs."""
    def give_up(problem, scene, **_):
        raise OutOfReach("compliance continuation at full speed stopped at P0 = 5527 Pa (test).")
    monkeypatch.setattr(continuation, "solve", give_up)
    scene = load_scene(None, NARROW + ["numerics.coarse_mesh=on"])
    with pytest.raises(OutOfReach, match=r"^on the coarse mesh of the mesh sequencing: .*5527 Pa"):
        solve_steady(scene, MPI.COMM_WORLD)
    assert "from rest instead" not in capsys.readouterr().out
