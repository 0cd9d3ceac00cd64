"""Tape-land contact laws.

Asperity law (Eq. 2.5.4): pc(h) = P0 (1 - h/sigma)^2 for h < sigma, 0 otherwise, with h the
clearance to the land plane; it acts on land cells only.

Rigid (Signorini) limit h >= 0: the same quadratic law with its zero at h = 0,
pc = P_PEN (h / delta)^2 for h < 0, driven through decreasing depths ``PENALTY_DEPTHS`` (a
continuation in stiffness, each step a few Newton iterations). At the last depth a land that
carries pressure p sinks delta sqrt(p / P_PEN) into it: 0.9 nm at 1e6 Pa, which changes the
land loads by Ds * penetration / BWP ~ 0.02 % on the Ch. 5 tape; the summary reports the worst
penetration. Optionally (``numerics.rigid_vi``) a PETSc SNES variational inequality
(vinewtonrsls, bounds on the land nodes) then enforces h >= 0 exactly at the nodes, its contact
pressure being the reaction. We measured that the active-set Newton, started cold, cycles at the
edges of contact patches (CS-3), and sometimes even from the penalty solution: the C0-IP plate
matrix is not an M-matrix; it converges reliably for corner contact (CS-1).
"""
from __future__ import annotations

import numpy as np
import ufl


def asperity_pressure(h, compliance, engagement_height):
    """pc(h) [Pa] of the asperity law (UFL; C1 at h = sigma)."""
    gap = 1 - h / engagement_height
    return ufl.conditional(ufl.lt(h, engagement_height), compliance * gap**2, 0)


PENALTY_PRESSURE = 1e6                           # P_PEN [Pa]
PENALTY_DEPTHS = (90e-9, 9e-9, 0.9e-9)  # delta [m], softest first


def penalty_pressure(h, pressure, depth):
    """pc(h) [Pa] of the penalty law, zero for h >= 0 (UFL; C1 at h = 0)."""
    return ufl.conditional(ufl.lt(h, 0), pressure * (h / depth) ** 2, 0)


def penalty_clearance(pressure: float, depth: float, penalty: float = PENALTY_PRESSURE) -> float:
    """The (negative) clearance h [m] at which the penalty law carries ``pressure`` [Pa]."""
    return -depth * np.sqrt(pressure / penalty)


def asperity_clearance(pressure: float, compliance: float, engagement_height: float) -> float:
    """The clearance h [m] at which the asperity law carries ``pressure`` [Pa]."""
    return engagement_height * (1 - np.sqrt(pressure / compliance))


def guide_recess(x, wrap_start: float, wrap_end: float, radius: float):
    """delta_x: how far the roller surface lies below the straight tape outside the wrap [m].

    Zero inside the wrap; sqrt(R^2 + d^2) - R at the distance d to the nearer tangency line.
    Works on numpy arrays and on UFL expressions of x.
    """
    if isinstance(x, np.ndarray):
        d = np.maximum(np.maximum(wrap_start - x, x - wrap_end), 0.0)
        return np.sqrt(radius**2 + d**2) - radius
    d = ufl.max_value(ufl.max_value(wrap_start - x, x - wrap_end), 0.0)
    return ufl.sqrt(radius**2 + d**2) - radius
