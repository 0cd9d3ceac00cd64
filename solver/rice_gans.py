r"""Rice & Gans closed-form traction of a web on a grooved roller (source Eq. 1.5.1-1.5.11).

Model (SI units throughout; tensions per unit width ``T`` in N/m)
---------------------------------------------------------------
* capstan definition of the effective friction coefficient (1.5.1)::

      fe = (1/theta) ln(T_high0 / T_low0),   T_low0 = T_high0 - dT;

* capstan law with the air film and the centripetal load (1.5.2, 1.5.3)::

      (T_high - Pa R) / (T_low - Pa R) = exp(f theta_eff),
      T_high = T_high0 - rho c V^2,  T_low = T_low0 - rho c V^2;

* steady foil-bearing air pressure (1.5.4) and effective spacing of the grooved roller
  (1.5.5, 1.5.6)::

      Pa = 3.094 mu V R^(1/2) / h_eff^(3/2),   h_eff = G_D (G_w / (G_w + L_w))^(1/3);

* squeeze-film time from a large initial spacing down to the asperity tops (1.5.7), its ratio
  to the transit time of the wrap (1.5.8) and the effective wrap angle (1.5.9)::

      dt = mu L_w^2 L_F / (2 (T/R - Pa) a^2),   L_F = L_w / (L_w + G_w),
      theta* = dt V / (R theta),
      theta_eff = (1 - theta*) theta  if theta* < 1,  else 0;

* range of validity, a web stiff across the grooves (1.5.10, 1.5.11)::

      B = (T/R) (1/N)^4 / (c D) < 38.4,   D = E c^3 / (12 (1 - nu^2)).

Interpretations (the source text is garbled; see also the README)
-----------------------------------------------------------------
1. ``tension`` is the LOW-side (downstream) tension at incipient slip, ``T_low0``, given as a
   force [N] over the web ``width`` [m] like ``dry_contact``: ``T_low0 = tension / width``.  The
   model returns the largest upstream tension ``T_high0`` the roller holds and ``fe``.
2. The ``T`` of the squeeze pressure (1.5.7) is the effective low-side tension, so the squeeze
   pressure is ``(T_low - Pa R) / R = (T_low0 - rho c V^2) / R - Pa``, the same net wrap load as
   the denominator of (1.5.2).  The text writes only ``T/R - Pa``; the low side is the side of
   least wrap pressure, so this is the conservative choice.  Where the squeeze pressure is
   ``<= 0`` the web rides on air (``airborne``): ``dt = theta* = inf``, ``theta_eff = 0``.
3. ``1/N`` in (1.5.10) is a length: the groove pitch ``L_w + G_w`` (``N`` = grooves per metre
   of roller length; the text says "number of grooves", which leaves ``B`` dimensional).
   ``bending_span="groove"`` uses the groove width ``G_w`` (the unsupported span) instead.
4. The denominator of (1.5.10) is ``c D`` as the garbled text shows, not ``D`` alone:
   ``(T/R) p^4 / D`` is a length [m] and could not be compared with 38.4, while
   ``(T/R) p^4 / (c D)`` is dimensionless and equals ``384 w_max / c`` with
   ``w_max = q p^4 / (384 D)`` the mid-span deflection of a clamped strip of span ``p`` under
   ``q = T/R``: ``B < 38.4`` means the web bends into a groove by less than ``c/10``.  ``B``
   uses the static low-side load ``T_low0 / R`` (no air, no centripetal term), so it does not
   depend on the speed.
5. ``L_w``, ``G_w`` are FULL land and groove widths (``2LL``, ``2LG`` of the scene tables),
   ``G_D`` the groove depth; the land spacing is taken as zero in (1.5.5) (that gives 1.5.6),
   the initial spacing ``h_i >> a`` so ``1/h_i^2`` is dropped from the squeeze time, and ``a``
   is the asperity height [m].  ``V`` in (1.5.4) is the web speed, as the text writes it.
   That is the foil-bearing result ``h0 = 0.643 R (6 mu U / T)^(2/3)`` rearranged for
   ``U = V``, one moving surface; with the roller turning with the web, this project's
   Reynolds equation has ``U = Vt + Vr = 2 V`` (PHYSICS.md, classical limit), which would
   double ``Pa``.  The text's form is kept: it is the model compared against, not this
   project's film.
6. The traction coefficient is ``fe / f``: 1 at rest (no air, full wrap), 0 when all wrap is
   lost.  ``valid`` is ``B < 38.4`` (strict); the result is still computed where it is False.

Evaluating over a grid
----------------------
Every numeric argument may be an array; they are broadcast together (numpy rules) and every
field of the result has the broadcast shape (plain ``float``/``bool`` if all are scalars)::

    Lw, Gw, V, F = np.meshgrid(lands, grooves, speeds, tensions, indexing="ij")
    r = rice_gans(land_width=Lw, groove_width=Gw, speed=V, tension=F, ...)
    r.traction[i, j, k, l]     # land i, groove j, speed k, tension l

or, without copies, ``land_width=lands[:, None, None, None]``, ``speed=speeds[None, None, :,
None]`` and so on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Union

import numpy as np

ArrayLike = Union[float, np.ndarray]
FloatOrArray = Union[float, np.ndarray]
BoolOrArray = Union[bool, np.ndarray]

FOIL_BEARING_COEFFICIENT = 3.094  # 6 * 0.643**1.5, Eq. 1.5.4
B_LIMIT = 38.4                    # Eq. 1.5.10
AIR_VISCOSITY = 1.81e-5           # Pa s (PHYSICS.md)

# name -> (lower, lower included, upper, upper included, unit)
_RANGES: dict[str, tuple[float, bool, float, bool, str]] = {
    "land_width": (0.0, False, math.inf, False, "m"),
    "groove_width": (0.0, False, math.inf, False, "m"),
    "groove_depth": (0.0, False, math.inf, False, "m"),
    "speed": (0.0, True, math.inf, False, "m/s"),
    "tension": (0.0, False, math.inf, False, "N"),
    "width": (0.0, False, math.inf, False, "m"),
    "radius": (0.0, False, math.inf, False, "m"),
    "wrap_angle": (0.0, False, 2.0 * math.pi, True, "rad"),
    "friction": (0.0, False, math.inf, False, "-"),
    "asperity_height": (0.0, False, math.inf, False, "m"),
    "thickness": (0.0, False, math.inf, False, "m"),
    "density": (0.0, True, math.inf, False, "kg/m^3"),
    "E": (0.0, False, math.inf, False, "Pa"),
    "nu": (-1.0, False, 0.5, False, "-"),
    "viscosity": (0.0, False, math.inf, False, "Pa s"),
}


def _range_text(lo: float, lo_in: bool, hi: float, hi_in: bool) -> str:
    """Interval notation, e.g. ``(0, inf)`` or ``(0, 6.28319]``."""
    return f"{'[' if lo_in else '('}{lo:g}, {hi:g}{']' if hi_in else ')'}"


def _checked(name: str, value: ArrayLike) -> np.ndarray:
    """Return ``value`` as a float array; raise ValueError naming it if an entry is out of range."""
    lo, lo_in, hi, hi_in, unit = _RANGES[name]
    allowed = f"allowed range {_range_text(lo, lo_in, hi, hi_in)} {unit}"
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"{name} = {value!r}: expected a real number or array of real "
                         f"numbers in SI units, {allowed}")
    arr = arr.astype(float)
    ok = np.isfinite(arr) & ((arr >= lo) if lo_in else (arr > lo)) \
        & ((arr <= hi) if hi_in else (arr < hi))
    if not np.all(ok):
        bad = float(arr[~ok].flat[0])  # a Python float: its repr is the same under NumPy 1 and 2
        where = "" if arr.ndim == 0 else f" (entry {np.argwhere(~ok)[0].tolist()})"
        raise ValueError(f"{name} = {bad!r}{where} is outside the {allowed}")
    return arr


@dataclass(frozen=True)
class RiceGans:
    """Result of :func:`rice_gans`; every field has the broadcast shape of the inputs.

    Attributes
    ----------
    effective_friction : fe [-], Eq. 1.5.1 with the predicted ``T_high0``.
    traction : fe / f [-], 1 at rest, 0 with all wrap lost.
    theta_eff : effective wrap angle [rad], Eq. 1.5.9.
    theta_star : squeeze time / wrap transit time [-], Eq. 1.5.8 (inf when airborne).
    squeeze_time : dt [s], Eq. 1.5.7 (inf when airborne).
    air_pressure : Pa [Pa] above ambient, Eq. 1.5.4.
    h_eff : effective web-roller spacing [m], Eq. 1.5.6.
    land_fraction : L_F = L_w / (L_w + G_w) [-].
    centripetal : rho c V^2 [N/m].
    squeeze_pressure : (T_low0 - rho c V^2)/R - Pa [Pa], the net load driving the squeeze.
    T_low0, T_high0 : low- and high-side tension per unit width at incipient slip [N/m].
    delta_T : T_high0 - T_low0 [N/m] (times ``width`` for newtons).
    B : cross-width bending stiffness number [-], Eq. 1.5.10 (interpretation 4).
    valid : B < 38.4, the model's stated range.
    wrap_lost : theta_eff == 0 (theta* >= 1 or airborne).
    airborne : squeeze_pressure <= 0 (air and centripetal load exceed the wrap pressure).
    D : bending rigidity [N m], Eq. 1.5.11.
    """

    effective_friction: FloatOrArray
    traction: FloatOrArray
    theta_eff: FloatOrArray
    theta_star: FloatOrArray
    squeeze_time: FloatOrArray
    air_pressure: FloatOrArray
    h_eff: FloatOrArray
    land_fraction: FloatOrArray
    centripetal: FloatOrArray
    squeeze_pressure: FloatOrArray
    T_low0: FloatOrArray
    T_high0: FloatOrArray
    delta_T: FloatOrArray
    B: FloatOrArray
    valid: BoolOrArray
    wrap_lost: BoolOrArray
    airborne: BoolOrArray
    D: FloatOrArray


def _bending_number(T: np.ndarray, R: np.ndarray, span: np.ndarray, c: np.ndarray,
                    E: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (B [-], D [N m]): ``B = (T/R) span^4 / (c D)``, Eq. 1.5.10-1.5.11."""
    D = E * c ** 3 / (12.0 * (1.0 - nu ** 2))
    return (T / R) * span ** 4 / (c * D), D


def _effective_wrap(Lw: np.ndarray, LF: np.ndarray, p_sq: np.ndarray, a: np.ndarray,
                    mu: np.ndarray, V: np.ndarray, R: np.ndarray,
                    theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (dt [s], theta* [-], theta_eff [rad]), Eq. 1.5.7-1.5.9; p_sq <= 0 means airborne."""
    airborne = p_sq <= 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = np.where(airborne, np.inf, mu * Lw ** 2 * LF / (2.0 * p_sq * a ** 2))
    # V = 0 is never airborne (p_sq = T_low0/R > 0), so inf * V never meets V = 0.
    theta_star = dt * V / (R * theta)
    theta_eff = np.where(theta_star < 1.0, (1.0 - theta_star) * theta, 0.0)
    return dt, theta_star, theta_eff


def _scalar(x: np.ndarray) -> FloatOrArray | BoolOrArray:
    """A 0-d array as a Python float/bool, anything else unchanged."""
    return x.item() if x.ndim == 0 else x


def rice_gans(*, land_width: ArrayLike, groove_width: ArrayLike, groove_depth: ArrayLike,
              speed: ArrayLike, tension: ArrayLike, width: ArrayLike, radius: ArrayLike,
              wrap_angle: ArrayLike, friction: ArrayLike, asperity_height: ArrayLike,
              thickness: ArrayLike, density: ArrayLike, E: ArrayLike, nu: ArrayLike,
              viscosity: ArrayLike = AIR_VISCOSITY,
              bending_span: Literal["pitch", "groove"] = "pitch") -> RiceGans:
    """Rice & Gans traction of a web on a grooved roller (closed form, Eq. 1.5.1-1.5.11).

    Parameters
    ----------
    All keyword only; floats or arrays, broadcast together; SI units.

    land_width, groove_width : full land / groove width L_w, G_w [m], > 0.
    groove_depth : G_D [m], > 0.
    speed : web speed V [m/s], >= 0.
    tension : low-side (downstream) web tension [N] over ``width``, > 0.
    width : web width [m], > 0.
    radius : roller radius R [m], > 0.
    wrap_angle : theta [rad], in (0, 2 pi].
    friction : static friction coefficient f [-], > 0.
    asperity_height : a [m], > 0.
    thickness : web thickness c [m], > 0.
    density : web mass density rho [kg/m^3], >= 0 (0 drops the centripetal term).
    E, nu : Young's modulus [Pa] > 0, Poisson's ratio [-] in (-1, 0.5).
    viscosity : air viscosity mu [Pa s], > 0; default 1.81e-5.
    bending_span : "pitch" (1/N = L_w + G_w, default) or "groove" (1/N = G_w) in B.

    Returns
    -------
    RiceGans
        Frozen dataclass: fe, fe/f, theta_eff, theta*, B, valid, ... (units in its docstring).
        The interpretations made of the garbled source are listed in the module docstring.

    Raises
    ------
    ValueError
        An argument is not real, not finite or outside its range (the message names the
        argument, the offending value and the allowed range), or ``bending_span`` is unknown.
    """
    if bending_span not in ("pitch", "groove"):
        raise ValueError(f"bending_span = {bending_span!r}: allowed values 'pitch', 'groove'")
    args = dict(land_width=land_width, groove_width=groove_width, groove_depth=groove_depth,
                speed=speed, tension=tension, width=width, radius=radius,
                wrap_angle=wrap_angle, friction=friction, asperity_height=asperity_height,
                thickness=thickness, density=density, E=E, nu=nu, viscosity=viscosity)
    x = dict(zip(args, np.broadcast_arrays(*(_checked(k, v) for k, v in args.items()))))
    Lw, Gw, R, V, theta, f = (x[k] for k in ("land_width", "groove_width", "radius", "speed",
                                             "wrap_angle", "friction"))
    T_low0 = x["tension"] / x["width"]
    h_eff = x["groove_depth"] * np.cbrt(Gw / (Gw + Lw))
    Pa = FOIL_BEARING_COEFFICIENT * x["viscosity"] * V * np.sqrt(R) / h_eff ** 1.5
    centripetal = x["density"] * x["thickness"] * V ** 2
    K = centripetal + Pa * R                      # load taken off both tensions in (1.5.2)
    p_sq = (T_low0 - K) / R
    LF = Lw / (Lw + Gw)
    dt, theta_star, theta_eff = _effective_wrap(Lw, LF, p_sq, x["asperity_height"],
                                                x["viscosity"], V, R, theta)
    delta_T = (T_low0 - K) * np.expm1(f * theta_eff)     # (1.5.2) solved; exactly 0 if wrap lost
    T_high0 = T_low0 + delta_T
    fe = np.log1p(delta_T / T_low0) / theta              # (1.5.1)
    B, D = _bending_number(T_low0, R, Lw + Gw if bending_span == "pitch" else Gw,
                           x["thickness"], x["E"], x["nu"])
    out = dict(effective_friction=fe, traction=fe / f, theta_eff=theta_eff,
               theta_star=theta_star, squeeze_time=dt, air_pressure=Pa, h_eff=h_eff,
               land_fraction=LF, centripetal=centripetal, squeeze_pressure=p_sq,
               T_low0=T_low0, T_high0=T_high0, delta_T=delta_T, B=B,
               valid=B < B_LIMIT, wrap_lost=theta_eff == 0.0, airborne=p_sq <= 0.0, D=D)
    return RiceGans(**{k: _scalar(np.asarray(v)) for k, v in out.items()})
