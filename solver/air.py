"""UFL for the air film: the steady Reynolds equation with first-order slip (PHYSICS.md, Eq. 2.4.17).

    div( rho (h^3 + 6 lam h^2) grad p ) = 6 mu U d(rho h)/dx  [+ 12 mu d(rho h)/dt],  U = Vt + Vr,

with rho = p / pa (compressible, isothermal) or 1 (``air.compressible = false``), and the slip
length lam = lam_a pa / p ("pressure-dependent", the default), lam_a ("ambient", the text) or 0
("none"). The film coefficient uses a smoothed max(h, h_floor) so that it stays positive where
the tape touches (h tiny or negative): h_eff = (h + h_f + sqrt((h - h_f)^2 + h_f^2)) / 2.

The convective term makes the equation for p advection-dominated at the scenes' bearing numbers
(cell Peclet numbers of 1-10 along x): SUPG along x stabilises it, with the advective velocity
b = 6 mu U h / pa of the compressible form and

    tau = ((12 K / hx^2)^2 + (2 b / hx)^2)^(-1/2),

the smooth doubly asymptotic form (Shakib, Hughes & Johan 1991) of the 1D optimum
(hx / 2b)(coth Pe - 1/Pe), Pe = b hx / (2 K): the same limits hx^2 / (12 K) and hx / (2 b), and
at most 7.3 % above the optimum where min(hx^2 / (12 K), hx / (2 b)) is up to 49 % above it (at
Pe = 3). Until 2026-12-22 tau was that min, whose kink at Pe = 3 made the Jacobian jump where
cells crossed it: Newton crept at residuals of 1e-8 on full-width scenes with the tape's edge on
a land (roller.pattern_offset = 0 or 0.1 mm: the mesh sequencing fell back, 100 s, or failed).

tau is the 1D optimum of linear elements; at the default Q2 pressure it is kept with hx the
cell size (a choice the refinement studies measure, runs/recorded/refinement_default*.txt, not
the 1D theory: it may be more diffusive than Q2 needs).

The unknown is p_hat = (p - pa) / BWP; grooves and tape edges are Dirichlet p_hat = 0.

Transient runs add the squeeze term 12 mu d(rho h)/dt (PHYSICS.md: 6 mu (2 d(ph)/dt + ...)),
with h the same smoothed film thickness, d(rho h_eff)/dt = rho_t h_eff + rho h_eff'(h) h_t; it
enters the SUPG strong residual too, so the stabilisation stays consistent.
"""
from __future__ import annotations

import ufl


def film_thickness(h, floor):
    """Smoothed max(h, floor) [m]."""
    return 0.5 * (h + floor + ufl.sqrt((h - floor) ** 2 + floor**2))


def slip_length(p, air, c):
    """Molecular mean free path entering the first-order slip term [m]."""
    if air.slip == "none":
        return 0.0
    if air.slip == "ambient":
        return c["lam"]
    return c["lam"] * c["pa"] / p


def squeeze_rate(p_hat, h, p_hat_t, h_t, air, c):
    """d(rho h_eff)/dt [m/s] from the rates p_hat_t [1/s] and h_t [m/s] (UFL)."""
    floor = c["h_floor"]
    he = film_thickness(h, floor)
    dhe = 0.5 * (1 + (h - floor) / ufl.sqrt((h - floor) ** 2 + floor**2))  # d h_eff / d h
    if not air.compressible:
        return dhe * h_t
    rho = (c["pa"] + c["bwp"] * p_hat) / c["pa"]
    return c["bwp"] * p_hat_t / c["pa"] * he + rho * dhe * h_t


def supg_tau(K, b, hx):
    """SUPG parameter [1/m] of the film's flux coefficient K [m^3], advective velocity
    b = 6 mu U h_eff / pa [m^2] and cell size hx [m] along x: the smooth doubly asymptotic form
    (module docstring). UFL, or a float for float arguments."""
    return 1 / ufl.sqrt((12 * K / hx**2) ** 2 + (2 * b / hx) ** 2)


def reynolds_form(p_hat, q, h, air, c, hx, dx, rates=None):
    """Reynolds residual (SI, before scaling), tested with q, SUPG-stabilised along x.

    ``c`` holds the Constants mu, lam, pa, bwp, U, h_floor; ``hx`` is the cell size along x;
    ``dx`` is the measure of the cells that carry air (the lands). ``rates`` = (p_hat_t, h_t)
    (UFL, [1/s] and [m/s]) adds the squeeze term of a transient run; None: steady.
    """
    p = c["pa"] + c["bwp"] * p_hat
    he = film_thickness(h, c["h_floor"])
    rho = p / c["pa"] if air.compressible else 1.0
    lam = slip_length(p, air, c)
    K = rho * (he**3 + 6 * lam * he**2)
    flux = K * ufl.grad(p)
    form = (ufl.inner(flux, ufl.grad(q)) - 6 * c["mu"] * c["U"] * rho * he * q.dx(0)) * dx
    squeeze = 0
    if rates is not None:
        squeeze = 12 * c["mu"] * squeeze_rate(p_hat, h, *rates, air, c)
        form += squeeze * q * dx
    if air.compressible:
        b = 6 * c["mu"] * c["U"] * he / c["pa"]
        tau = supg_tau(K, b, hx)
        strong = -ufl.div(flux) + 6 * c["mu"] * c["U"] * (rho * he).dx(0) + squeeze
        form += tau * b * q.dx(0) * strong * dx
    return form
