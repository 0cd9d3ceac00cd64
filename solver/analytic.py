r"""Dry contact of a tensioned tape with a grooved roller at zero speed (closed form, Ch. 3).

Model
-----
Large wrap, no air, deflection independent of the circumferential coordinate ``x``.  The
tape deflection ``w(y)`` [m] is measured positive AWAY from the roller and satisfies

    D w'''' + Ds w = pc - BWP,
    D = E c^3 / (12 (1 - nu^2)),  Ds = E c / (R^2 (1 - nu^2)),  BWP = T / (R b),

with ``pc`` the contact pressure of the lands (pushing the tape away from the roller) and
``BWP`` the belt-wrap pressure (pulling it on).  With ``C = (4 D / Ds)^(1/4)``,
``y = C ybar``, ``w = C wbar``, ``Gamma = BWP C^3 / D`` and ``pbar = pc C^3 / D``:

    wbar'''' + 4 wbar = pbar - Gamma.

One symmetric half cell ``0 <= ybar <= LL + LG`` is solved (land centre at 0, land corner
at ``LL = (land_width/2)/C``, groove centre at ``LL + LG``, ``LG = (groove_width/2)/C``).
Away from contact ``wbar = -Gamma/4 + e^{-s}(A cos s + B sin s) + e^{-t}(A' cos t + B' sin t)``
with ``s``, ``t`` the distances from the two ends of the interval (bounded basis: no
overflow for wide grooves).  A line force ``V`` (barred; ``V D / C^2`` in N/m) at ``y0``
makes ``wbar'''`` jump by ``+V``.  The grooves are deep: no contact there, ``w < 0``.

Contact states (``w >= 0`` on the land; every state has line contact at the corners)
-------------------------------------------------------------------------------------
* CS-1, corners only: ``w'(0) = w'''(0) = 0``.
* CS-2, corners and the centre line: ``w(0) = w'(0) = 0``; ``Vi = w'''(0+)`` is the half-cell
  share of the centre line force (the full line force is ``2 Vi``).
* CS-3, corners and a patch ``|y| <= a`` (``w = 0``, ``pbar = Gamma`` there):
  ``w(a) = w'(a) = 0`` and ``w''(a) = 0``, the last one fixing ``a`` (bracketed Brent root
  search); ``Vi = w'''(a+)`` is the line force at the patch edge.
Common to all: groove centre ``w' = w''' = 0``; corner ``w(LL-) = w(LL+) = 0``, ``w'``, ``w''``
continuous; corner force ``Vc = w'''(LL+) - w'''(LL-)``.

State selection: each state is solved and tested for feasibility (``Vc >= 0``, ``Vi >= 0``,
``w >= 0`` on 801 sample points of the free part of the land, ``w'(LL-) <= 0``, and for
CS-2 ``w''(0) >= 0``; all to a relative tolerance of ``1e-9`` of the force scale
``Gamma (LL + LG)`` and of the largest ``|w|`` of the cell, or to the estimated round-off
if larger).  The state with the lowest
number among the feasible ones is returned (at a boundary between two states both are
feasible and the two solutions coincide); if none is feasible a ``RuntimeError`` is raised.
The problem is linear in ``Gamma`` for a given state and ``a``, and the feasibility tests
are homogeneous in ``Gamma``: the state and ``a`` depend on ``(LL, LG)`` only.

CS-2 is not an isolated point: it holds on a band of ``(LL, LG)`` bounded by ``w''(0) = 0``
(onset of a patch, CS-3) and ``Vi = 0`` (lift-off of the centre, CS-1).

Limits: a patch closer than ``2e-4 C`` to the corner is not searched for, and a cell whose
deflection is so small that it cancels against ``-Gamma/4`` (free widths below about
``0.01 C``) raises ``RuntimeError`` (round-off above 1e-3 of ``max|w|``).

Force balance over the half cell: ``q = Gamma (LL + LG) + 4 int_0^{LL+LG} wbar dy`` with
``q = Vc`` (CS-1), ``Vc + Vi`` (CS-2), ``Vc + Vi + Gamma a`` (CS-3); the integral is evaluated
in closed form and the relative residual is returned.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from solver.rice_gans import RiceGans, rice_gans  # noqa: F401  (Eq. 1.5.1-1.5.11, own module)

_N_SAMPLE = 801  # land sample points for the feasibility test
_TOL = 1e-9      # relative feasibility tolerance
_MAX_ROUNDOFF = 1e-3  # largest accepted round-off / max|w| (reached for (LL + LG)/C ~ 0.01)
_MIN_LAND = 2e-4  # smallest free land length (barred) tried in the CS-3 search


def _check_inputs(**kwargs: float) -> None:
    """Raise ValueError unless every argument is finite and > 0 (nu in (-1, 0.5))."""
    for name, value in kwargs.items():
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name}={value!r} must be a finite real number") from None
        if name == "nu":
            if not (np.isfinite(v) and -1.0 < v < 0.5):
                raise ValueError(f"nu={value!r} is not allowed: "
                                 "Poisson's ratio must be finite and lie in (-1, 0.5)")
        elif not (np.isfinite(v) and v > 0.0):
            raise ValueError(f"{name}={value!r} is not allowed: it must be finite and > 0")


def _decay(s: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """k-th derivative (k = 0..3) in s of e^{-s} cos s and e^{-s} sin s."""
    e, c, sn = np.exp(-s), np.cos(s), np.sin(s)
    table = {0: (c, sn), 1: (-(c + sn), c - sn), 2: (2 * sn, -2 * c),
             3: (2 * (c - sn), 2 * (c + sn))}
    f, g = table[k]
    return e * f, e * g


def _basis(y, y0: float, y1: float, k: int) -> np.ndarray:
    """Homogeneous basis on [y0, y1], k-th derivative in y at y; shape (..., 4).

    Columns: e^{-s}cos s, e^{-s}sin s (s = y - y0), e^{-t}cos t, e^{-t}sin t (t = y1 - y).
    """
    y = np.asarray(y, dtype=float)
    f1, f2 = _decay(y - y0, k)
    f3, f4 = _decay(y1 - y, k)
    sign = -1.0 if k % 2 else 1.0  # d/dy = -d/dt
    return np.stack([f1, f2, sign * f3, sign * f4], axis=-1)


def _basis_integral(h: float) -> np.ndarray:
    """Integrals of the four basis functions over an interval of length h."""
    e, c, s = np.exp(-h), np.cos(h), np.sin(h)
    ic, is_ = 0.5 * (1 + e * (s - c)), 0.5 * (1 - e * (s + c))
    return np.array([ic, is_, ic, is_])


def _solve_cell(LL: float, LG: float, gamma: float, a: float, clamped: bool) -> np.ndarray:
    """Coefficients (land 4, groove 4) of the half-cell solution; land on [a, LL].

    clamped=False: free symmetric centre (CS-1, a = 0); clamped=True: w(a) = w'(a) = 0.
    """
    L = LL + LG
    land = lambda y, k: np.concatenate([_basis(y, a, LL, k), np.zeros(4)])
    groove = lambda y, k: np.concatenate([np.zeros(4), _basis(y, LL, L, k)])
    rows, rhs = [], []
    if clamped:
        rows += [land(a, 0), land(a, 1)]
        rhs += [gamma / 4, 0.0]
    else:
        rows += [land(a, 1), land(a, 3)]
        rhs += [0.0, 0.0]
    rows += [groove(L, 1), groove(L, 3), land(LL, 0), groove(LL, 0),
             land(LL, 1) - groove(LL, 1), land(LL, 2) - groove(LL, 2)]
    rhs += [0.0, 0.0, gamma / 4, gamma / 4, 0.0, 0.0]
    return np.linalg.solve(np.array(rows), np.array(rhs))


def _eval(coef: np.ndarray, LL: float, LG: float, gamma: float, a: float, ybar, k: int = 0):
    """k-th derivative of wbar at barred 0 <= ybar <= LL + LG (left limit at the corner)."""
    y = np.asarray(ybar, dtype=float)
    L = LL + LG
    out = np.zeros_like(y)
    on_land = (y >= a) & (y <= LL)
    on_groove = y > LL
    part = -gamma / 4 if k == 0 else 0.0
    out[on_land] = _basis(y[on_land], a, LL, k) @ coef[:4] + part
    out[on_groove] = _basis(y[on_groove], LL, L, k) @ coef[4:] + part
    return out  # zero on the patch [0, a)


def _candidate(state: int, LL: float, LG: float, gamma: float, a: float = 0.0) -> dict:
    """Solve one contact state and test its feasibility."""
    coef = _solve_cell(LL, LG, gamma, a, clamped=state > 1)
    w3_land = lambda y: float(_basis(y, a, LL, 3) @ coef[:4])
    Vc = float(_basis(LL, LL, LL + LG, 3) @ coef[4:]) - w3_land(LL)
    Vi = 0.0 if state == 1 else w3_land(a)
    ys = np.linspace(a, LL, _N_SAMPLE)
    w_land = _eval(coef, LL, LG, gamma, a, ys)
    w_groove = _eval(coef, LL, LG, gamma, a, np.linspace(LL, LL + LG, 201))
    w_max = max(np.abs(w_land).max(), np.abs(w_groove).max())
    # tolerances: relative to the deflection and force scales, but never below the round-off
    # of the sums -Gamma/4 + sum c_i phi_i (cancellation dominates for very small cells)
    noise = lambda k: 64 * np.finfo(float).eps * (gamma / 4 * (k == 0) + 3 * np.abs(coef).sum())
    tol_w = max(_TOL * w_max, noise(0))
    tol_v = max(_TOL * gamma * (LL + LG), noise(3))
    lf = LL - a                                  # free land length
    ok = Vc >= -tol_v and Vi >= -tol_v and w_land.min() >= -tol_w
    ok = ok and _eval(coef, LL, LG, gamma, a, np.array([LL]), 1)[0] <= max(tol_w / lf, noise(1))
    if state == 2:
        w2 = _eval(coef, LL, LG, gamma, a, np.array([0.0]), 2)[0]
        ok = ok and w2 >= -max(tol_w / lf**2, noise(2))
    if state == 3:
        ok = ok and 0.0 < a < LL
    return dict(state=state, coef=coef, a=a, Vc=Vc, Vi=Vi, feasible=bool(ok),
                accuracy=noise(0) / w_max)


def _patch_candidates(LL: float, LG: float, gamma: float) -> list[dict]:
    """CS-3 solutions: roots a in (0, LL) of w''(a+) = 0 for the clamped land on [a, LL]."""
    def resid(a: float) -> float:
        coef = _solve_cell(LL, LG, gamma, a, clamped=True)
        return float(_basis(a, a, LL, 2) @ coef[:4]) / gamma

    # Grid on (0, LL), clustered towards the corner (a -> LL for narrow grooves).  The land
    # basis degenerates as LL - a -> 0 (conditioning ~ (LL - a)^-3), so the search stops
    # at LL - a = _MIN_LAND (barred); a patch closer than that to the corner is not found.
    gap = np.linspace(LL, 0.05 * LL, 40)
    if 0.05 * LL > _MIN_LAND:
        gap = np.concatenate([gap, np.geomspace(0.05 * LL, _MIN_LAND, 30)[1:]])
    grid = LL - gap
    f = np.array([resid(a) for a in grid])
    found = []
    for i in np.nonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)[0]:
        a = brentq(resid, grid[i], grid[i + 1], xtol=1e-14 * LL, rtol=1e-15, maxiter=200)
        found.append(_candidate(3, LL, LG, gamma, a))
    return found


@dataclass(frozen=True)
class DryContact:
    """Closed-form dry contact of one land-groove cell (SI units unless barred).

    Attributes: state (1, 2, 3); C [m]; Gamma [-]; LL_bar, LG_bar [-] (half widths / C);
    half_patch_width [m] (a C, 0 unless CS-3); corner_force, inner_force [N/m] (one corner,
    half-cell share of the centre force); corner_force_bar, inner_force_bar [-];
    land_line_load [N/m] (total contact force of one land, 2 q D / C^2);
    force_balance_residual [-] (relative); D [N m]; Ds [Pa/m]; bwp [Pa]; q_bar [-].
    """

    state: int
    C: float
    Gamma: float
    LL_bar: float
    LG_bar: float
    a_bar: float
    half_patch_width: float
    corner_force_bar: float
    inner_force_bar: float
    corner_force: float
    inner_force: float
    q_bar: float
    land_line_load: float
    force_balance_residual: float
    D: float
    Ds: float
    bwp: float
    _coef: tuple = field(repr=False, compare=False)

    def deflection(self, y, derivative: int = 0):
        """Tape deflection w [m] (positive away from the roller) at y [m] from a land centre.

        Parameters
        ----------
        y : float or array_like
            Axial position [m], any value; the land-groove pattern is periodic with pitch
            2 LL + 2 LG and symmetric about every land centre.
        derivative : int, optional
            Order k = 0..3 of the y-derivative returned, d^k w / dy^k [m^(1-k)].  At a
            land corner the land-side (inner) limit is returned.

        Returns
        -------
        float or numpy.ndarray
            w [m] or its k-th derivative, same shape as ``y``.
        """
        if derivative not in (0, 1, 2, 3):
            raise ValueError(f"derivative={derivative!r} is not allowed: use 0, 1, 2 or 3")
        y = np.asarray(y, dtype=float)
        half = self.LL_bar + self.LG_bar
        sign = np.where(y < 0, -1.0, 1.0)          # w is even about a land centre
        yb = np.mod(np.abs(y) / self.C, 2 * half)
        sign = np.where(yb > half, -sign, sign)    # ... and about a groove centre
        yb = np.where(yb > half, 2 * half - yb, yb)
        wk = _eval(np.array(self._coef), self.LL_bar, self.LG_bar, self.Gamma, self.a_bar,
                   yb.ravel(), derivative).reshape(yb.shape)
        wk = wk * sign ** derivative * self.C ** (1 - derivative)
        return float(wk) if wk.ndim == 0 else wk


def dry_contact(E, nu, thickness, radius, tension, width, land_width, groove_width) -> DryContact:
    """Dry, zero-speed contact of a tape wrapped on a grooved roller (large wrap).

    Parameters
    ----------
    E : float
        Young's modulus [Pa].
    nu : float
        Poisson's ratio [-], in (-1, 0.5).
    thickness : float
        Tape thickness c [m].
    radius : float
        Roller radius R [m].
    tension : float
        Tape tension T [N] (total over the width).
    width : float
        Tape width b [m].
    land_width, groove_width : float
        FULL land and groove widths 2LL and 2LG [m].

    Returns
    -------
    DryContact
        Contact state, forces [N/m], deflection and checks (see the module docstring).

    Raises
    ------
    ValueError
        An argument is not finite and positive (nu not in (-1, 0.5)).
    RuntimeError
        No contact state is feasible (not expected), or the cell is so narrow (widths below
        about 0.01 C) that the deflection is lost in round-off.
    """
    _check_inputs(E=E, nu=nu, thickness=thickness, radius=radius, tension=tension,
                  width=width, land_width=land_width, groove_width=groove_width)
    E, nu, thickness, radius, tension, width, land_width, groove_width = map(
        float, (E, nu, thickness, radius, tension, width, land_width, groove_width))
    E_star = E / (1.0 - nu ** 2)
    D = E_star * thickness ** 3 / 12.0
    Ds = E_star * thickness / radius ** 2
    bwp = tension / (radius * width)
    C = (4.0 * D / Ds) ** 0.25
    gamma = bwp * C ** 3 / D
    LL, LG = 0.5 * land_width / C, 0.5 * groove_width / C

    candidates = [_candidate(1, LL, LG, gamma), _candidate(2, LL, LG, gamma)]
    candidates += _patch_candidates(LL, LG, gamma)
    feasible = [c for c in candidates if c["feasible"]]
    if not feasible:
        raise RuntimeError(f"no feasible contact state for LL_bar={LL:.6g}, LG_bar={LG:.6g}")
    sol = feasible[0]  # lowest state number (solutions coincide at state boundaries)
    if sol["accuracy"] > _MAX_ROUNDOFF:
        raise RuntimeError(f"land-groove cell too narrow for the closed form (LL_bar={LL:.3g}, "
                           f"LG_bar={LG:.3g}): round-off ~{sol['accuracy']:.1e} of max|w|, as "
                           "w << Gamma/4 cancels against the particular solution -Gamma/4")

    a, coef = sol["a"], sol["coef"]
    q = sol["Vc"] + sol["Vi"] + gamma * a
    integral = _basis_integral(LL - a) @ coef[:4] + _basis_integral(LG) @ coef[4:]
    integral -= gamma / 4 * (LL - a + LG)
    balance = gamma * (LL + LG) + 4.0 * integral
    residual = abs(q - balance) / max(abs(q), gamma * (LL + LG))
    scale = D / C ** 2
    return DryContact(state=sol["state"], C=C, Gamma=gamma, LL_bar=LL, LG_bar=LG, a_bar=a,
                      half_patch_width=a * C, corner_force_bar=sol["Vc"],
                      inner_force_bar=sol["Vi"], corner_force=sol["Vc"] * scale,
                      inner_force=sol["Vi"] * scale, q_bar=q, land_line_load=2 * q * scale,
                      force_balance_residual=float(residual), D=D, Ds=Ds, bwp=bwp,
                      _coef=tuple(float(v) for v in coef))
