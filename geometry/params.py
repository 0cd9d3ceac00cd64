"""Validated geometry and mesh-size parameters (SI units: metres).

Two frozen dataclasses:

* :class:`FullWidthGeometry` -- the whole tape width over the grooved (or smooth) roller.
* :class:`SingleLandGeometry` -- the symmetric cell of one land with half grooves either side.

Invalid values raise ``ValueError`` naming the parameter, its value and what is allowed.
"""

import math
from dataclasses import dataclass, fields
from typing import Optional

from .tags import MAX_LANDS


def _fmt(value):
    if isinstance(value, float) and math.isfinite(value):
        return f"{value:.6g}"
    return repr(value)


def _require(ok, name, value, allowed, unit=" m"):
    """Raise ``ValueError('name = value m allowed')`` unless ``ok``."""
    if not ok:
        raise ValueError(f"{name} = {_fmt(value)}{unit} {allowed}")


def _check_positive(obj, names):
    for n in names:
        v = getattr(obj, n)
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
        _require(ok, n, v, "must be a finite number > 0")


_SIZES = ("h_land_edge", "h_land", "h_groove", "h_wrap_line", "h_wrap", "h_free")


def _check_sizes(p, land_width, groove_width):
    """Mesh sizes against each other and against the lengths they must resolve."""
    _check_positive(p, _SIZES)
    gradings = ("growth",) if p.growth_x is None else ("growth", "growth_x")
    for name in gradings:
        g = getattr(p, name)
        ok = isinstance(g, (int, float)) and math.isfinite(g) and 1.0 <= g <= 2.0
        _require(ok, name, g, "must be a number in [1, 2]", unit="")
    _require(p.h_land_edge <= 0.5 * land_width, "h_land_edge", p.h_land_edge,
             f"must be <= land_width/2 = {0.5 * land_width:g} m")
    if groove_width is not None:
        _require(p.h_land_edge <= 0.5 * groove_width, "h_land_edge", p.h_land_edge,
                 f"must be <= groove_width/2 = {0.5 * groove_width:g} m")
        _require(p.h_groove >= p.h_land_edge, "h_groove", p.h_groove,
                 f"must be >= h_land_edge = {p.h_land_edge:g} m")
    _require(p.h_land >= p.h_land_edge, "h_land", p.h_land,
             f"must be >= h_land_edge = {p.h_land_edge:g} m")
    if p.h_groove_edge is not None:
        _check_positive(p, ("h_groove_edge",))
        if groove_width is not None:
            _require(p.h_groove_edge <= 0.5 * groove_width, "h_groove_edge", p.h_groove_edge,
                     f"must be <= groove_width/2 = {0.5 * groove_width:g} m")
            _require(p.h_groove >= p.h_groove_edge, "h_groove", p.h_groove,
                     f"must be >= h_groove_edge = {p.h_groove_edge:g} m")
    shortest = min(p.wrap_start, p.wrap_end - p.wrap_start, p.length - p.wrap_end)
    lines = ["h_wrap_line"]
    if p.h_wrap_exit is not None:
        _check_positive(p, ("h_wrap_exit",))
        lines.append("h_wrap_exit")
    for line in lines:
        _require(getattr(p, line) <= shortest, line, getattr(p, line),
                 f"must be <= the shortest x-piece (wrap_start, wrap_end - wrap_start, "
                 f"length - wrap_end) = {shortest:g} m")
        for n in ("h_wrap", "h_free"):
            _require(getattr(p, n) >= getattr(p, line), n, getattr(p, n),
                     f"must be >= {line} = {getattr(p, line):g} m")


def _check_wrap(p):
    _require(p.wrap_start > 0, "wrap_start", p.wrap_start, "must be > 0")
    _require(p.wrap_start < p.wrap_end, "wrap_start", p.wrap_start,
             f"must be < wrap_end = {p.wrap_end:g} m")
    _require(p.wrap_end < p.length, "wrap_end", p.wrap_end,
             f"must be < length = {p.length:g} m (the wrap must lie on the tape)")


@dataclass(frozen=True)
class FullWidthGeometry:
    """Whole tape: 0 <= x <= ``length`` (supports at both ends), 0 <= y <= ``width``.

    ``land_width`` / ``groove_width``: full widths of one land / groove [m].
    ``wrap_start`` < ``wrap_end``: x of the wrap tangency lines [m].
    ``pattern_offset``: y of the centre of one land [m], in [0, width); ``None``
    centres a land at width/2. ``grooved=False``: smooth roller, the whole width is
    one land (tag LAND_BASE) and the pattern widths only bound the mesh sizes.
    Mesh sizes [m]: ``h_land_edge`` at land/groove edges and tape edges (``h_groove_edge``,
    if not None, on the groove side of an edge and at a tape edge over a groove), ``h_land``
    inside lands, ``h_groove`` inside grooves, ``h_wrap_line`` at the wrap lines
    (``h_wrap_exit``, if not None, at the exit line x = wrap_end instead),
    ``h_wrap`` inside the wrap, ``h_free`` outside it; ``growth`` in [1, 2] bounds
    the ratio of neighbouring cell sizes within each graded strip (``growth_x``, if not None,
    along x instead); across a land edge ``h_land_edge`` meets ``h_groove_edge`` as given.
    """

    length: float
    width: float
    land_width: float
    groove_width: float
    wrap_start: float
    wrap_end: float
    pattern_offset: Optional[float] = None
    grooved: bool = True
    h_land_edge: float = 10e-6
    h_groove_edge: Optional[float] = None
    h_land: float = 40e-6
    h_groove: float = 100e-6
    h_wrap_line: float = 50e-6
    h_wrap_exit: Optional[float] = None
    h_wrap: float = 400e-6
    h_free: float = 400e-6
    growth: float = 1.3
    growth_x: Optional[float] = None

    def __post_init__(self):
        _check_positive(self, ("length", "width", "land_width", "groove_width",
                               "wrap_start", "wrap_end"))
        _check_wrap(self)
        _require(isinstance(self.grooved, bool), "grooved", self.grooved,
                 "must be True or False", unit="")
        if not self.grooved:  # a smooth roller: one land over the whole width
            _check_sizes(self, self.width, None)
            return
        _require(self.land_width < self.width, "land_width", self.land_width,
                 f"must be < width = {self.width:g} m")
        pitch = self.land_width + self.groove_width
        _require(pitch <= self.width, "land_width + groove_width", pitch,
                 f"(the pattern pitch) must be <= width = {self.width:g} m")
        _require(self.width / pitch < MAX_LANDS - 2, "land_width + groove_width", pitch,
                 f"gives more than {MAX_LANDS - 2} lands on width = {self.width:g} m")
        if self.pattern_offset is not None:
            o = self.pattern_offset
            ok = isinstance(o, (int, float)) and math.isfinite(o) and 0.0 <= o < self.width
            _require(ok, "pattern_offset", o, f"must be None or in [0, width = {self.width:g} m)")
        _check_sizes(self, self.land_width, self.groove_width)

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        kw.update(changes)
        return type(self)(**kw)


@dataclass(frozen=True)
class SingleLandGeometry:
    """Symmetric cell: one land centred at y = 0 with a half groove either side.

    0 <= x <= ``length``; -(LL + LG) <= y <= LL + LG with LL = land_width/2 and
    LG = groove_width/2 [m]. The y-boundaries are symmetry lines (groove centres).
    Other parameters as in :class:`FullWidthGeometry`.
    """

    length: float
    land_width: float
    groove_width: float
    wrap_start: float
    wrap_end: float
    h_land_edge: float = 10e-6
    h_groove_edge: Optional[float] = None
    h_land: float = 40e-6
    h_groove: float = 100e-6
    h_wrap_line: float = 50e-6
    h_wrap_exit: Optional[float] = None
    h_wrap: float = 400e-6
    h_free: float = 400e-6
    growth: float = 1.3
    growth_x: Optional[float] = None

    def __post_init__(self):
        _check_positive(self, ("length", "land_width", "groove_width", "wrap_start", "wrap_end"))
        _check_wrap(self)
        _check_sizes(self, self.land_width, self.groove_width)

    @property
    def y_max(self) -> float:
        """Upper y-boundary LL + LG [m] (the lower one is -y_max)."""
        return 0.5 * (self.land_width + self.groove_width)

    replace = FullWidthGeometry.replace
