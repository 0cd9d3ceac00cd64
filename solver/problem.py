"""The steady tape problem on a Domain: shell + contact (+ air), its BCs and bounds.

Without air the unknown is the deflection alone; with air it is the pair (w, p) in one mixed
space (Q2 deflection and Q2 pressure by default: numerics.degree, numerics.pressure_degree),
solved monolithically.

Scaling (the one place it is stated): the unknowns are w_hat = w / LENGTH_SCALE (w in um) and
p_hat = (p - pa) / BWP; the shell residual is divided by BWP and the Reynolds residual by
6 mu U LENGTH_SCALE / Lx (U the target speed sum), so both are O(cell area) whatever the tension
and speed. Every physical parameter is a ``fem.Constant`` so sweeps do not recompile.

Transient runs (:mod:`solver.transient`) use the same residual plus the rate terms (the inertia
rhoA (w_tt + 2 V w_xt) and the Reynolds squeeze term), built by :meth:`TapeProblem.transient_residual`
from Functions holding the time derivatives of the scaled unknowns; the steady forms are unchanged.
"""
from __future__ import annotations

import numpy as np
import ufl
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from geometry import tags as gtags
from solver import compat
from solver.air import reynolds_form
from solver.contact import (PENALTY_DEPTHS, PENALTY_PRESSURE, asperity_clearance, asperity_pressure,
                            guide_recess, penalty_clearance, penalty_pressure)
from solver.mesh import AIR_CELLS, Domain
from solver.scene import TABLES, Scene
from solver.shell import bending_form, inertia_form, membrane_form

LENGTH_SCALE = 1e-6  # [m]: w_hat = w / LENGTH_SCALE


def _quadrature_degrees(form) -> dict:
    """{(integral type, subdomain id): quadrature degree} that FFCx gives the integrals of
    ``form`` which do not set one (UFL's estimate over the whole group of terms).

    UFL estimates the degrees right after grouping the integrals (compute_form_data, UFL
    2022.2 and 2024.2 alike); of the steps after it only the integral scaling changes the
    estimate (it adds the degree of the quadrilateral's det J). The pullbacks, the geometry
    lowering and the restrictions are skipped here: they took two thirds of this estimate's
    time, which every rank spends on every problem it sets up (tests/test_jacobian_split.py
    checks the degrees against FFCx's whole pipeline)."""
    from ufl.algorithms import compute_form_data
    data = compute_form_data(form, do_apply_function_pullbacks=False, do_apply_integral_scaling=True,
                             do_apply_geometry_lowering=False, do_apply_default_restrictions=False,
                             do_apply_restrictions=False, do_estimate_degrees=True)
    return _estimated_degrees(data)


def _estimated_degrees(data) -> dict:
    """{(integral type, subdomain id): UFL's estimated degree} of the integrals of a form's
    ``data`` (compute_form_data) that set no quadrature degree."""
    degrees = {}
    for group in data.integral_data:
        for integral in group.integrals:
            md = integral.metadata()
            if md.get("quadrature_degree") is None:
                degrees[_group_key(group.integral_type, group.subdomain_id)] = \
                    md["estimated_polynomial_degree"]
    return degrees


def _group_key(integral_type: str, subdomain_id) -> tuple:
    """(type, id) with UFL's names for the whole domain ("everywhere" in a form, "otherwise"
    in its form data) and a one-id tuple (newer UFL) made one."""
    if isinstance(subdomain_id, tuple) and len(subdomain_id) == 1:
        subdomain_id = subdomain_id[0]
    return integral_type, "otherwise" if subdomain_id == "everywhere" else subdomain_id


def _pinned(form, degrees: dict):
    """``form`` with every integral that sets no quadrature degree given the one of
    ``degrees`` for its (type, subdomain id), so that a part of a form is integrated exactly
    as within the whole."""
    integrals = []
    for integral in form.integrals():
        md = dict(integral.metadata())
        key = _group_key(integral.integral_type(), integral.subdomain_id())
        if md.get("quadrature_degree") is None and key in degrees:
            md["quadrature_degree"] = degrees[key]
        integrals.append(integral.reconstruct(metadata=md))
    return ufl.Form(integrals)


def jacobian_parts(bending, rest, u: fem.Function, rates=()) -> tuple[fem.Form, fem.Form]:
    """The Jacobian of the residual ``bending + rest`` in ``u`` as two compiled forms, (bending
    part, the rest), each integrated with the quadrature degrees of the whole, so that their sum
    is its derivative. ``rates``: pairs (coefficient, shift constant) of a time integrator, each
    adding shift * d(rest)/d(coefficient) (the bending part has no rates)."""
    du = ufl.TrialFunction(u.function_space)

    def jacobian(form):
        J = ufl.derivative(form, u, du)
        for rate, shift in rates:
            J += shift * ufl.derivative(form, rate, du)
        return J

    degrees = _quadrature_degrees(jacobian(bending + rest))
    return (fem.form(_pinned(ufl.derivative(bending, u, du), degrees)),
            fem.form(_pinned(jacobian(rest), degrees)))


def _const(mesh, value: float) -> fem.Constant:
    return fem.Constant(mesh, PETSc.ScalarType(value))


class TapeProblem:
    """Residual, Jacobian, boundary conditions and contact bounds of the steady tape.

    ``u`` is the unknown Function (the deflection, or the mixed (w, p) pair with air); ``w``
    (on ``V``) and ``p`` (on ``Q``, with air) are copies of its parts for post-processing,
    refreshed by :meth:`sync`. ``shell_residual_ufl`` is the shell residual tested on ``V``.
    """

    def __init__(self, domain: Domain, scene: Scene, air: bool | None = None):
        self.domain, self.scene = domain, scene
        mesh = domain.mesh
        self.with_air = (scene.operation.tape_speed + scene.roller_speed > 0) if air is None else air
        self.rigid = scene.contact.model == "rigid"
        self.c = self._constants(mesh)
        self.x = ufl.SpatialCoordinate(mesh)
        self.recess = guide_recess(self.x[0], domain.tags.wrap_start, domain.tags.wrap_end,
                                   scene.roller.radius)
        self._spaces(mesh)
        self.bcs, self.support_dofs = self._supports()
        if self.with_air:
            self.bcs.append(self._ambient_pressure())
        v = ufl.TestFunctions(self.W) if self.with_air else (ufl.TestFunction(self.W), None)
        bending, rest = self._residual_parts(self.w_hat, self.p_hat, *v)
        self.residual_ufl = bending + rest
        self.residual = fem.form(self.residual_ufl)
        # The plate's bending Jacobian (three quarters of the assembly time: the interior-facet
        # terms) is linear in w, with constants that change only on a retarget: SteadySolver
        # assembles it once and adds it to the rest, assembled at every Newton step. Both parts
        # keep the quadrature degrees of the whole Jacobian, so their sum is its derivative.
        self.jacobian_bending, self.jacobian_state = jacobian_parts(bending, rest, self.u)
        p_post = self.p if self.with_air else None
        self.shell_residual_ufl = self._residual(self.w, p_post, ufl.TestFunction(self.V), None)
        self._deflection = None  # the dry companion, built on first use

    def _spaces(self, mesh) -> None:
        degree = self.scene.numerics.degree
        if not self.with_air:
            self.W = self.V = compat.functionspace(mesh, "Lagrange", degree)
            self.u = self.w = fem.Function(self.V, name="w_hat")
            self.w_hat, self.p_hat = self.u, None
            return
        self.W = compat.mixed_space(mesh, [("Lagrange", degree),
                                           ("Lagrange", self.scene.numerics.pressure_degree)])
        self.u = fem.Function(self.W)
        self.w_hat, self.p_hat = ufl.split(self.u)
        self.V, self.w_map = self.W.sub(0).collapse()
        self.Q, self.p_map = self.W.sub(1).collapse()
        self.w, self.p = fem.Function(self.V, name="w_hat"), fem.Function(self.Q, name="p_hat")

    def sync(self) -> None:
        """Copy the parts of the mixed unknown into ``w`` and ``p`` (no-op without air)."""
        if self.with_air:
            self.w.x.array[:] = self.u.x.array[self.w_map]
            self.p.x.array[:] = self.u.x.array[self.p_map]

    # -- set-up ---------------------------------------------------------------------------
    def _constants(self, mesh) -> dict[str, fem.Constant]:
        s, t = self.scene, self.scene.tape
        nu = t.poisson_ratio
        values = dict(
            D=t.bending_rigidity, nu=nu,
            Ds=t.youngs_modulus * t.thickness / (s.roller.radius**2 * (1 - nu**2))
            * float(s.analysis.hoop_stiffness),
            rhoA=t.mass_per_area, tension_factor=1.0,
            P0=s.contact.compliance, sigma=s.contact.engagement_height,
            P_pen=PENALTY_PRESSURE, delta=PENALTY_DEPTHS[0],
            alpha=s.numerics.penalty * (s.numerics.degree - 1) * s.numerics.degree / 2,
            W=LENGTH_SCALE, mu=s.air.viscosity, lam=s.air.mean_free_path, pa=s.air.ambient_pressure,
            h_floor=s.air.film_floor, **self._operation_values(s))
        return {k: _const(mesh, v) for k, v in values.items()}

    @staticmethod
    def _operation_values(s: Scene) -> dict[str, float]:
        """The constants that depend on [operation] (tension, speeds) at the scene's full speed:
        tension_eff [N/m], bwp [Pa], scale [1/Pa], U and Vt [m/s], air_scale (Reynolds scaling)."""
        t, speed = s.tape, s.operation.tape_speed + s.roller_speed
        return dict(tension_eff=s.tension_per_width - t.mass_per_area * s.operation.tape_speed**2,
                    Vt=s.operation.tape_speed,
                    bwp=s.belt_wrap_pressure, scale=1.0 / s.belt_wrap_pressure, U=speed,
                    air_scale=t.length / (6 * s.air.viscosity * max(speed, 1e-3) * LENGTH_SCALE))

    def retarget(self, scene: Scene) -> None:
        """Point the problem at ``scene``, which differs from the current one in [operation]
        (tension, tape and roller speed [m/s]) and [output] only: the operation constants
        (tension_eff, bwp, scale, U, air_scale) take the new scene's values at its full speed, the
        state ``u`` is kept (a warm start for ``continuation.solve(..., start_fraction=...)``) and
        no form is recompiled. Raises ValueError if any other table differs (the mesh, spaces and
        forms belong to the old scene) or if the new scene has no speed while the problem carries
        air (or the other way round)."""
        changed = [name for name in TABLES if name not in ("operation", "output")
                   and getattr(scene, name) != getattr(self.scene, name)]
        if changed:
            raise ValueError("retarget: only [operation] may change; these differ: " + ", ".join(changed))
        if (scene.operation.tape_speed + scene.roller_speed > 0) != self.with_air:
            raise ValueError("retarget: the new speed would switch the air film "
                             f"{'off' if self.with_air else 'on'}; build a new TapeProblem")
        self.scene = scene
        for key, value in self._operation_values(scene).items():
            self.c[key].value = value

    def set_speed(self, fraction: float) -> None:
        """Run at ``fraction`` of the scene's tape and roller speeds (a continuation step)."""
        s = self.scene
        vt, vr = fraction * s.operation.tape_speed, fraction * s.roller_speed
        self.c["U"].value = vt + vr
        self.c["Vt"].value = vt
        self.c["tension_eff"].value = (self.c["tension_factor"].value * s.tension_per_width
                                       - s.tape.mass_per_area * vt**2)

    def set_compliance(self, compliance: float) -> None:
        """Run with the asperity compliance P0 = ``compliance`` [Pa] (a continuation step);
        ``initial_guess`` keeps the scene's."""
        self.c["P0"].value = compliance

    def set_film_floor(self, floor: float) -> None:
        """Run with the film floor ``floor`` [m] in the Reynolds coefficients (a continuation
        step); ``initial_guess`` keeps the scene's."""
        self.c["h_floor"].value = floor

    @property
    def speed_fraction(self) -> float:
        """The speeds now applied over the scene's, U = Vt + Vr over its own (0 for a scene at
        rest; a stationary tape on a turning roller counts too)."""
        full = self.scene.operation.tape_speed + self.scene.roller_speed
        return float(self.c["U"].value) / full if full > 0 else 0.0

    @property
    def belt_wrap_pressure(self) -> float:
        """T / (R Ly) [Pa] at the tension now applied: the scene's, times a transient tension
        schedule's fraction (the scene's own, ``scene.belt_wrap_pressure``, stays the unit of
        p_hat and of the pressures reported over BWP)."""
        return self.c["tension_factor"].value * self.scene.belt_wrap_pressure

    def set_tension(self, fraction: float) -> None:
        """Run at ``fraction`` of the scene's tension (belt-wrap load and T'; a transient
        schedule). The pressure unit BWP of p_hat and the residual scaling stay the scene's."""
        s = self.scene
        self.c["tension_factor"].value = fraction
        self.c["tension_eff"].value = (fraction * s.tension_per_width
                                       - s.tape.mass_per_area * self.c["Vt"].value**2)

    def _supports(self) -> tuple[list, np.ndarray]:
        """w = 0 at x = 0, Lx; returns the BCs and the support dofs in V's local numbering."""
        ft, fdim = self.domain.facet_tags, self.domain.mesh.topology.dim - 1
        facets = np.concatenate([ft.indices[ft.values == tag]
                                 for tag in (gtags.SUPPORT_IN, gtags.SUPPORT_OUT)])
        if not self.with_air:
            dofs = fem.locate_dofs_topological(self.V, fdim, facets)
            return [fem.dirichletbc(PETSc.ScalarType(0), dofs, self.V)], dofs
        dofs = fem.locate_dofs_topological((self.W.sub(0), self.V), fdim, facets)
        return [fem.dirichletbc(fem.Function(self.V), dofs, self.W.sub(0))], dofs[1]

    def _ambient_pressure(self):
        """p = pa wherever the pressure is known: grooves, land edges, tape edges."""
        lands = np.array([(y0, y1) for _, y0, y1 in self.domain.lands])
        length, tol = self.domain.tags.length, 1e-9

        def known(x):
            inside = ((x[1][:, None] > lands[:, 0] + tol) & (x[1][:, None] < lands[:, 1] - tol)).any(axis=1)
            return ~inside | (x[0] < tol) | (x[0] > length - tol)

        dofs = fem.locate_dofs_geometrical((self.W.sub(1), self.Q), known)
        return fem.dirichletbc(fem.Function(self.Q), dofs, self.W.sub(1))

    def clearance(self, w_hat=None):
        """UFL clearance to the land plane h = w + delta_x [m]."""
        w_hat = self.w_hat if w_hat is None else w_hat
        return self.c["W"] * w_hat + self.recess

    def contact_pressure(self, w_hat=None):
        """UFL contact pressure on the lands [Pa]: the asperity law, or for the rigid model the
        penalty law that starts its VI (zero at a VI solution, where h >= 0 at the nodes)."""
        h, c = self.clearance(w_hat), self.c
        if self.rigid:
            return self.domain.land * penalty_pressure(h, c["P_pen"], c["delta"])
        return self.domain.land * asperity_pressure(h, c["P0"], c["sigma"])

    def set_penalty_depth(self, depth: float) -> None:
        """Stiffen the rigid model's penalty law (a continuation step; no recompilation)."""
        self.c["delta"].value = depth

    def _measures(self):
        mesh, ft = self.domain.mesh, self.domain.facet_tags
        q = self.scene.numerics.quadrature_degree
        # every cell integral of a form must carry the same subdomain data (dolfinx 0.9 asserts it)
        cells = self.domain.air_cells
        dx = ufl.Measure("dx", domain=mesh, subdomain_data=cells)
        dxq = ufl.Measure("dx", domain=mesh, subdomain_data=cells, metadata={"quadrature_degree": q})
        dS = ufl.Measure("dS", domain=mesh)
        ds = ufl.Measure("ds", domain=mesh, subdomain_data=ft)
        has_sym = np.isin(ft.values, (gtags.SYMMETRY_LOW, gtags.SYMMETRY_HIGH)).any()
        has_sym = self.domain.comm.allreduce(bool(has_sym), op=MPI.LOR)
        ds_sym = ds((gtags.SYMMETRY_LOW, gtags.SYMMETRY_HIGH)) if has_sym else None
        return dx, dxq, dS, ds_sym

    def transient_residual(self, u_t: fem.Function, u_tt: fem.Function):
        """UFL residual of the transient problem: the steady residual plus the inertia
        rhoA (w_tt + 2 V w_xt) and (with air) the squeeze term 12 mu d(rho h)/dt.

        ``u_t``, ``u_tt`` are Functions on ``W`` holding the first and second time derivatives of
        the scaled unknown ``u`` (w_hat in um/s and um/s^2; p_hat_t in 1/s, its second
        derivative unused); same scaling as the steady residual."""
        bending, rest = self.transient_residual_parts(u_t, u_tt)
        return bending + rest

    def transient_residual_parts(self, u_t: fem.Function, u_tt: fem.Function):
        """:meth:`transient_residual` as (the plate bending, linear in w_hat and free of the
        rates; everything else), for a Jacobian assembled in the same two parts as the steady
        one."""
        if self.with_air:
            (w_t, p_t), (w_tt, _) = ufl.split(u_t), ufl.split(u_tt)
            v, q = ufl.TestFunctions(self.W)
        else:
            w_t, p_t, w_tt = u_t, None, u_tt
            v, q = ufl.TestFunction(self.W), None
        return self._residual_parts(self.w_hat, self.p_hat, v, q, rates=(w_t, w_tt, p_t))

    def bending_constants(self) -> tuple[float, ...]:
        """The values of the constants of the bending part of the residual (when they change,
        its Jacobian must be assembled again)."""
        return tuple(float(self.c[k].value) for k in ("scale", "W", "D", "nu", "alpha"))

    def _residual(self, w_hat, p_hat, v, q, rates=None):
        """Scaled residual: the shell tested with v, plus (q given) the Reynolds equation;
        ``rates`` = (w_hat_t, w_hat_tt, p_hat_t) adds the transient terms."""
        bending, rest = self._residual_parts(w_hat, p_hat, v, q, rates)
        return bending + rest

    def _residual_parts(self, w_hat, p_hat, v, q, rates=None):
        """The residual as (the scaled plate bending, linear in w_hat; everything else)."""
        c, d = self.c, self.domain
        dx, dxq, dS, ds_sym = self._measures()
        hx, hy = d.cell_sizes()
        n = ufl.FacetNormal(d.mesh)
        w = c["W"] * w_hat
        bending = c["scale"] * bending_form(w, v, c["D"], c["nu"], c["alpha"], n, hx, hy, dx, dS,
                                            ds_sym)
        form = membrane_form(w, v, c["Ds"] * d.wrap, c["tension_eff"], dx)
        form += (c["tension_factor"] * c["bwp"] * d.wrap * v * dx
                 - self.contact_pressure(w_hat) * v * dxq)
        if p_hat is not None:
            form -= c["bwp"] * p_hat * v * dxq(AIR_CELLS)
        if rates is not None:
            form += inertia_form(c["W"] * rates[0], c["W"] * rates[1], v, c["rhoA"], c["Vt"], dx)
        form = c["scale"] * form
        if q is not None:
            air_rates = None if rates is None else (rates[2], c["W"] * rates[0])
            air = reynolds_form(p_hat, q, self.clearance(w_hat), self.scene.air, c, hx,
                                dxq(AIR_CELLS), rates=air_rates)
            form += c["air_scale"] * air
        return bending, form

    # -- the dry companion -----------------------------------------------------------------
    def deflection_problem(self) -> TapeProblem:
        """The same tape on the same mesh without the air film (the deflection alone), its
        constants set to this problem's current values: at rest the air pressure is ambient, so
        the dry contact needs no pressure unknowns (built once, kept for later calls)."""
        if not self.with_air:
            return self
        if self._deflection is None:
            self._deflection = TapeProblem(self.domain, self.scene, air=False)
        dry = self._deflection
        dry.scene = self.scene  # after a retarget
        for key, const in self.c.items():
            dry.c[key].value = const.value
        return dry

    def take_deflection(self, dry: TapeProblem) -> None:
        """Set the state to ``dry``'s deflection (a problem of :meth:`deflection_problem`) with
        the ambient air pressure everywhere, the exact pressure of a tape at rest."""
        self.w.interpolate(dry.u)
        self.u.x.array[self.w_map] = self.w.x.array
        self.u.x.array[self.p_map] = 0.0
        self.u.x.scatter_forward()
        self.sync()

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
        # zero at the supports x = 0, Lx, which lie outside the wrap; ambient pressure
        target = self.u.sub(0) if self.with_air else self.u
        target.interpolate(lambda x: lift / LENGTH_SCALE * ((x[0] >= L1) & (x[0] <= L2)))
        self.u.x.scatter_forward()
        self.sync()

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
