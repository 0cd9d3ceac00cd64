"""UFL for the tape: a tensioned, translating Kirchhoff shell (PHYSICS.md, Eq. 2.1.34).

Steady residual, w positive away from the roller, tested with v:

    D lap(lap(w)) + Ds chi_wrap w - (T' - rhoA V^2) w_xx = (p - pa) + pc(h) - BWP chi_wrap

Bending is discretised by the C0 interior-penalty method (Engel et al. 2002; dolfinx's
demo_biharmonic.py) in the Kirchhoff form D[(1 - nu) hess(w):hess(v) + nu lap(w) lap(v)], so that
free edges (zero moment and Kirchhoff shear) are natural. Simple supports w = 0 are strong
Dirichlet conditions (zero normal moment is natural). The symmetry condition w_n = 0 of the
single-land cell is imposed weakly by Nitsche terms on the symmetry lines.
"""
from __future__ import annotations

import ufl


def moment(w, D, nu):
    """Kirchhoff moment tensor M(w) = D[(1 - nu) hess(w) + nu lap(w) I] [N]."""
    hess = ufl.grad(ufl.grad(w))
    return D * ((1 - nu) * hess + nu * ufl.tr(hess) * ufl.Identity(2))


def normal_size(n, hx, hy):
    """Cell size normal to a facet of an axis-aligned rectangle [m]."""
    return hx * abs(n[0]) + hy * abs(n[1])


def bending_form(w, v, D, nu, alpha, n, hx, hy, dx, dS, ds_sym=None):
    """C0 interior-penalty bilinear form of the Kirchhoff plate.

    ``alpha`` is the dimensionless penalty factor (times D/h), ``n`` the facet normal, (hx, hy)
    the cell sizes; ``ds_sym`` is the measure of
    the symmetry lines where w_n = 0 is imposed by Nitsche's method (None: no such line).
    """
    h_n = normal_size(n, hx, hy)

    def mnn(u):
        return ufl.dot(ufl.dot(moment(u, D, nu), n), n)

    dn = lambda u: ufl.dot(ufl.grad(u), n)  # noqa: E731
    form = ufl.inner(moment(w, D, nu), ufl.grad(ufl.grad(v))) * dx
    form += (- ufl.avg(mnn(w)) * ufl.jump(ufl.grad(v), n) - ufl.jump(ufl.grad(w), n) * ufl.avg(mnn(v))
             + alpha * D / ufl.avg(h_n) * ufl.jump(ufl.grad(w), n) * ufl.jump(ufl.grad(v), n)) * dS
    if ds_sym is not None:
        form += (- mnn(w) * dn(v) - dn(w) * mnn(v) + alpha * D / h_n * dn(w) * dn(v)) * ds_sym
    return form


def membrane_form(w, v, hoop, tension_eff, dx):
    """Hoop stiffness (an elastic foundation Ds inside the wrap) and effective tension.

    ``hoop`` = Ds chi_wrap [Pa/m]; ``tension_eff`` = T' - rhoA V^2 [N/m] (the transport term
    rhoA V^2 w_xx of the translating tape reduces the tension).
    """
    return hoop * w * v * dx + tension_eff * w.dx(0) * v.dx(0) * dx


def inertia_form(w_t, w_tt, v, rhoA, speed, dx):
    """Inertia of the translating tape in the fixed frame, rhoA (w_tt + 2 V w_xt) tested with v
    [Pa times v]; the third part of the material acceleration, rhoA V^2 w_xx, is the transport
    term already in :func:`membrane_form`'s effective tension. ``w_t`` [m/s], ``w_tt`` [m/s^2]
    are UFL expressions, ``rhoA`` [kg/m^2] and ``speed`` V [m/s] Constants."""
    return rhoA * (w_tt + 2 * speed * w_t.dx(0)) * v * dx
