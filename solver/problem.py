"""The steady tape problem on a Domain: shell + contact (+ air, later), its BCs and bounds.

Scaling (the one place it is stated): the unknown is w_hat = w / LENGTH_SCALE (w in um) and the
residual is divided by the belt-wrap pressure BWP, so Jacobian entries are O(cell area) whatever
the tension. Every physical parameter is a ``fem.Constant`` so sweeps do not recompile.
"""
from __future__ import annotations

import numpy as np
import ufl
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from geometry import tags as gtags
from solver import compat
from solver.contact import (PENALTY_DEPTHS, PENALTY_PRESSURE, asperity_clearance, asperity_pressure,
                            guide_recess, penalty_clearance, penalty_pressure)
from solver.mesh import Domain
from solver.scene import Scene
from solver.shell import bending_form, membrane_form

LENGTH_SCALE = 1e-6  # [m]: w_hat = w / LENGTH_SCALE


def _const(mesh, value: float) -> fem.Constant:
    return fem.Constant(mesh, PETSc.ScalarType(value))


class TapeProblem:
    """Residual, Jacobian, boundary conditions and contact bounds of the steady dry tape."""

    def __init__(self, domain: Domain, scene: Scene):
        self.domain, self.scene = domain, scene
        mesh = domain.mesh
        self.V = compat.functionspace(mesh, "Lagrange", scene.numerics.degree)
        self.w = fem.Function(self.V, name="w_hat")
        self.c = self._constants(mesh)
        self.rigid = scene.contact.model == "rigid"
        self.x = ufl.SpatialCoordinate(mesh)
        self.recess = guide_recess(self.x[0], domain.tags.wrap_start, domain.tags.wrap_end,
                                   scene.roller.radius)
        self.bcs = self._supports()
        self.residual_ufl = self._residual()
        self.residual = fem.form(self.residual_ufl)
        self.jacobian = fem.form(ufl.derivative(self.residual_ufl, self.w, ufl.TrialFunction(self.V)))

    # -- set-up ---------------------------------------------------------------------------
    def _constants(self, mesh) -> dict[str, fem.Constant]:
        s, t = self.scene, self.scene.tape
        nu = t.poisson_ratio
        values = dict(
            D=t.bending_rigidity, nu=nu,
            Ds=t.youngs_modulus * t.thickness / (s.roller.radius**2 * (1 - nu**2)),
            tension_eff=s.tension_per_width - t.mass_per_area * s.operation.tape_speed**2,
            bwp=s.belt_wrap_pressure, P0=s.contact.compliance, sigma=s.contact.engagement_height,
            P_pen=PENALTY_PRESSURE, delta=PENALTY_DEPTHS[0],
            alpha=s.numerics.penalty * (s.numerics.degree - 1) * s.numerics.degree / 2,
            W=LENGTH_SCALE, scale=1.0 / s.belt_wrap_pressure)
        return {k: _const(mesh, v) for k, v in values.items()}

    def _supports(self) -> list:
        ft, fdim = self.domain.facet_tags, self.domain.mesh.topology.dim - 1
        facets = np.concatenate([ft.indices[ft.values == tag]
                                 for tag in (gtags.SUPPORT_IN, gtags.SUPPORT_OUT)])
        dofs = fem.locate_dofs_topological(self.V, fdim, facets)
        return [fem.dirichletbc(PETSc.ScalarType(0), dofs, self.V)]

    def clearance(self, w_hat=None):
        """UFL clearance to the land plane h = w + delta_x [m]."""
        w_hat = self.w if w_hat is None else w_hat
        return self.c["W"] * w_hat + self.recess

    def contact_pressure(self):
        """UFL contact pressure on the lands [Pa]: the asperity law, or for the rigid model the
        penalty law that starts its VI (zero at a VI solution, where h >= 0 at the nodes)."""
        h, c = self.clearance(), self.c
        if self.rigid:
            return self.domain.land * penalty_pressure(h, c["P_pen"], c["delta"])
        return self.domain.land * asperity_pressure(h, c["P0"], c["sigma"])

    def set_penalty_depth(self, depth: float) -> None:
        """Stiffen the rigid model's penalty law (a continuation step; no recompilation)."""
        self.c["delta"].value = depth

    def _measures(self):
        mesh, ft = self.domain.mesh, self.domain.facet_tags
        q = self.scene.numerics.quadrature_degree
        dx = ufl.Measure("dx", domain=mesh)
        dxq = ufl.Measure("dx", domain=mesh, metadata={"quadrature_degree": q})
        dS = ufl.Measure("dS", domain=mesh)
        ds = ufl.Measure("ds", domain=mesh, subdomain_data=ft)
        has_sym = np.isin(ft.values, (gtags.SYMMETRY_LOW, gtags.SYMMETRY_HIGH)).any()
        has_sym = self.domain.comm.allreduce(bool(has_sym), op=MPI.LOR)
        ds_sym = ds((gtags.SYMMETRY_LOW, gtags.SYMMETRY_HIGH)) if has_sym else None
        return dx, dxq, dS, ds_sym

    def _residual(self):
        c, d = self.c, self.domain
        v = ufl.TestFunction(self.V)
        dx, dxq, dS, ds_sym = self._measures()
        hx, hy = d.cell_sizes()
        n = ufl.FacetNormal(d.mesh)
        w = c["W"] * self.w
        form = bending_form(w, v, c["D"], c["nu"], c["alpha"], n, hx, hy, dx, dS, ds_sym)
        form += membrane_form(w, v, c["Ds"] * d.wrap, c["tension_eff"], dx)
        form += c["bwp"] * d.wrap * v * dx - self.contact_pressure() * v * dxq
        return c["scale"] * form

    # -- state ----------------------------------------------------------------------------
    def initial_guess(self):
        """Flat tape resting on the asperities (or on the rigid lands) inside the wrap."""
        s = self.scene
        if self.rigid:
            lift = penalty_clearance(s.belt_wrap_pressure, self.c["delta"].value)
        else:
            lift = asperity_clearance(s.belt_wrap_pressure, s.contact.compliance,
                                      s.contact.engagement_height)
        L1, L2 = self.domain.tags.wrap_start, self.domain.tags.wrap_end
        # zero at the supports x = 0, Lx, which lie outside the wrap
        self.w.interpolate(lambda x: lift / LENGTH_SCALE * ((x[0] >= L1) & (x[0] <= L2)))

    def land_dofs(self) -> np.ndarray:
        """Local dof indices (owned and ghost) that lie on a land (edges included)."""
        y = self.V.tabulate_dof_coordinates()[:, 1]
        tol = 1e-9
        on = np.zeros(y.shape, dtype=bool)
        for _, y0, y1 in self.domain.lands:
            on |= (y >= y0 - tol) & (y <= y1 + tol)
        return np.flatnonzero(on)

    def bounds(self, template: PETSc.Vec) -> tuple[PETSc.Vec, PETSc.Vec]:
        """Rigid contact: w_hat >= -delta_x / LENGTH_SCALE on land dofs (h >= 0)."""
        lower, upper = template.duplicate(), template.duplicate()
        x = self.V.tabulate_dof_coordinates()[:, 0]
        t = self.domain.tags
        low = np.full(x.shape, PETSc.NINFINITY)
        lands = self.land_dofs()
        low[lands] = -guide_recess(x[lands], t.wrap_start, t.wrap_end, self.scene.roller.radius) / LENGTH_SCALE
        n_owned = self.V.dofmap.index_map.size_local * self.V.dofmap.index_map_bs
        lower.array[:] = low[:n_owned]
        upper.set(PETSc.INFINITY)
        return lower, upper
