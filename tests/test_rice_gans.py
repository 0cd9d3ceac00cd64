"""Tests of the Rice & Gans closed-form traction (solver/rice_gans.py, source Eq. 1.5.1-1.5.11)."""
import math

import numpy as np
import pytest

from solver.analytic import rice_gans

# Tape and roller of the traction maps (Table 5.1); groove depth, asperity height, friction
# and wrap are not in the table: plausible values.
TAPE = dict(groove_depth=50e-6, width=12.7e-3, radius=7.615e-3, wrap_angle=math.radians(105),
            friction=0.3, asperity_height=0.5e-6, thickness=6.4e-6, density=3000.0, E=9e9,
            nu=0.3)
# (full land, full groove) widths [m] of Fig. 5.9-5.15 and of the experiment
CELLS = [(50e-6, 50e-6), (50e-6, 450e-6), (600e-6, 50e-6), (300e-6, 300e-6), (137e-6, 245e-6)]
SPEEDS = np.linspace(0.0, 8.0, 33)


def tape(**kw):
    """rice_gans on TAPE with keyword overrides."""
    return rice_gans(**{**TAPE, **kw})


# --- limits the equations imply --------------------------------------------------------

@pytest.mark.parametrize("Lw, Gw", CELLS)
@pytest.mark.parametrize("tension", [0.3, 0.7])
def test_zero_speed_keeps_the_wrap_and_the_capstan_law(Lw, Gw, tension):
    """V = 0: Pa = 0, theta* = 0, theta_eff = theta, T_high0 = T_low0 exp(f theta), fe = f."""
    r = tape(land_width=Lw, groove_width=Gw, speed=0.0, tension=tension)
    assert r.air_pressure == 0.0 and r.theta_star == 0.0 and r.centripetal == 0.0
    assert r.theta_eff == TAPE["wrap_angle"]
    assert r.T_low0 == pytest.approx(tension / TAPE["width"], rel=1e-15)
    assert r.T_high0 == pytest.approx(r.T_low0 * math.exp(0.3 * TAPE["wrap_angle"]), rel=1e-12)
    assert r.effective_friction == pytest.approx(TAPE["friction"], rel=1e-12)
    assert r.traction == pytest.approx(1.0, rel=1e-12)
    assert not r.wrap_lost and not r.airborne


@pytest.mark.parametrize("Lw, Gw", CELLS)
@pytest.mark.parametrize("tension", [0.3, 0.5, 0.7])
def test_traction_falls_with_speed(Lw, Gw, tension):
    r = tape(land_width=Lw, groove_width=Gw, speed=SPEEDS, tension=tension)
    assert np.all(np.diff(r.effective_friction) <= 1e-15)
    assert np.all(np.diff(r.theta_eff) <= 0.0)
    assert np.all(np.diff(r.theta_star) >= 0.0)
    assert r.traction[-1] < r.traction[1] < r.traction[0] == pytest.approx(1.0)
    assert np.all((r.traction >= 0.0) & (r.traction <= 1.0 + 1e-12))


@pytest.mark.parametrize("Lw, Gw", CELLS)
@pytest.mark.parametrize("speed", [0.5, 2.0, 6.0])
def test_traction_rises_with_tension(Lw, Gw, speed):
    tensions = np.linspace(0.1, 1.0, 19)
    r = tape(land_width=Lw, groove_width=Gw, speed=speed, tension=tensions)
    assert np.all(np.diff(r.effective_friction) >= -1e-15)
    assert r.effective_friction[-1] > r.effective_friction[0]


@pytest.mark.parametrize("Lw, Gw, tension", [(600e-6, 50e-6, 0.3), (600e-6, 50e-6, 0.7),
                                             (300e-6, 300e-6, 0.1)])
def test_complete_loss_of_wrap_when_theta_star_reaches_one(Lw, Gw, tension):
    """theta_eff = (1 - theta*) theta below theta* = 1, exactly 0 (no traction) at and above."""
    r = tape(land_width=Lw, groove_width=Gw, speed=np.linspace(0, 20, 81), tension=tension)
    lost = r.theta_star >= 1.0
    assert lost.any() and (~lost).any()                 # the sweep crosses theta* = 1
    theta = TAPE["wrap_angle"]
    assert np.allclose(r.theta_eff[~lost], (1.0 - r.theta_star[~lost]) * theta, rtol=1e-14)
    assert np.all(r.theta_eff[lost] == 0.0) and np.all(r.wrap_lost == lost)
    assert np.all(r.effective_friction[lost] == 0.0) and np.all(r.delta_T[lost] == 0.0)
    assert np.all(r.effective_friction[~lost] > 0.0)


def test_air_pressure_above_wrap_pressure_is_airborne_without_nan():
    """Tiny tension: Pa R + rho c V^2 > T_low0, the web floats: no traction, no NaN."""
    with np.errstate(all="raise"):
        r = tape(land_width=600e-6, groove_width=50e-6, speed=8.0, tension=1e-3)
    assert r.air_pressure * TAPE["radius"] > r.T_low0 and r.airborne and r.wrap_lost
    assert r.squeeze_pressure < 0.0 and math.isinf(r.squeeze_time) and math.isinf(r.theta_star)
    assert r.theta_eff == 0.0 and r.effective_friction == 0.0 and r.T_high0 == r.T_low0


def test_capstan_relation_holds_for_the_returned_tensions():
    """(T_high - Pa R)/(T_low - Pa R) = exp(f theta_eff) and fe = ln(T_high0/T_low0)/theta."""
    r = tape(land_width=300e-6, groove_width=300e-6, speed=SPEEDS, tension=0.5)
    c, rho, R = TAPE["thickness"], TAPE["density"], TAPE["radius"]
    T_high = r.T_high0 - rho * c * SPEEDS ** 2
    T_low = r.T_low0 - rho * c * SPEEDS ** 2
    ratio = (T_high - r.air_pressure * R) / (T_low - r.air_pressure * R)
    assert np.allclose(ratio, np.exp(TAPE["friction"] * r.theta_eff), rtol=1e-13)
    assert np.allclose(r.effective_friction * TAPE["wrap_angle"],
                       np.log(r.T_high0 / r.T_low0), rtol=1e-13, atol=1e-16)


# --- hand-computed cases ----------------------------------------------------------------

HAND = dict(land_width=700e-6, groove_width=100e-6, groove_depth=200e-6, speed=2.0,
            tension=0.5, width=0.0125, radius=0.01, wrap_angle=math.pi / 2, friction=0.3,
            asperity_height=1e-6, thickness=1e-5, density=1000.0, E=1.2e10, nu=0.0,
            viscosity=1.8e-5)


def test_hand_computed_case():
    """Every step by hand, SI units; numbers rounded to 7 digits.

    T_low0 = 0.5 N / 0.0125 m                         = 40 N/m
    G/(G+L) = 100/800 = 1/8, cube root 1/2:  h_eff = 200 um / 2 = 1e-4 m
    Pa = 3.094 * 1.8e-5 * 2 * sqrt(0.01) / (1e-4)^1.5 = 3.094 * 3.6e-5 * 0.1 / 1e-6
                                                      = 11.1384 Pa
    rho c V^2 = 1000 * 1e-5 * 4                       = 0.04 N/m
    K = 0.04 + 11.1384 * 0.01                         = 0.151384 N/m
    squeeze pressure = (40 - 0.151384) / 0.01         = 3984.8616 Pa
    L_F = 700/800                                     = 0.875
    dt = 1.8e-5 * (7e-4)^2 * 0.875 / (2 * 3984.8616 * (1e-6)^2)
       = 7.7175e-12 / 7.9697232e-9                    = 9.683523e-4 s
    theta* = 9.683523e-4 * 2 / (0.01 * pi/2) = 1.9367046e-3 / 0.015707963
                                                      = 0.1232944
    theta_eff = (1 - 0.1232944) * 1.5707963           = 1.377126 rad
    exp(0.3 * 1.377126) = exp(0.4131378)              = 1.511553
    T_high0 = 0.151384 + 39.848616 * 1.511553         = 60.38469 N/m
    fe = ln(60.38469 / 40) / 1.5707963 = 0.4118525 / 1.5707963
                                                      = 0.2621957;  fe / f = 0.8739858
    D = 1.2e10 * (1e-5)^3 / 12                        = 1e-6 N m
    B = (40 / 0.01) * (8e-4)^4 / (1e-5 * 1e-6) = 4000 * 4.096e-13 / 1e-11
                                                      = 163.84 > 38.4: not valid
    """
    r = rice_gans(**HAND)
    approx = lambda v: pytest.approx(v, rel=1e-6)  # noqa: E731
    assert r.T_low0 == approx(40.0)
    assert r.h_eff == approx(1e-4)
    assert r.air_pressure == approx(11.1384)
    assert r.centripetal == approx(0.04)
    assert r.squeeze_pressure == approx(3984.8616)
    assert r.land_fraction == approx(0.875)
    assert r.squeeze_time == approx(9.683523e-4)
    assert r.theta_star == approx(0.1232944)
    assert r.theta_eff == approx(1.377126)
    assert r.T_high0 == approx(60.38469)
    assert r.delta_T == approx(20.38469)
    assert r.effective_friction == approx(0.2621957)
    assert r.traction == approx(0.8739858)
    assert r.D == approx(1e-6)
    assert r.B == approx(163.84)
    assert r.valid is False


# B = (T/R) p^4 / (c D) with D = 1.2e10 (1e-5)^3 / 12 = 1e-6 N m, c D = 1e-11 N m^2 and the
# pitch p = 500 + 500 um = 1e-3 m, p^4 = 1e-12 m^4:  B = 0.1 m^2 * T/R.  T/R = 384 Pa, i.e.
# a tension of 384 * 0.01 m * 0.01 m = 0.0384 N, gives B = 384e-12 / 1e-11 = 38.4 exactly.
B_CASE = dict(HAND, land_width=500e-6, groove_width=500e-6, width=0.01, radius=0.01)


@pytest.mark.parametrize("factor, valid", [(1 - 1e-6, True), (1 + 1e-6, False),
                                           (0.5, True), (2.0, False)])
def test_bending_criterion_flips_at_38_4(factor, valid):
    r = rice_gans(**{**B_CASE, "tension": 0.0384 * factor})
    assert r.B == pytest.approx(38.4 * factor, rel=1e-12)
    assert r.valid is valid


def test_bending_criterion_with_the_groove_as_span_and_independent_of_speed():
    """Span G_w = 5e-4 m: p^4 = 6.25e-14 m^4, B = 384 * 6.25e-14 / 1e-11 = 2.4."""
    r = rice_gans(**{**B_CASE, "tension": 0.0384, "speed": SPEEDS}, bending_span="groove")
    assert np.allclose(r.B, 2.4, rtol=1e-12) and np.all(r.valid)


# --- arrays ------------------------------------------------------------------------------

def test_grid_evaluation_matches_scalar_calls():
    lands, grooves = np.array([50e-6, 300e-6, 600e-6]), np.array([50e-6, 600e-6])
    speeds, tensions = np.array([0.0, 0.5, 6.0]), np.array([0.3, 0.7])
    Lw, Gw, V, F = np.meshgrid(lands, grooves, speeds, tensions, indexing="ij")
    grid = tape(land_width=Lw, groove_width=Gw, speed=V, tension=F)
    lazy = tape(land_width=lands[:, None, None, None], groove_width=grooves[None, :, None, None],
                speed=speeds[None, None, :, None], tension=tensions)
    assert grid.traction.shape == grid.valid.shape == grid.B.shape == (3, 2, 3, 2)
    for field in ("traction", "theta_eff", "B", "valid"):
        assert np.array_equal(getattr(grid, field), getattr(lazy, field))
    for idx in np.ndindex(Lw.shape):
        one = tape(land_width=Lw[idx], groove_width=Gw[idx], speed=V[idx], tension=F[idx])
        assert isinstance(one.traction, float) and isinstance(one.valid, bool)
        # vectorised and scalar numpy maths may differ in the last bit
        assert grid.traction[idx] == pytest.approx(one.traction, rel=1e-14, abs=1e-300)
        assert grid.valid[idx] == one.valid


# --- bad input ---------------------------------------------------------------------------

@pytest.mark.parametrize("name, value, allowed", [
    ("land_width", -300e-6, r"\(0, inf\) m"),
    ("groove_width", 0.0, r"\(0, inf\) m"),
    ("groove_depth", -1e-6, r"\(0, inf\) m"),
    ("speed", -1.0, r"\[0, inf\) m/s"),
    ("speed", np.array([1.0, -2.0]), r"\[0, inf\) m/s"),
    ("tension", 0.0, r"\(0, inf\) N"),
    ("width", np.nan, r"\(0, inf\) m"),
    ("radius", math.inf, r"\(0, inf\) m"),
    ("wrap_angle", 7.0, r"\(0, 6.28319\] rad"),
    ("wrap_angle", 0.0, r"\(0, 6.28319\] rad"),
    ("friction", 0.0, r"\(0, inf\) -"),
    ("asperity_height", -1e-7, r"\(0, inf\) m"),
    ("thickness", 0.0, r"\(0, inf\) m"),
    ("density", -1.0, r"\[0, inf\) kg/m\^3"),
    ("E", -9e9, r"\(0, inf\) Pa"),
    ("nu", 0.5, r"\(-1, 0.5\) -"),
    ("viscosity", 0.0, r"\(0, inf\) Pa s"),
])
def test_out_of_range_input_is_refused_with_name_value_and_range(name, value, allowed):
    kw = dict(TAPE, land_width=300e-6, groove_width=300e-6, speed=2.0, tension=0.5)
    kw[name] = value
    bad = float(value if np.ndim(value) == 0 else value[1])
    with pytest.raises(ValueError, match=rf"^{name} = {bad!r}.*allowed range {allowed}"):
        rice_gans(**kw)


@pytest.mark.parametrize("name, value", [("speed", "6 m/s"), ("tension", True),
                                         ("radius", 1j)])
def test_non_real_input_is_refused(name, value):
    kw = dict(TAPE, land_width=300e-6, groove_width=300e-6, speed=2.0, tension=0.5)
    kw[name] = value
    with pytest.raises(ValueError, match=rf"^{name} = .*expected a real number"):
        rice_gans(**kw)


def test_unknown_bending_span_is_refused():
    with pytest.raises(ValueError, match="bending_span = 'land'.*'pitch', 'groove'"):
        rice_gans(**HAND, bending_span="land")
