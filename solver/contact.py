"""Tape-land contact laws.

Asperity law (Eq. 2.5.4): pc(h) = P0 (1 - h/sigma)^2 for h < sigma, 0 otherwise, with h the
clearance to the land plane; it acts on land cells only. Rigid (Signorini) limit: h >= 0 at
every land node, imposed as variable bounds of a PETSc SNES variational inequality; the contact
pressure is then the reaction (the residual at the active nodes).
"""
from __future__ import annotations

import numpy as np
import ufl


def asperity_pressure(h, compliance, engagement_height):
    """pc(h) [Pa] of the asperity law (UFL; C1 at h = sigma)."""
    gap = 1 - h / engagement_height
    return ufl.conditional(ufl.lt(h, engagement_height), compliance * gap**2, 0)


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
