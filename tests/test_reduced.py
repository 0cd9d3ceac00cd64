"""solver.reduced.DropDiagonalRows, the steady solvers' default preconditioner: the same
solution as LU on the whole matrix, and an inner failure that the solver's error names."""
import pytest
from coarse import COARSE
from mpi4py import MPI
from petsc4py import PETSc

from solver import compat
from solver.mesh import build_domain, geometry_params
from solver.nonlinear import SolverError, SteadySolver
from solver.problem import TapeProblem
from solver.reduced import diagonal_only_rows
from solver.scene import load_scene


def _problem(extra=()):
    scene = load_scene(None, COARSE + list(extra))
    problem = TapeProblem(build_domain(geometry_params(scene), MPI.COMM_WORLD), scene)
    problem.initial_guess()
    return problem


def _ksp(A, prefix, options):
    for key, value in options.items():
        PETSc.Options()[prefix + key] = value
    ksp = PETSc.KSP().create(A.comm)
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(A)
    ksp.setFromOptions()
    return ksp


@pytest.mark.parametrize("extra", [[], ["operation.tape_speed=0 m/s"]], ids=["with air", "dry"])
def test_same_solution_as_lu_on_the_whole_matrix(extra):
    problem = _problem(extra)
    solver = SteadySolver(problem, prefix="reduced_test_")
    compat.petsc_vec(problem.u).copy(solver.x)
    solver._J(solver.snes, solver.x, solver.A, solver.A)
    A = solver.A
    dropped = MPI.COMM_WORLD.allreduce(len(diagonal_only_rows(A)))
    assert 0 < dropped < A.getSize()[0]
    b = A.createVecLeft()
    b.setRandom()
    ys = []
    for prefix, options in (("whole_", {"ksp_type": "preonly", "pc_type": "lu",
                                        "pc_factor_mat_solver_type": "mumps"}),
                            ("dropped_", {"ksp_type": "preonly", "pc_type": "python",
                                          "pc_python_type": "solver.reduced.DropDiagonalRows",
                                          "reduced_ksp_type": "preonly", "reduced_pc_type": "lu",
                                          "reduced_pc_factor_mat_solver_type": "mumps"})):
        ksp = _ksp(A, prefix, options)
        y = b.duplicate()
        for _ in range(2):  # a second factorisation on the same pattern (a later Newton step)
            A.scale(2.0)
            b.scale(2.0)
            ksp.setOperators(A)
            ksp.solve(b, y)
        ys.append(y)
        ksp.destroy()
    ys[1].axpy(-1.0, ys[0])
    assert ys[1].norm() <= 1e-8 * ys[0].norm()
    solver.destroy()


def test_inner_failure_is_named():
    problem = _problem()
    for key, value in {"reduced_ksp_type": "gmres", "reduced_ksp_max_it": 1,
                       "reduced_pc_type": "none"}.items():
        PETSc.Options()["failing_test_" + key] = value
    solver = SteadySolver(problem, prefix="failing_test_")
    with pytest.raises(SolverError, match=r"linear solve failed first: KSP reason -3 \(DIVERGED_(MAX_IT|ITS)\)"):
        solver.solve("test solve")
    solver.destroy()


def test_mumps_error_is_named():
    """MUMPS's own error code reaches the message: ICNTL(23) = 1 MB of working memory is too
    little for the factorisation (INFOG(1) = -19)."""
    problem = _problem()
    PETSc.Options()["mumps_error_test_reduced_mat_mumps_icntl_23"] = 1
    solver = SteadySolver(problem, prefix="mumps_error_test_")
    with pytest.raises(SolverError, match=r"under -mumps_error_test_reduced_ \(MUMPS INFOG\(1\) = -19, INFOG\(2\) = \d+\)"):
        solver.solve("test solve")
    solver.destroy()


def test_workspace_error_is_retried_with_a_larger_margin():
    """A workspace that MUMPS finds too small (INFOG(1) = -9, forced here by a negative
    ICNTL(14)) is factorised again with ICNTL(14) raised, and the solve goes on to converge."""
    problem = _problem(["operation.tape_speed=0 m/s"])
    prefix = "workspace_test_"
    PETSc.Options()[prefix + "reduced_mat_mumps_icntl_14"] = -100
    solver = SteadySolver(problem, prefix=prefix, symmetric=True)
    info = solver.solve("test solve")
    context = solver._reduced()
    assert info.converged and context.retries == 1
    assert PETSc.Options().getInt(prefix + "reduced_mat_mumps_icntl_14") == 100
    assert context.ksp.getPC().getFactorMatrix().getMumpsIcntl(14) == 100
    solver.destroy()  # the next solver under the prefix starts from the margin given, not 100
    assert PETSc.Options().getInt(prefix + "reduced_mat_mumps_icntl_14") == -100
    PETSc.Options().delValue(prefix + "reduced_mat_mumps_icntl_14")


def test_a_raised_margin_that_was_not_given_is_taken_out_again():
    """A workspace retry on a prefix with no ICNTL(14) given: destroy takes the raised value out
    of the options database (the next solver there starts from MUMPS's own margin), also where
    another solver under the prefix took it out first."""
    from solver.reduced import DropDiagonalRows
    key = "no_margin_test_reduced_mat_mumps_icntl_14"
    for taken_out_first in (False, True):
        context = DropDiagonalRows()
        context.margin_given = (key, None)  # what _more_workspace records when nothing was given
        PETSc.Options()[key] = 100
        if taken_out_first:
            PETSc.Options().delValue(key)
        context.destroy(None)
        assert not PETSc.Options().hasName(key)


def test_diagonal_only_rows_by_value():
    """Rows kept: any nonzero value off the diagonal, however small. Dropped: only the diagonal
    is nonzero, explicit zeros off it included (what dolfinx leaves in a Dirichlet row's
    pattern). The matrix itself is left as it was."""
    comm = MPI.COMM_WORLD
    n_local = 6
    A = PETSc.Mat().createAIJ(((n_local, None), (n_local, None)), nnz=3, comm=comm)
    A.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)
    r0, _ = A.getOwnershipRange()
    n = A.getSize()[0]
    A.setValue(r0, r0, 1.0)                                   # diagonal only: dropped
    A.setValue(r0 + 1, r0 + 1, 2.0)
    A.setValue(r0 + 1, (r0 + 2) % n, 0.0)                     # explicit zero: dropped
    A.setValue(r0 + 2, r0 + 2, 3.0)
    A.setValue(r0 + 2, (r0 + n_local) % n, -1.0)              # coupled (off-rank on 2 ranks)
    A.setValue(r0 + 3, r0, 4.0)                               # no diagonal, coupled: kept
    A.setValue(r0 + 4, r0 + 4, 1e10)
    A.setValue(r0 + 4, r0 + 5, 1e-300)                        # tiny but nonzero: kept
    A.setValue(r0 + 5, r0 + 5, 0.0)
    A.setValue(r0 + 5, (r0 + n_local + 1) % n, 5.0)           # zero diagonal, coupled: kept
    A.assemble()
    before = A.getValuesCSR()
    assert list(diagonal_only_rows(A)) == [0, 1]
    after = A.getValuesCSR()
    assert all((x == y).all() for x, y in zip(before, after))
    A.destroy()
