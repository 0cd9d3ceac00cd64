"""SteadySolver assembles the plate's bending Jacobian once and adds it to the rest at every
Newton step: the sum must be the Jacobian of the whole residual, with its quadrature."""
import pytest
import ufl
from coarse import COARSE
from dolfinx import fem
from dolfinx.fem import petsc as fem_petsc
from mpi4py import MPI

from solver import compat
from solver.mesh import build_domain, geometry_params
from solver.nonlinear import SteadySolver
from solver.problem import TapeProblem, _estimated_degrees, _quadrature_degrees
from solver.scene import load_scene


@pytest.mark.parametrize("extra", [[], ["operation.tape_speed=0 m/s"], ["numerics.degree=3"],
                                   ["operation.tension=0.3 N"]],
                         ids=["with air", "dry", "deflection Q3", "retargeted tension"])
def test_jacobian_in_parts_is_the_whole_jacobian(extra):
    """|J_bending + J_state - J| / |J| at round-off, also after a retarget (the bending part's
    constant 1/BWP changes, so the cached bending matrix must be assembled again)."""
    retarget = extra == ["operation.tension=0.3 N"]
    scene = load_scene(None, COARSE + ([] if retarget else extra))
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    solver = SteadySolver(problem)
    try:
        x = solver.x
        compat.petsc_vec(problem.u).copy(x)
        solver._J(solver.snes, x, solver.A, solver.A)
        if retarget:
            problem.retarget(load_scene(None, COARSE + extra))
            solver._J(solver.snes, x, solver.A, solver.A)
        whole = fem.form(ufl.derivative(problem.residual_ufl, problem.u,
                                        ufl.TrialFunction(problem.W)))
        assert _relative_difference(whole, problem.bcs, solver.A) <= 1e-12
    finally:
        solver.destroy()


def _ffcx_degrees(form) -> dict:
    """The estimated degrees of ``form``'s integrals after UFL's whole pipeline, as FFCx runs
    it (pullbacks, integral scaling, geometry lowering, restrictions)."""
    from ufl.algorithms import compute_form_data
    data = compute_form_data(form, do_apply_function_pullbacks=True, do_apply_integral_scaling=True,
                             do_apply_geometry_lowering=True, do_apply_restrictions=True,
                             do_estimate_degrees=True)
    return _estimated_degrees(data)


@pytest.mark.parametrize("extra", [[], ["operation.tape_speed=0 m/s"], ["numerics.degree=3"],
                                   ["air.slip=none", "air.compressible=false"]],
                         ids=["with air", "dry", "deflection Q3", "incompressible, no slip"])
def test_quadrature_degrees_are_ffcx_degrees(extra):
    """The shortened pipeline of _quadrature_degrees gives the whole pipeline's degrees for
    every integral of the Jacobian (the integral scaling, which it keeps, raises them by the
    quadrilateral's det J: without it they come out 2 lower)."""
    scene = load_scene(None, COARSE + extra)
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    J = ufl.derivative(problem.residual_ufl, problem.u, ufl.TrialFunction(problem.W))
    degrees = _quadrature_degrees(J)
    assert degrees and degrees == _ffcx_degrees(J)


def _relative_difference(form, bcs, A) -> float:
    """|J - A| / |J| of ``form`` assembled (with ``bcs``) into its own matrix J."""
    J = fem_petsc.create_matrix(form)
    fem_petsc.assemble_matrix(J, form, bcs)
    J.assemble()
    norm = J.norm()
    J.axpy(-1.0, A)
    return J.norm() / norm


def whole_transient_jacobian(problem, solver):
    """The whole transient Jacobian form of ``solver`` (a TransientSolver), rate terms at its
    shifts: what its two parts must add up to."""
    du = ufl.TrialFunction(problem.W)
    residual = problem.transient_residual(solver.u_t, solver.u_tt)
    return fem.form(ufl.derivative(residual, problem.u, du)
                    + solver.shift_v * ufl.derivative(residual, solver.u_t, du)
                    + solver.shift_a * ufl.derivative(residual, solver.u_tt, du))


@pytest.mark.parametrize("extra", [[], ["operation.tape_speed=0 m/s"]], ids=["with air", "dry"])
def test_transient_jacobian_in_parts_is_the_whole_jacobian(extra):
    """The transient solver's Jacobian (the bending part assembled once, plus the rest with
    the rate terms at nonzero shifts) equals the whole transient Jacobian, also after a
    constant of the bending part changed (the cached bending matrix is assembled again)."""
    from solver.transient import TransientSolver
    scene = load_scene(None, COARSE + extra)
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    solver = TransientSolver(problem, scene.transient, prefix="split_test_")
    x = solver.X
    compat.petsc_vec(problem.u).copy(x)
    whole = whole_transient_jacobian(problem, solver)
    for stiffer in (1.0, 1.3):
        problem.c["D"].value *= stiffer
        solver._jacobian(solver.ts, 0.0, x, solver.V, solver.V, 1e4, 1e8, solver.A, solver.A)
        assert _relative_difference(whole, problem.bcs, solver.A) <= 1e-12
    solver.destroy()
