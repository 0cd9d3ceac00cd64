"""Manufactured solution for the shell operator: observed convergence rates of the C0-IP plate.

Unit square, simple supports at x = 0, 1 (w = 0), FREE edges at y = 0, 1 where the exact
solution's edge moment and Kirchhoff shear are applied as loads, so the natural free-edge
conditions of the Kirchhoff form are exercised too. Operator: D lap^2 w + Ds w - T w_xx.
"""
import numpy as np
import pytest
import ufl
from dolfinx import fem, mesh
from dolfinx.fem.petsc import LinearProblem
from mpi4py import MPI

from solver import compat
from solver.shell import bending_form, membrane_form, moment

D, NU, DS, TENSION = 1.0, 0.3, 50.0, 10.0


def exact(x):
    return ufl.sin(ufl.pi * x[0]) * (ufl.cos(1.3 * x[1]) + x[1] ** 3)


def solve(n_cells: int, degree: int, skew: float = 1.0):
    domain = mesh.create_rectangle(MPI.COMM_WORLD, [np.zeros(2), np.array([1.0, skew])],
                                   [n_cells, n_cells], mesh.CellType.quadrilateral)
    V = compat.functionspace(domain, "Lagrange", degree)
    x = ufl.SpatialCoordinate(domain)
    n = ufl.FacetNormal(domain)
    t = ufl.as_vector((-n[1], n[0]))
    w_ex = exact(x)
    M = moment(w_ex, D, NU)
    f = ufl.div(ufl.div(M)) + DS * w_ex - TENSION * w_ex.dx(0).dx(0)
    m_nn = ufl.dot(ufl.dot(M, n), n)
    v_n = ufl.dot(ufl.div(M), n) + ufl.dot(ufl.grad(ufl.dot(ufl.dot(M, n), t)), t)

    facets = mesh.locate_entities_boundary(domain, 1, lambda p: np.isclose(p[0], 0) | np.isclose(p[0], 1))
    free = mesh.locate_entities_boundary(domain, 1, lambda p: np.isclose(p[1], 0) | np.isclose(p[1], skew))
    ft = mesh.meshtags(domain, 1, np.sort(free), np.full(len(free), 7, dtype=np.int32))
    ds = ufl.Measure("ds", domain=domain, subdomain_data=ft)
    bc = fem.dirichletbc(np.float64(0), fem.locate_dofs_topological(V, 1, facets), V)

    w, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    J = ufl.Jacobian(domain)
    hx, hy = abs(J[0, 0]) + abs(J[0, 1]), abs(J[1, 0]) + abs(J[1, 1])
    dx, dS = ufl.dx(domain=domain), ufl.dS(domain=domain)
    alpha = 8.0 * degree * (degree - 1) / 2
    a = bending_form(w, v, D, NU, alpha, n, hx, hy, dx, dS) + membrane_form(w, v, DS, TENSION, dx)
    L = f * v * dx + (m_nn * ufl.dot(ufl.grad(v), n) - v_n * v) * ds(7)
    problem = LinearProblem(a, L, bcs=[bc], petsc_options={"ksp_type": "preonly", "pc_type": "lu",
                                                            "pc_factor_mat_solver_type": "mumps"})
    wh = problem.solve()
    err_l2 = fem.form((wh - w_ex) ** 2 * ufl.dx(metadata={"quadrature_degree": 2 * degree + 4}))
    err_h1 = fem.form(ufl.inner(ufl.grad(wh - w_ex), ufl.grad(wh - w_ex))
                      * ufl.dx(metadata={"quadrature_degree": 2 * degree + 4}))
    comm = domain.comm
    return tuple(np.sqrt(comm.allreduce(fem.assemble_scalar(e), op=MPI.SUM)) for e in (err_l2, err_h1))


def rates(errors):
    return [np.log2(e0 / e1) for e0, e1 in zip(errors[:-1], errors[1:])]


@pytest.mark.parametrize("degree, l2_rate, h1_rate", [(2, 1.85, 1.85), (3, 3.7, 2.8)])
def test_plate_convergence_rate(degree, l2_rate, h1_rate):
    """Q2 C0-IP converges at order 2 in L2 and H1 (sub-optimal in L2, as known); Q3 at 4 and 3."""
    results = [solve(n, degree) for n in (4, 8, 16)]
    l2, h1 = zip(*results)
    assert min(rates(l2)) > l2_rate, (l2, rates(l2))
    assert min(rates(h1)) > h1_rate, (h1, rates(h1))
    assert l2[-1] < 1e-3


def test_plate_anisotropic_cells():
    """Stretched cells (aspect ratio 4) still converge: the penalty uses the facet-normal size."""
    l2 = [solve(n, 2, skew=0.25)[0] for n in (4, 8, 16)]
    assert min(rates(l2)) > 1.8, l2
