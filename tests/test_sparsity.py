"""solver.sparsity: the Jacobian's matrix holds every coupling the tape's forms fill (the whole
Jacobian assembles into it to the same values as into dolfinx's pattern) and not the pressure's
couplings across interior facets, which no form fills."""
import pytest
import ufl
from coarse import COARSE
from dolfinx import fem
from dolfinx.fem import petsc as fem_petsc
from mpi4py import MPI
from petsc4py import PETSc

from solver.mesh import build_domain, geometry_params
from solver.problem import TapeProblem
from solver.scene import load_scene
from solver.sparsity import jacobian_matrix

GLOBAL = PETSc.Mat.InfoType.GLOBAL_SUM


def _problem(extra):
    scene = load_scene(None, COARSE + extra)
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    problem.set_speed(1.0 if problem.with_air else 0.0)
    return problem


@pytest.mark.parametrize("extra", [[], ["numerics.pressure_degree=1"], ["operation.tape_speed=0 m/s"]],
                         ids=["with air", "pressure Q1", "dry"])
def test_whole_jacobian_fits_with_the_same_values(extra):
    """The whole Jacobian (bending, facet terms and all) assembled into jacobian_matrix equals
    it assembled into dolfinx's own pattern. With air the pattern is smaller (the pressure's
    facet couplings are absent); without air it is dolfinx's."""
    problem = _problem(extra)
    whole = fem.form(ufl.derivative(problem.residual_ufl, problem.u, ufl.TrialFunction(problem.W)))
    assert _difference(problem, whole, smaller=problem.with_air) <= 1e-14


def test_transient_jacobian_fits_with_the_same_values():
    """The same for the transient solver's Jacobian, its rate terms included (nonzero shifts)."""
    from solver.transient import TransientSolver
    problem = _problem([])
    solver = TransientSolver(problem, problem.scene.transient, prefix="sparsity_test_")
    from test_jacobian_split import whole_transient_jacobian
    solver.shift_v.value, solver.shift_a.value = 1e4, 1e8
    assert _difference(problem, whole_transient_jacobian(problem, solver), smaller=True) <= 1e-14
    solver.destroy()


def _difference(problem, form, smaller: bool = False) -> float:
    """|J - J_ours| / |J| of ``form`` assembled into dolfinx's pattern (J) and into
    jacobian_matrix; ``smaller``: also assert that the latter holds fewer entries."""
    ours, reference = jacobian_matrix(problem), fem_petsc.create_matrix(form)
    for A in (ours, reference):
        A.zeroEntries()
        fem_petsc.assemble_matrix(A, form, problem.bcs)
        A.assemble()
    if smaller:
        assert _entries(ours) < 0.8 * _entries(reference)
    else:
        assert _entries(ours) == _entries(reference)
    norm = reference.norm()
    reference.axpy(-1.0, ours)
    return reference.norm() / norm

def _entries(A) -> int:
    return int(A.getInfo(GLOBAL)["nz_used"])


def test_structure_is_kept_when_an_assembly_leaves_it_zero():
    """The bending part alone fills the deflection's entries only: the rest of the structure
    must stay (the state part fills it at every Newton step)."""
    problem = _problem([])
    A = jacobian_matrix(problem)
    size = _entries(A)
    fem_petsc.assemble_matrix(A, problem.jacobian_bending, problem.bcs, diagonal=0.0)
    A.assemble()
    assert _entries(A) == size
    fem_petsc.assemble_matrix(A, problem.jacobian_state, problem.bcs)  # no new entry needed
    A.assemble()
    assert _entries(A) == size


@pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="on several ranks the entries sent to another "
                    "rank are refused loudly there, at assembly, and on that rank alone")
def test_a_pressure_coupling_across_facets_is_caught_by_the_comparison():
    """A form that does couple the pressure across interior facets (the jump of its normal
    derivative, as the plate's C0 interior penalty has for w) does not fit: its values outside
    the pattern are lost (PETSc refuses them, dolfinx's release assemblers do not say so), and
    the comparison of the tests above sees it. It is what guards the pattern."""
    problem = _problem([])
    _, q = ufl.TestFunctions(problem.W)
    _, dp = ufl.TrialFunctions(problem.W)
    n = ufl.FacetNormal(problem.domain.mesh)
    jump = fem.form(ufl.jump(ufl.grad(dp), n) * ufl.jump(ufl.grad(q), n) * ufl.dS)
    assert _difference(problem, jump, smaller=True) > 0.1
