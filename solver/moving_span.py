r"""Free vibration of a tensioned, axially moving span between two simple supports (closed forms).

The flat span of the tape away from the roller (no wrap, no air, no contact) obeys, per unit
width, in the fixed frame (PHYSICS.md, the tape equation with its right-hand side zero):

    rhoA (w_tt + 2 V w_xt + V^2 w_xx) + D w'''' - T' w_xx = 0,   w = w'' = 0 at x = 0, L.

Moving string (D = 0), exact (Mote 1965; Wickert & Mote, J. Appl. Mech. 57 (1990) 738-744,
Eq. 23): with the wave speed ``c = sqrt(T' / rhoA)``

    omega_n = n pi (c^2 - V^2) / (c L),   f_n = n / (2 L) sqrt(T' / rhoA) (1 - V^2 rhoA / T'),

and the mode is travelling-wave shaped, ``w = sin(n pi x / L) cos(omega_n t + kappa_n x)`` with
``kappa_n = n pi V / (c L)`` (a superposition of the waves e^{i omega (t + x/(c - V))} and
e^{i omega (t - x/(c + V))} that vanishes at both supports). A pure sine is not a mode once V > 0.

Moving beam (D > 0): no closed form; :func:`beam_frequency` solves the gyroscopic eigenproblem
``M q'' + G q' + K q = 0`` of the Galerkin expansion on the simply supported sines (the exact
modes at V = 0, where it returns ``f_n^2 = f_string^2 + (n pi / L)^4 D / (4 pi^2 rhoA)``);
``modes`` = 64 converges it to 1e-6 relative for the tape spans here. For the Table 4.1 tape
the bending correction is about 3e-4 of f_1, the speed effect V^2/c^2 = 0.6 % at 6 m/s.
"""
from __future__ import annotations

import numpy as np


def wave_speed(tension_per_width: float, mass_per_area: float) -> float:
    """c = sqrt(T' / rhoA) [m/s]."""
    return float(np.sqrt(tension_per_width / mass_per_area))


def string_frequency(n: int, length: float, tension_per_width: float, mass_per_area: float,
                     speed: float) -> float:
    """f_n [Hz] of the axially moving string: n/(2L) c (1 - V^2/c^2)."""
    c = wave_speed(tension_per_width, mass_per_area)
    if not 0 <= speed < c:
        raise ValueError(f"speed = {speed:g} m/s must lie in [0, c = {c:g} m/s) (supercritical)")
    return n / (2 * length) * c * (1 - speed**2 / c**2)


def string_mode(n: int, length: float, tension_per_width: float, mass_per_area: float,
                speed: float, x: np.ndarray, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(w, w_t) of mode n of the moving string with unit amplitude at time t (arrays over x)."""
    c = wave_speed(tension_per_width, mass_per_area)
    omega = 2 * np.pi * string_frequency(n, length, tension_per_width, mass_per_area, speed)
    kappa = n * np.pi * speed / (c * length)
    shape = np.sin(n * np.pi * x / length)
    phase = omega * t + kappa * x
    return shape * np.cos(phase), -omega * shape * np.sin(phase)


def beam_frequency(n: int, length: float, tension_per_width: float, mass_per_area: float,
                   speed: float, bending_rigidity: float, modes: int = 64) -> float:
    """f_n [Hz] of the axially moving, tensioned beam strip (bending rigidity D [N m] per unit
    width), simply supported: Galerkin on ``modes`` sines, eigenvalues of the gyroscopic system."""
    L, rhoA, D = length, mass_per_area, bending_rigidity
    k = np.arange(1, modes + 1)
    beta = k * np.pi / L
    M = np.diag(np.full(modes, rhoA * L / 2))
    K = np.diag(L / 2 * ((tension_per_width - rhoA * speed**2) * beta**2 + D * beta**4))
    i, j = np.meshgrid(k, k, indexing="ij")
    odd = (i + j) % 2 == 1
    # G_ij = 2 rhoA V int_0^L sin(i pi x/L) d/dx sin(j pi x/L) dx = 2 rhoA V (j pi/L) int sin_i cos_j
    with np.errstate(divide="ignore", invalid="ignore"):
        sin_cos = np.where(odd, L / np.pi * 2 * i / (i**2 - j**2), 0.0)
    G = 2 * rhoA * speed * (j * np.pi / L) * sin_cos
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((modes, modes)), np.eye(modes)], [-Minv @ K, -Minv @ G]])
    omega = np.sort(np.abs(np.linalg.eigvals(A).imag))[::2]
    return float(omega[n - 1] / (2 * np.pi))
