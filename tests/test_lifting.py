"""The residual's lifting of the Dirichlet values (solver.nonlinear.lift) is skipped only where
it is zero: a state that takes the boundary values gives the residual with the lifting, and one
that does not still gets it."""
import numpy as np
import pytest
from coarse import COARSE
from dolfinx.fem import petsc as fem_petsc
from mpi4py import MPI
from petsc4py import PETSc

from solver import compat
from solver.mesh import build_domain, geometry_params
from solver.nonlinear import SteadySolver
from solver.problem import TapeProblem
from solver.scene import load_scene


def _lifted_residual(problem, x):
    """The residual with the lifting always applied (the dolfinx demos' Newton residual)."""
    b = fem_petsc.create_vector(problem.residual)
    fem_petsc.assemble_vector(b, problem.residual)
    for a in (problem.jacobian_state, problem.jacobian_bending):
        fem_petsc.apply_lifting(b, [a], [problem.bcs], [x], -1.0)
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    fem_petsc.set_bc(b, problem.bcs, x, -1.0)
    return b


@pytest.mark.parametrize("honours_bcs", [True, False], ids=["state takes the BCs", "it does not"])
def test_residual_equals_the_lifted_one(honours_bcs):
    scene = load_scene(None, COARSE)
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    solver = SteadySolver(problem, prefix="lifting_test_")
    x = solver.x
    compat.petsc_vec(problem.u).copy(x)
    on_bc = x.duplicate()
    ones = x.duplicate()
    ones.set(1.0)
    fem_petsc.set_bc(on_bc, problem.bcs, ones, -1.0)  # 1 on the Dirichlet rows (g = 0), else 0
    n_bc = MPI.COMM_WORLD.allreduce(int(on_bc.array_r.sum()), op=MPI.SUM)
    assert n_bc > 0
    rng = np.random.default_rng(MPI.COMM_WORLD.rank)
    noise = 1e-3 * rng.standard_normal(x.getLocalSize())
    mask = on_bc.array_r > 0.5
    x.array[~mask] += noise[~mask]  # a state away from the initial guess, BCs kept
    if not honours_bcs:
        x.array[mask] += 1e-3 * np.abs(noise[mask])  # off its boundary values
    x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
    b = solver.b
    solver._F(solver.snes, x, b)
    ref = _lifted_residual(problem, x)
    scale = ref.norm()
    ref.axpy(-1.0, b)
    assert ref.norm() <= 1e-13 * scale
    if not honours_bcs:  # the lifting is not zero here: skipping it would have shown
        plain = fem_petsc.create_vector(problem.residual)
        fem_petsc.assemble_vector(plain, problem.residual)
        plain.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem_petsc.set_bc(plain, problem.bcs, x, -1.0)
        plain.axpy(-1.0, b)
        assert plain.norm() > 1e-8 * scale
    solver.destroy()
