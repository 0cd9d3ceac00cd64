"""Integer tags of the physical groups written by :mod:`geometry.builders`.

Cell (surface) tags
    ``GROOVE``            every groove cell, full and partial grooves alike.
    ``LAND_BASE + k``     land ``k`` (k = 0 .. N-1, ordered by increasing y).

Facet (curve) tags
    ``SUPPORT_IN``        x = 0 (simple support, tape inlet side).
    ``SUPPORT_OUT``       x = Lx (simple support, tape outlet side).
    ``EDGE_LOW``          y = y_min, free tape edge (full-width model).
    ``EDGE_HIGH``         y = y_max, free tape edge (full-width model).
    ``SYMMETRY_LOW``      y = y_min, symmetry line (single-land cell).
    ``SYMMETRY_HIGH``     y = y_max, symmetry line (single-land cell).
"""

GROOVE = 1
LAND_BASE = 100
MAX_LANDS = 899  # land tags stay in 100 .. 998

SUPPORT_IN = 1
SUPPORT_OUT = 2
EDGE_LOW = 3
EDGE_HIGH = 4
SYMMETRY_LOW = 5
SYMMETRY_HIGH = 6

FACET_NAMES = {
    SUPPORT_IN: "support_in",
    SUPPORT_OUT: "support_out",
    EDGE_LOW: "edge_low",
    EDGE_HIGH: "edge_high",
    SYMMETRY_LOW: "symmetry_low",
    SYMMETRY_HIGH: "symmetry_high",
}


def land_tag(k: int) -> int:
    """Cell tag of land number ``k`` (0-based, ordered by increasing y)."""
    k = int(k)
    if not 0 <= k < MAX_LANDS:
        raise ValueError(f"land index k = {k} must be in [0, {MAX_LANDS})")
    return LAND_BASE + k


def is_land_tag(t: int) -> bool:
    """True if cell tag ``t`` marks a land (``LAND_BASE <= t < LAND_BASE + MAX_LANDS``)."""
    return LAND_BASE <= int(t) < LAND_BASE + MAX_LANDS


def land_index(t: int) -> int:
    """Inverse of :func:`land_tag`."""
    if not is_land_tag(t):
        raise ValueError(f"cell tag {t} is not a land tag")
    return int(t) - LAND_BASE


def land_name(k: int) -> str:
    """Physical-group name of land ``k``: ``'land_k'``."""
    return f"land_{int(k)}"
