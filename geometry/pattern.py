"""Land/groove pattern of the roller across the tape (pure Python, no gmsh).

The roller has circumferential lands of full width ``land_width`` separated by
grooves of full width ``groove_width``; the pattern is periodic in y with pitch
``land_width + groove_width`` and is cut to the tape, 0 <= y <= ``width``.
All lengths in metres.
"""

import math

LAND = "land"
GROOVE = "groove"


def default_tolerance(land_width, groove_width):
    """Sliver tolerance [m]: 1e-3 of the narrower of land and groove width."""
    return 1e-3 * min(land_width, groove_width)


def _raw_lands(width, land_width, groove_width, offset):
    """Unclipped land intervals of the infinite pattern that touch [0, width]."""
    pitch = land_width + groove_width
    c0 = 0.5 * width if offset is None else float(offset)
    k_min = math.floor((0.0 - c0 - 0.5 * land_width) / pitch)
    k_max = math.ceil((width - c0 + 0.5 * land_width) / pitch)
    return [(c0 + k * pitch - 0.5 * land_width, c0 + k * pitch + 0.5 * land_width)
            for k in range(k_min, k_max + 1)]


def land_intervals(width, land_width, groove_width, offset=None, tol=None):
    """Lands ``[(y0, y1), ...]`` [m] of the pattern on the tape, sorted by y.

    ``offset`` is the y of the centre of one land (any one: the pattern extends
    periodically both ways). The default ``None`` centres a land at
    ``width / 2``, so the pattern is symmetric about the tape centre line.

    Lands are clipped to [0, width]. Slivers are removed with tolerance ``tol``
    (default :func:`default_tolerance`): a clipped land narrower than ``tol`` is
    dropped (its area becomes groove) and a groove gap narrower than ``tol``
    between a land and a tape edge is closed by extending the land to the edge.
    """
    tol = default_tolerance(land_width, groove_width) if tol is None else float(tol)
    lands = []
    for y0, y1 in _raw_lands(width, land_width, groove_width, offset):
        y0, y1 = max(y0, 0.0), min(y1, width)
        if y1 - y0 < tol:
            continue
        if y0 < tol:
            y0 = 0.0
        if width - y1 < tol:
            y1 = width
        lands.append((y0, y1))
    return lands


def strips(width, land_width, groove_width, offset=None, tol=None):
    """Strips ``[(y0, y1, kind), ...]`` covering [0, width] [m], kind 'land' or 'groove'.

    The lands are those of :func:`land_intervals`; the gaps are grooves. The
    strips are contiguous (each y1 is the next y0) and sorted by y.
    """
    out, y = [], 0.0
    for y0, y1 in land_intervals(width, land_width, groove_width, offset, tol):
        if y0 > y:
            out.append((y, y0, GROOVE))
        out.append((y0, y1, LAND))
        y = y1
    if y < width:
        out.append((y, width, GROOVE))
    return out
