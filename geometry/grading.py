"""1D graded node distributions (pure numpy, no gmsh)."""

import math

import numpy as np


def _end_sequences(length, h_a, h_b, h_max, growth):
    """Cell sizes grown from both ends (smaller candidate first) until they cover ``length``.

    Returns the list of sizes from a to b; their sum is >= ``length``.
    """
    left, right = [], []
    total = 0.0
    # past these exponents both sizes are at h_max: capped, growth ** n cannot overflow (it
    # did past about 709 / ln(growth) cells on one side, 1750 at growth 1.5)
    top_a, top_b = (_capped_exponent(h, h_max, growth) for h in (h_a, h_b))
    while total < length * (1.0 - 1e-12):
        na = min(h_a * growth ** min(len(left), top_a), h_max)
        nb = min(h_b * growth ** min(len(right), top_b), h_max)
        if na <= nb:
            left.append(na)
            total += na
        else:
            right.append(nb)
            total += nb
        if len(left) + len(right) > 10_000_000:
            raise ValueError("graded_nodes: more than 1e7 cells requested")
    return left + right[::-1]


def _capped_exponent(h, h_max, growth) -> int:
    """An exponent n with h growth^n >= h_max (0 where the size cannot grow)."""
    if growth <= 1.0 or h >= h_max:
        return 0
    return int(math.log(h_max / h) / math.log(growth)) + 2


def graded_sizes(a, b, h_end_a, h_end_b, h_max, growth=1.3):
    """Cell sizes [m] of a graded 1D mesh of [a, b]; see :func:`graded_nodes`."""
    length = float(b) - float(a)
    for name, v in (("h_end_a", h_end_a), ("h_end_b", h_end_b), ("h_max", h_max)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"graded_nodes: {name} = {v} must be finite and > 0")
    if not (math.isfinite(length) and length > 0):
        raise ValueError(f"graded_nodes: interval [{a}, {b}] must have b > a")
    if not 1.0 <= growth <= 10.0:
        raise ValueError(f"graded_nodes: growth = {growth} must be in [1, 10]")
    h_a, h_b = min(h_end_a, h_max), min(h_end_b, h_max)
    if growth == 1.0:
        h_a = h_b = min(h_a, h_b)
    s = np.array(_end_sequences(length, h_a, h_b, h_max, growth))
    excess, n, m = s.sum() - length, s.size, min(h_a, h_b)
    if excess > 0 and length > n * m and s.sum() > n * m:
        # blend every size towards the finest end size: keeps that end exact,
        # never coarsens, never increases a neighbour ratio
        c = excess / (s.sum() - n * m)
        s = (1.0 - c) * s + c * m
    return s * (length / s.sum())


def graded_nodes(a, b, h_end_a, h_end_b, h_max, growth=1.3):
    """Sorted node coordinates [m] from ``a`` to ``b`` (both included).

    The cell size is ``h_end_a`` at ``a`` and ``h_end_b`` at ``b`` and grows
    geometrically, by a factor of at most ``growth`` between neighbours, towards
    the interior, where it is capped at ``h_max``. The cells are grown from both
    ends until they cover ``b - a``; the (at most one cell) surplus is removed by
    blending all sizes towards the finer end size, so that no cell is coarser than
    requested, the neighbour ratio stays <= ``growth`` and the finer end keeps its
    size (the other end can become slightly finer). At least one cell. Intervals
    shorter than the end sizes get uniformly scaled-down cells.
    """
    s = graded_sizes(a, b, h_end_a, h_end_b, h_max, growth)
    x = float(a) + np.concatenate(([0.0], np.cumsum(s)))
    x[-1] = float(b)
    return x


def layer_heights(nodes):
    """Cumulative fractions (0, 1] of the cells of ``nodes``, as gmsh's extrude ``heights``."""
    nodes = np.asarray(nodes, dtype=float)
    h = (nodes[1:] - nodes[0]) / (nodes[-1] - nodes[0])
    h[-1] = 1.0
    return [float(v) for v in h]
