"""Structured, graded quadrilateral meshes of the tape, built with gmsh's geo kernel.

A point is extruded along x in three pieces [0, L1], [L1, L2], [L2, Lx] (the wrap
tangency lines x = L1, L2 become mesh lines); the three curves are then extruded
along y strip by strip (lands and grooves, partial ones included), each extrusion
starting from the top curves of the previous one, so the mesh is conforming. Every
layer is one element with a custom height, so the 1D node distributions are exactly
those of :func:`geometry.grading.graded_nodes`; ``recombine=True`` gives quads.
All lengths in metres.
"""

from dataclasses import dataclass

import numpy as np

from . import tags as T
from .grading import graded_nodes, layer_heights
from .params import FullWidthGeometry, SingleLandGeometry
from .pattern import LAND, GROOVE, default_tolerance, strips


@dataclass(frozen=True, eq=False)
class GeometryTags:
    """What a builder made: physical-group tags and the 1D node coordinates [m].

    ``cells``/``facets``: physical-group name -> tag. ``lands``: ``(tag, y0, y1)``
    per land, by increasing y. ``x_nodes``/``y_nodes``: the tensor-product node
    coordinates. ``y_min``/``y_max``: y-extent of the domain, ``length``: Lx.
    """

    cells: dict
    facets: dict
    lands: list
    x_nodes: np.ndarray
    y_nodes: np.ndarray
    wrap_start: float
    wrap_end: float
    y_min: float
    y_max: float
    length: float


def x_pieces(p):
    """Node coordinates [m] of the three x-pieces [0, L1], [L1, L2], [L2, Lx]: ``h_wrap_line``
    at the entry line L1, ``h_wrap_exit`` (default ``h_wrap_line``) at the exit line L2, graded
    at ``growth_x`` (default ``growth``)."""
    g, hl = (p.growth if p.growth_x is None else p.growth_x), p.h_wrap_line
    he = hl if p.h_wrap_exit is None else p.h_wrap_exit
    wrap = graded_nodes(p.wrap_start, p.wrap_end, hl, he, p.h_wrap, g)
    # a wrap only a few cells long ends finer than asked at its coarser line (graded_nodes
    # blends its surplus towards the finer end): the free piece beside it then meets that
    # cell, so that the ratio across the line stays within g (elsewhere nothing changes)
    first, last = wrap[1] - wrap[0], wrap[-1] - wrap[-2]
    h_in = first if hl > g * first * (1 + 1e-9) else hl
    h_out = last if he > g * last * (1 + 1e-9) else he
    return [graded_nodes(0.0, p.wrap_start, p.h_free, h_in, p.h_free, g), wrap,
            graded_nodes(p.wrap_end, p.length, h_out, p.h_free, p.h_free, g)]


def strip_layout(p):
    """Strips ``[(y0, y1, kind)]`` [m] of the domain of ``p``, by increasing y.

    Full width: :func:`geometry.pattern.strips` with the sliver tolerance
    ``max(default_tolerance, h_land_edge / 2)`` (thinner strips cannot be resolved);
    a smooth roller is one land. Single land: half groove, land, half groove.
    """
    if isinstance(p, SingleLandGeometry):
        ll, ym = 0.5 * p.land_width, p.y_max
        return [(-ym, -ll, GROOVE), (-ll, ll, LAND), (ll, ym, GROOVE)]
    if not p.grooved:
        return [(0.0, p.width, LAND)]
    tol = max(default_tolerance(p.land_width, p.groove_width), 0.5 * p.h_land_edge)
    return strips(p.width, p.land_width, p.groove_width, p.pattern_offset, tol)


def strip_nodes(p):
    """Node coordinates [m] across each strip of :func:`strip_layout`.

    Fine at land/groove edges and tape edges (``h_land_edge`` in a land strip,
    ``h_groove_edge`` (default ``h_land_edge``) in a groove strip), growing to ``h_land``
    in lands and ``h_groove`` in grooves; symmetry lines of the single-land cell
    (groove centres) get ``h_groove``.
    """
    sym = isinstance(p, SingleLandGeometry)
    layout = strip_layout(p)
    h_ge = p.h_land_edge if p.h_groove_edge is None else p.h_groove_edge
    out = []
    for i, (y0, y1, kind) in enumerate(layout):
        h_in, h_edge = (p.h_land, p.h_land_edge) if kind == LAND else (p.h_groove, h_ge)
        ha = p.h_groove if sym and i == 0 else h_edge
        hb = p.h_groove if sym and i == len(layout) - 1 else h_edge
        out.append(graded_nodes(y0, y1, ha, hb, h_in, p.growth))
    return out


def _join(pieces):
    return np.concatenate([pieces[0]] + [q[1:] for q in pieces[1:]])


def mesh_counts(p):
    """``(nx, ny)``: numbers of cells along x and y (no gmsh); nx * ny quads."""
    return (sum(len(q) - 1 for q in x_pieces(p)), sum(len(q) - 1 for q in strip_nodes(p)))


def _extrude(geo, dim_tags, dx, dy, nodes):
    n = len(nodes) - 1
    return geo.extrude(dim_tags, dx, dy, 0.0, numElements=[1] * n,
                       heights=layer_heights(nodes), recombine=True)


def _split(out):
    """Per extruded curve: (top curve, surface, set of lateral curves) from extrude output."""
    idx = [i for i, (d, _) in enumerate(out) if d == 2]
    res = []
    for j, i in enumerate(idx):
        end = idx[j + 1] - 1 if j + 1 < len(idx) else len(out)
        lat = {abs(t) for d, t in out[i + 1:end] if d == 1}
        res.append((abs(out[i - 1][1]), out[i][1], lat))
    return res


def _only(s, what):
    if len(s) != 1:
        raise RuntimeError(f"gmsh extrude output: expected one {what} curve, got {sorted(s)}")
    return next(iter(s))


def _extrude_all(geo, xs, layout, ynodes):
    """Build all entities; returns bottom/top/x0/xL curve lists and surfaces per strip."""
    pt = geo.addPoint(0.0, layout[0][0], 0.0)
    bottom = []
    for q in xs:
        out = _extrude(geo, [(0, pt)], q[-1] - q[0], 0.0, q)
        pt, bottom = out[0][1], bottom + [out[1][1]]
    curves, x0, xl, surfs = bottom, [], [], []
    for (y0, y1, _), yn in zip(layout, ynodes):
        parts = _split(_extrude(geo, [(1, c) for c in curves], 0.0, y1 - y0, yn))
        curves = [t for t, _, _ in parts]
        surfs.append([s for _, s, _ in parts])
        lat = [l for _, _, l in parts]
        x0.append(_only(lat[0] - lat[1], "x = 0"))
        xl.append(_only(lat[-1] - lat[-2], "x = Lx"))
    return bottom, curves, x0, xl, surfs


def _physical(model, dim, tags, tag, name):
    model.addPhysicalGroup(dim, list(tags), tag)
    model.setPhysicalName(dim, tag, name)


def _build(model, p, low_tag, high_tag):
    xs, layout, ynodes = x_pieces(p), strip_layout(p), strip_nodes(p)
    bottom, top, x0, xl, surfs = _extrude_all(model.geo, xs, layout, ynodes)
    model.geo.synchronize()
    cells, lands, grooves = {}, [], []
    for (y0, y1, kind), s in zip(layout, surfs):
        if kind == GROOVE:
            grooves += s
            continue
        k = len(lands)
        lands.append((T.land_tag(k), y0, y1))
        _physical(model, 2, s, T.land_tag(k), T.land_name(k))
        cells[T.land_name(k)] = T.land_tag(k)
    if grooves:
        _physical(model, 2, grooves, T.GROOVE, "groove")
        cells["groove"] = T.GROOVE
    facets = {}
    for tag, curves in ((T.SUPPORT_IN, x0), (T.SUPPORT_OUT, xl),
                        (low_tag, bottom), (high_tag, top)):
        _physical(model, 1, curves, tag, T.FACET_NAMES[tag])
        facets[T.FACET_NAMES[tag]] = tag
    model.mesh.generate(2)
    return GeometryTags(cells=cells, facets=facets, lands=lands, x_nodes=_join(xs),
                        y_nodes=_join(ynodes), wrap_start=p.wrap_start, wrap_end=p.wrap_end,
                        y_min=layout[0][0], y_max=layout[-1][1], length=p.length)


def build_full_width(model, params: FullWidthGeometry) -> GeometryTags:
    """Mesh the full tape width into ``model`` (``gmsh.model``, gmsh initialised).

    The current gmsh model should be empty (e.g. fresh from ``gmsh.model.add``):
    the physical-group tags are fixed.

    Adds the geometry, the physical groups (cells 'groove', 'land_k'; facets
    'support_in', 'support_out', 'edge_low', 'edge_high') and the 2D quad mesh.
    """
    if not isinstance(params, FullWidthGeometry):
        raise TypeError(f"params must be a FullWidthGeometry, got {type(params).__name__}")
    return _build(model, params, T.EDGE_LOW, T.EDGE_HIGH)


def build_single_land(model, params: SingleLandGeometry) -> GeometryTags:
    """Mesh the single-land symmetric cell into ``model`` (``gmsh.model``, empty model).

    Cells 'land_0' (tag LAND_BASE) and 'groove'; facets 'support_in',
    'support_out', 'symmetry_low' (y = y_min), 'symmetry_high' (y = y_max).
    """
    if not isinstance(params, SingleLandGeometry):
        raise TypeError(f"params must be a SingleLandGeometry, got {type(params).__name__}")
    return _build(model, params, T.SYMMETRY_LOW, T.SYMMETRY_HIGH)
