"""Tests of the closed-form dry contact (solver/analytic.py, thesis Ch. 3)."""
import math

import numpy as np
import pytest

from solver.analytic import dry_contact

# Tape of Table 3.2(a); C = (4 D / Ds)^(1/4) = sqrt(c R / sqrt(3)) for any E, nu.
TAPE = dict(E=9e9, nu=0.3, thickness=5e-6, radius=7.5e-3, width=12.7e-3)
C_TAPE = math.sqrt(TAPE["thickness"] * TAPE["radius"] / math.sqrt(3.0))
_trapezoid = getattr(np, "trapezoid", None) or np.trapz  # numpy >= 2 renamed it


def barred(LL, LG, tension=0.25):
    """Dry contact for barred half widths (LL, LG) = (land, groove half width) / C."""
    return dry_contact(tension=tension, land_width=2 * LL * C_TAPE,
                       groove_width=2 * LG * C_TAPE, **TAPE)


def fd_obstacle(LL, LG, gamma, n_land=100):
    """Independent check: finite-difference obstacle problem on the half cell.

    wbar'''' + 4 wbar = -Gamma + lam, lam >= 0, w >= 0, lam w = 0 on the land nodes,
    mirror symmetry at both ends, solved by a primal-dual active-set iteration.
    Returns (contact node indices, nodal line forces lam*h, h).
    """
    h = LL / n_land
    n = n_land + int(round(LG / h))
    refl = lambda j: -j if j < 0 else (2 * n - j if j > n else j)
    K = 4.0 * np.eye(n + 1)
    for i in range(n + 1):
        for off, c in zip(range(-2, 3), (1, -4, 6, -4, 1)):
            K[i, refl(i + off)] += c / h**4
    active = {n_land}
    for _ in range(300):
        M, rhs = K.copy(), -gamma * np.ones(n + 1)
        for i in active:
            M[i], M[i, i], rhs[i] = 0.0, 1.0, 0.0
        w = np.linalg.solve(M, rhs)
        lam = K @ w + gamma
        new = {i for i in range(n_land + 1)
               if (i in active and lam[i] > 0) or (i not in active and w[i] < 0)}
        if new == active:
            return sorted(active), lam * h, h
        active = new
    raise AssertionError("active set did not converge")


# --- 1. the text's statements ---------------------------------------------------------

@pytest.mark.parametrize("tension", [0.05, 0.25, 1.0, 4.0])
@pytest.mark.parametrize("LL, LG, state", [(0.5, 1.0, 1), (1.0, 1.5, 2), (1.0, 0.5, 3)])
def test_text_states_independent_of_tension(LL, LG, state, tension):
    r = barred(LL, LG, tension)
    assert r.state == state
    assert r.LL_bar == pytest.approx(LL) and r.LG_bar == pytest.approx(LG)
    assert (r.half_patch_width > 0) == (state == 3)


@pytest.mark.parametrize("LG, state", [(0.13, 3), (0.23, 3), (0.36, 3), (0.51, 2), (0.55, 2),
                                       (0.59, 2), (1.07, 1), (1.52, 1), (2.07, 1), (2.5, 1)])
def test_figure_3_5_states(LG, state):
    """Fig. 3.5, LL = 0.5: CS-3 for narrow grooves, CS-2 over a band, CS-1 for wide ones."""
    assert barred(0.5, LG).state == state


def test_cs2_at_1_1p5_is_a_genuine_line_contact():
    """The text's CS-2 at (1, 1.5) is not a degenerate boundary point.

    CS-2 holds on a band of (LL, LG) bounded by w''(0) = 0 (a patch opens, CS-3) and
    Vi = 0 (the centre lifts off, CS-1).  At (1, 1.5) both margins are clearly positive:
    Vi = 0.090 Gamma, w''(0) = 0.054 Gamma / C; no patch root exists on (0, LL).
    """
    r = barred(1.0, 1.5)
    assert r.state == 2 and r.half_patch_width == 0.0
    assert r.inner_force_bar / r.Gamma == pytest.approx(0.0903, abs=5e-4)
    curvature = r.deflection(0.0, 2) * r.C / r.Gamma
    assert curvature == pytest.approx(0.0538, abs=5e-4)
    h = 1e-3 * r.C  # w ~ w''(0) y^2 / 2 near the centre: quadratic, not cubic
    assert r.deflection(2 * h) / r.deflection(h) == pytest.approx(4.0, rel=2e-3)


@pytest.mark.parametrize("LL, LG", [(0.5, 1.0), (1.0, 1.5), (1.0, 0.5), (0.5, 0.55), (0.5, 0.25)])
def test_against_finite_difference_obstacle_problem(LL, LG):
    r = barred(LL, LG)
    nodes, force, h = fd_obstacle(LL, LG, r.Gamma)
    centre = [i for i in nodes if i < 100]
    fd_state = 1 if not centre else (2 if centre == [0] else 3)
    assert fd_state == r.state
    assert force[100] == pytest.approx(r.corner_force_bar, rel=1e-3)
    q_fd = force[0] / 2 * (0 in nodes) + sum(force[i] for i in nodes if i > 0)
    assert q_fd == pytest.approx(r.q_bar, rel=1e-4)
    if r.state == 3:
        assert abs(max(centre) * h - r.a_bar) < 2 * h
    if r.state == 2:
        assert force[0] / 2 == pytest.approx(r.inner_force_bar, rel=2e-3)


@pytest.mark.parametrize("LL, LG", [(0.5, 1.0), (1.0, 1.5), (1.0, 0.5)])
def test_deflection_linear_in_tension(LL, LG):
    r1, r3 = barred(LL, LG, 0.2), barred(LL, LG, 0.6)
    y = np.linspace(-3 * (LL + LG), 3 * (LL + LG), 301) * C_TAPE
    w1 = r1.deflection(y)
    np.testing.assert_allclose(r3.deflection(y), 3 * w1, rtol=1e-9, atol=1e-11 * abs(w1).max())
    assert r3.corner_force == pytest.approx(3 * r1.corner_force, rel=1e-10)
    assert r3.land_line_load == pytest.approx(3 * r1.land_line_load, rel=1e-10)
    assert r3.half_patch_width == pytest.approx(r1.half_patch_width, rel=1e-8, abs=1e-18)


# --- 2. Table 3.2 ---------------------------------------------------------------------
# Reading (PHYSICS.md): E* = E/(1 - nu^2) in D and Ds, full widths, first (Vc, Vi) pair in
# N/m, second pair barred (forces in N/m = barred * D / C^2).

@pytest.mark.parametrize("groove_um, state, vc, vi, vc_bar, vi_bar", [
    (50, 2, 0.120, 0.01, 0.025, 0.0028),   # got Vc 0.1181, Vi 0.0131, 0.02482, 0.00276
    (100, 1, 0.200, 0.0, 0.042, 0.0),      # got 0.1965, 0.0413
    (200, 1, 0.327, 0.0, 0.069, 0.0),      # got 0.3192, 0.0671
])
def test_table_3_2_tape(groove_um, state, vc, vi, vc_bar, vi_bar):
    r = dry_contact(tension=0.25, land_width=50e-6, groove_width=groove_um * 1e-6, **TAPE)
    assert r.state == state
    assert r.corner_force == pytest.approx(vc, rel=0.03)
    assert r.corner_force_bar == pytest.approx(vc_bar, rel=0.03)
    if state == 2:
        assert r.inner_force_bar == pytest.approx(vi_bar, rel=0.03)
        assert round(r.inner_force, 2) == vi  # the table gives one digit: 0.0131 -> 0.01
    else:
        assert r.inner_force == 0.0


def test_table_3_2_tape_500um_row_not_reachable():
    """Row 2LG = 500 um (Vc 0.486 N/m) exceeds every CS-1 corner force of this tape.

    The closed form gives CS-1 with Vc = 0.434 N/m (10.8 % below the table); Vc(LG) peaks at
    0.441 N/m near 2LG = 420 um and tends to 0.405 N/m for very wide grooves.
    """
    r = dry_contact(tension=0.25, land_width=50e-6, groove_width=500e-6, **TAPE)
    assert r.state == 1
    assert r.corner_force == pytest.approx(0.4337, rel=1e-3)
    widths = np.linspace(300e-6, 900e-6, 61).tolist() + [5e-3, 0.1]
    peak = max(dry_contact(tension=0.25, land_width=50e-6, groove_width=g, **TAPE).corner_force
               for g in widths)
    assert peak < 0.92 * 0.486


PET = dict(E=4e9, nu=0.3, thickness=100e-6, radius=75e-3, tension=44.0, width=1.0)


@pytest.mark.parametrize("groove_um, state, vc, vi, vc_bar", [
    (150, 2, 0.079, 8.8e-3, 9.4e-4),   # got 0.0792, 0.00880, 9.36e-4
    (250, 1, 0.117, 0.0, 1.4e-3),      # got 0.1173, 1.387e-3
    (500, 1, 0.190, 0.0, 2.3e-3),      # got 0.1907, 2.254e-3
    (1000, 1, 0.324, 0.0, 4.0e-3),     # got 0.3372 (+4.1 %), 3.986e-3 (-0.3 %)
])
def test_table_3_2_pet_web(groove_um, state, vc, vi, vc_bar):
    """PET web column.  The table's 2LG = 1000 um row is inconsistent with itself:
    its barred 4.0e-3 times D/C^2 = 84.6 N/m is 0.338 N/m, not 0.324; the closed form
    matches the barred value (0.3 %) and is 4.1 % above the N/m value.  The table's
    barred Vi of the first row (2e-3) contradicts its own 8.8e-3 N/m (= 1.04e-4 barred);
    only the N/m value is checked."""
    r = dry_contact(land_width=150e-6, groove_width=groove_um * 1e-6, **PET)
    assert r.state == state
    assert r.corner_force == pytest.approx(vc, rel=0.05 if groove_um == 1000 else 0.03)
    assert r.corner_force_bar == pytest.approx(vc_bar, rel=0.03)
    assert r.inner_force == pytest.approx(vi, rel=0.03)


# --- 3. consistency -------------------------------------------------------------------

GRID = [(LL, LG) for LL in (0.05, 0.3, 0.5, 1.0, 2.5) for LG in (0.05, 0.3, 0.55, 1.0, 3.0, 20.0)]


@pytest.mark.parametrize("LL, LG", GRID)
def test_force_balance_and_corner(LL, LG):
    r = barred(LL, LG)
    assert r.force_balance_residual < 1e-9
    q = r.Gamma * (LL + LG) + 4 * _trapezoid(r.deflection(np.linspace(0, LL + LG, 20001) * r.C),
                                           dx=(LL + LG) / 20000) / r.C
    assert q == pytest.approx(r.q_bar, rel=1e-5, abs=1e-9 * r.Gamma)
    assert r.land_line_load == pytest.approx(2 * r.q_bar * r.D / r.C**2, rel=1e-12)
    yc, eps = LL * r.C, 1e-9 * r.C
    scale = r.Gamma * r.C  # size of w
    assert abs(r.deflection(yc)) < 1e-12 * scale
    assert abs(r.deflection(yc + eps)) < 1e-8 * scale
    for k in (1, 2):
        left, right = r.deflection(yc - eps, k), r.deflection(yc + eps, k)
        assert right == pytest.approx(left, rel=1e-6, abs=1e-6 * scale / r.C**k)
    jump = r.deflection(yc + eps, 3) - r.deflection(yc - eps, 3)
    assert jump * r.D == pytest.approx(r.corner_force, rel=1e-6)
    assert r.corner_force > 0 and r.inner_force >= 0


def test_grid_covers_all_states():
    assert {barred(LL, LG).state for LL, LG in GRID} == {1, 2, 3}


@pytest.mark.parametrize("LL, LG", [(0.5, 1.0), (1.0, 1.5), (1.0, 0.5), (0.3, 20.0)])
def test_deflection_periodic_symmetric_and_signed(LL, LG):
    r = barred(LL, LG)
    pitch = 2 * (LL + LG) * r.C
    y = np.linspace(0.0, pitch, 997)
    w = r.deflection(y)
    assert w.shape == y.shape and isinstance(r.deflection(0.1 * pitch), float)
    for k in (-3, -1, 1, 2, 7):
        np.testing.assert_allclose(r.deflection(y + k * pitch), w, rtol=1e-8, atol=1e-12 * r.C)
    np.testing.assert_allclose(r.deflection(-y), w, rtol=1e-12, atol=0)
    mid = pitch / 2  # groove centre
    np.testing.assert_allclose(r.deflection(mid - y / 2), r.deflection(mid + y / 2),
                               rtol=1e-8, atol=1e-12 * r.C)
    land = np.linspace(r.half_patch_width, LL * r.C, 400)[1:-1]
    groove = np.linspace(LL, LL + 2 * LG, 400)[1:-1] * r.C
    assert np.all(r.deflection(land) > 0)
    assert np.all(r.deflection(groove) < 0)
    if r.state == 3:
        assert np.all(r.deflection(np.linspace(0, r.half_patch_width, 50)) == 0)


def test_too_narrow_cell_raises():
    """Widths far below C: w ~ Gamma (LL + LG)^4 is lost against -Gamma/4 in round-off."""
    with pytest.raises(RuntimeError, match="too narrow"):
        barred(1e-3, 1e-3)


@pytest.mark.parametrize("name, value", [
    ("E", 0.0), ("E", -1.0), ("nu", 0.5), ("nu", -1.0), ("nu", float("nan")),
    ("thickness", float("inf")), ("radius", 0.0), ("tension", -0.1), ("width", float("nan")),
    ("land_width", 0.0), ("groove_width", -1e-6), ("E", "abc"),
])
def test_bad_input(name, value):
    args = dict(tension=0.25, land_width=50e-6, groove_width=100e-6, **TAPE)
    args[name] = value
    with pytest.raises(ValueError, match=name):
        dry_contact(**args)
