"""Tests of the geometry package: pattern, grading, parameters and the gmsh builders."""

import gmsh
import numpy as np
import pytest

from geometry import (EDGE_HIGH, EDGE_LOW, GROOVE, LAND_BASE, SUPPORT_IN, SUPPORT_OUT,
                      SYMMETRY_HIGH, SYMMETRY_LOW, FullWidthGeometry, SingleLandGeometry,
                      build_full_width, build_single_land, graded_nodes, is_land_tag,
                      land_intervals, land_tag, mesh_counts, strips)

UM = 1e-6
DEFAULT = dict(length=7.1e-3, width=12.7e-3, land_width=300 * UM, groove_width=500 * UM,
               wrap_start=2e-3, wrap_end=5e-3)
SINGLE = dict(length=7.1e-3, land_width=300 * UM, groove_width=500 * UM,
              wrap_start=2e-3, wrap_end=5e-3)


# ---------------------------------------------------------------- pattern

def test_tags():
    assert land_tag(0) == LAND_BASE and land_tag(5) == LAND_BASE + 5
    assert is_land_tag(LAND_BASE + 3) and not is_land_tag(GROOVE)
    assert len({SUPPORT_IN, SUPPORT_OUT, EDGE_LOW, EDGE_HIGH, SYMMETRY_LOW, SYMMETRY_HIGH}) == 6


def test_land_intervals_symmetric_default():
    w, lw, gw = 12.7e-3, 300 * UM, 500 * UM
    lands = land_intervals(w, lw, gw)
    centre = [iv for iv in lands if abs(0.5 * (iv[0] + iv[1]) - 0.5 * w) < 1e-12]
    assert len(centre) == 1 and centre[0][1] - centre[0][0] == pytest.approx(lw)
    mirrored = sorted((w - y1, w - y0) for y0, y1 in lands)
    np.testing.assert_allclose(np.array(mirrored), np.array(lands), atol=1e-12)
    assert all(0.0 <= y0 < y1 <= w for y0, y1 in lands)
    assert all(b[0] - a[1] == pytest.approx(gw) for a, b in zip(lands, lands[1:]))


def test_offset_pattern_partial_outer_lands():
    w, lw, gw = 2e-3, 300 * UM, 500 * UM
    lands = land_intervals(w, lw, gw, offset=0.0)
    assert lands[0] == pytest.approx((0.0, 150 * UM))
    assert lands[1] == pytest.approx((650 * UM, 950 * UM))
    assert lands[-1] == pytest.approx((1450 * UM, 1750 * UM))
    st = strips(w, lw, gw, offset=0.0)
    assert [k for _, _, k in st] == ["land", "groove"] * 3
    assert st[0][0] == 0.0 and st[-1][1] == w
    assert all(a[1] == b[0] for a, b in zip(st, st[1:]))


@pytest.mark.parametrize("offset, index, land, kinds", [
    # land [1999.9, 2299.9] um: clipped to a 0.1 um sliver and dropped (groove to the edge)
    (1349.9 * UM, -1, (1199.9 * UM, 1499.9 * UM), ["groove", "land"] * 2 + ["groove"]),
    # land [0.1, 300.1] um: the 0.1 um groove gap at y = 0 is closed
    (150.1 * UM, 0, (0.0, 300.1 * UM), ["land", "groove"] * 3),
])
def test_slivers(offset, index, land, kinds):
    w, lw, gw = 2e-3, 300 * UM, 500 * UM
    st = strips(w, lw, gw, offset=offset)
    assert [k for _, _, k in st] == kinds
    assert min(y1 - y0 for y0, y1, _ in st) > 1e-3 * lw
    assert st[0][0] == 0.0 and st[-1][1] == w
    assert land_intervals(w, lw, gw, offset=offset)[index] == pytest.approx(land, abs=1e-12)


# ---------------------------------------------------------------- grading

@pytest.mark.parametrize("a, b, ha, hb, hmax, g", [
    (0.0, 300 * UM, 10 * UM, 10 * UM, 40 * UM, 1.3),
    (0.0, 500 * UM, 10 * UM, 10 * UM, 100 * UM, 1.3),
    (2e-3, 5e-3, 50 * UM, 50 * UM, 400 * UM, 1.3),
    (0.0, 2e-3, 400 * UM, 50 * UM, 400 * UM, 1.2),
    (-1.0, 1.0, 0.01, 0.05, 0.2, 1.1),
    (0.0, 1.0, 0.1, 0.1, 0.1, 1.0),
])
def test_graded_nodes(a, b, ha, hb, hmax, g):
    x = graded_nodes(a, b, ha, hb, hmax, g)
    h = np.diff(x)
    assert x[0] == a and x[-1] == b and np.all(h > 0)
    assert h.max() <= hmax * (1 + 1e-9)
    ratio = np.maximum(h[1:] / h[:-1], h[:-1] / h[1:])
    assert ratio.max() <= g * (1 + 1e-9)
    assert h[0] <= ha * (1 + 1e-9) and h[-1] <= hb * (1 + 1e-9)
    fine = min(ha, hb)
    assert min(h[0], h[-1]) == pytest.approx(fine, rel=1e-9)   # the finer end is exact
    assert max(h[0] / ha, h[-1] / hb) > 0.7                   # the other end is close


def test_graded_nodes_short_interval():
    x = graded_nodes(0.0, 3 * UM, 10 * UM, 10 * UM, 40 * UM, 1.3)
    assert len(x) == 2 and x[-1] == 3 * UM


# ---------------------------------------------------------------- parameters

@pytest.mark.parametrize("cls, base, change, name", [
    (FullWidthGeometry, DEFAULT, dict(land_width=0.0), "land_width"),
    (FullWidthGeometry, DEFAULT, dict(groove_width=-1e-4), "groove_width"),
    (FullWidthGeometry, DEFAULT, dict(width=float("nan")), "width"),
    (FullWidthGeometry, DEFAULT, dict(groove_width=13e-3), "land_width + groove_width"),
    (FullWidthGeometry, DEFAULT, dict(land_width=13e-3), "land_width"),
    (FullWidthGeometry, DEFAULT, dict(wrap_start=5e-3, wrap_end=4e-3), "wrap_start"),
    (FullWidthGeometry, DEFAULT, dict(wrap_start=5e-3), "wrap_start"),
    (FullWidthGeometry, DEFAULT, dict(wrap_end=8e-3), "wrap_end"),
    (FullWidthGeometry, DEFAULT, dict(wrap_start=0.0), "wrap_start"),
    (FullWidthGeometry, DEFAULT, dict(pattern_offset=20e-3), "pattern_offset"),
    (FullWidthGeometry, DEFAULT, dict(h_land_edge=200 * UM), "h_land_edge"),
    (FullWidthGeometry, DEFAULT, dict(growth=3.0), "growth"),
    (SingleLandGeometry, SINGLE, dict(growth_x=0.5), "growth_x"),
    (FullWidthGeometry, DEFAULT, dict(h_wrap_exit=0.0), "h_wrap_exit"),
    (FullWidthGeometry, DEFAULT, dict(h_wrap_exit=800 * UM), "h_wrap"),
    (SingleLandGeometry, SINGLE, dict(h_wrap_exit=10e-3), "h_wrap_exit"),
    (FullWidthGeometry, DEFAULT, dict(h_groove_edge=-1 * UM), "h_groove_edge"),
    (FullWidthGeometry, DEFAULT, dict(h_groove_edge=300 * UM), "h_groove_edge"),
    (SingleLandGeometry, SINGLE, dict(h_groove_edge=200 * UM), "h_groove"),
    (SingleLandGeometry, SINGLE, dict(land_width=-3e-4), "land_width"),
    (SingleLandGeometry, SINGLE, dict(wrap_start=6e-3), "wrap_start"),
    (SingleLandGeometry, SINGLE, dict(wrap_end=7.1e-3), "wrap_end"),
])
def test_invalid_inputs(cls, base, change, name):
    with pytest.raises(ValueError, match=name.replace("+", r"\+")) as err:
        cls(**{**base, **change})
    assert "must" in str(err.value)


# ---------------------------------------------------------------- builders

def _extract(model, gt):
    """Everything the checks need, as numpy arrays, read from the gmsh model."""
    node_tags, coords, _ = model.mesh.getNodes()
    xy = np.zeros((int(node_tags.max()) + 1, 2))
    xy[node_tags] = coords.reshape(-1, 3)[:, :2]
    types, _, _ = model.mesh.getElements(2)
    cells = {}
    for tag in gt.cells.values():
        conn = []
        for ent in model.getEntitiesForPhysicalGroup(2, tag):
            et, _, nt = model.mesh.getElements(2, ent)
            conn += [np.asarray(n).reshape(-1, 4) for n in nt]
        cells[tag] = xy[np.concatenate(conn)]          # (n_cells, 4, 2)
    facets = {t: model.mesh.getNodesForPhysicalGroup(1, t)[1].reshape(-1, 3)[:, :2]
              for t in gt.facets.values()}
    return dict(n_nodes=len(node_tags), types=list(types), cells=cells, facets=facets)


def _build(builder, params):
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("test")
        gt = builder(gmsh.model, params)
        return gt, _extract(gmsh.model, gt)
    finally:
        gmsh.finalize()


def _area(q):
    x, y = q[..., 0], q[..., 1]
    return 0.5 * np.abs(np.sum(x * np.roll(y, -1, 1) - y * np.roll(x, -1, 1), axis=1))


FULL_CASES = {
    "default": FullWidthGeometry(**DEFAULT),
    "offset": FullWidthGeometry(**{**DEFAULT, "pattern_offset": 0.0}),
    "fine_pattern": FullWidthGeometry(**{**DEFAULT, "land_width": 50 * UM,
                                         "groove_width": 300 * UM}),
    "smooth": FullWidthGeometry(**{**DEFAULT, "grooved": False}),
}


@pytest.fixture(scope="module", params=list(FULL_CASES))
def full(request):
    p = FULL_CASES[request.param]
    gt, m = _build(build_full_width, p)
    return p, gt, m


def test_full_width_lands(full):
    p, gt, m = full
    expected = ([(0.0, p.width)] if not p.grooved else
                land_intervals(p.width, p.land_width, p.groove_width, p.pattern_offset))
    assert [(a, b) for _, a, b in gt.lands] == pytest.approx(expected, abs=1e-12)
    for k, (tag, y0, y1) in enumerate(gt.lands):
        assert tag == LAND_BASE + k and gt.cells[f"land_{k}"] == tag
        y = m["cells"][tag][..., 1]
        assert y.min() == pytest.approx(y0, abs=1e-12) and y.max() == pytest.approx(y1, abs=1e-12)
        assert _area(m["cells"][tag]).sum() == pytest.approx((y1 - y0) * p.length, rel=1e-9)
    assert ("groove" in gt.cells) == p.grooved


def test_full_width_mesh(full):
    p, gt, m = full
    nx, ny = mesh_counts(p)
    assert m["types"] == [3]                              # quadrangles only
    assert m["n_nodes"] == (nx + 1) * (ny + 1)            # conforming tensor-product mesh
    quads = np.concatenate(list(m["cells"].values()))
    assert len(quads) == nx * ny
    assert _area(quads).sum() == pytest.approx(p.length * p.width, rel=1e-9)
    xs = np.unique(np.round(quads[..., 0].ravel(), 12))
    assert np.allclose(xs, gt.x_nodes, atol=1e-12)
    pts = np.unique(np.round(quads.reshape(-1, 2), 12), axis=0)
    for xw in (p.wrap_start, p.wrap_end):                 # wrap lines are node columns
        assert np.count_nonzero(np.abs(pts[:, 0] - xw) < 1e-12) == ny + 1
    # every cell is an axis-aligned rectangle
    assert np.all(np.isin(np.round(quads[..., 0], 12), np.round(gt.x_nodes, 12)))
    assert np.all(np.isin(np.round(quads[..., 1], 12), np.round(gt.y_nodes, 12)))


def test_full_width_facets(full):
    p, gt, m = full
    nx, ny = mesh_counts(p)
    f = m["facets"]
    assert gt.facets == {"support_in": SUPPORT_IN, "support_out": SUPPORT_OUT,
                         "edge_low": EDGE_LOW, "edge_high": EDGE_HIGH}
    for tag, col, val, n in ((SUPPORT_IN, 0, 0.0, ny + 1), (SUPPORT_OUT, 0, p.length, ny + 1),
                             (EDGE_LOW, 1, 0.0, nx + 1), (EDGE_HIGH, 1, p.width, nx + 1)):
        assert len(f[tag]) == n and np.allclose(f[tag][:, col], val, atol=1e-12)


def test_full_width_grading(full):
    """Cells are h_land_edge at land edges and tape edges, much coarser mid-groove / mid-land."""
    p, gt, m = full
    hy = np.diff(gt.y_nodes)
    yc = 0.5 * (gt.y_nodes[1:] + gt.y_nodes[:-1])
    for _, y0, y1 in gt.lands:
        for edge in (y0, y1):
            assert hy[np.abs(yc - edge) < hy].max() <= p.h_land_edge * (1 + 1e-9)
    middles = [0.5 * (a[2] + b[1]) for a, b in zip(gt.lands, gt.lands[1:])]  # groove centres
    if not p.grooved:
        middles = [0.5 * p.width]
    for c in middles:
        assert hy[np.searchsorted(gt.y_nodes, c) - 1] > 3 * p.h_land_edge
    assert np.diff(gt.x_nodes).min() == pytest.approx(p.h_wrap_line, rel=1e-9)


def test_full_width_speed_default():
    import time
    t = time.perf_counter()
    _build(build_full_width, FullWidthGeometry(**{**DEFAULT, "land_width": 50 * UM,
                                                   "groove_width": 300 * UM}))
    assert time.perf_counter() - t < 5.0


@pytest.mark.parametrize("cls, base, builder", [(FullWidthGeometry, DEFAULT, build_full_width),
                                                 (SingleLandGeometry, SINGLE, build_single_land)])
@pytest.mark.parametrize("groove_edge", [None, 20 * UM])
def test_groove_edge_size(cls, base, builder, groove_edge):
    """Land edges: h_land_edge on the land side, h_groove_edge (default h_land_edge) on the
    groove side; fewer cells across the grooves when it is coarser."""
    p = cls(**{**base, "h_land_edge": 5 * UM, "h_groove_edge": groove_edge})
    gt, _ = _build(builder, p)
    hy = np.diff(gt.y_nodes)
    inner = [(y0, y1) for _, y0, y1 in gt.lands if y0 > gt.y_min and y1 < gt.y_max]
    assert inner
    for y0, y1 in inner:
        for edge, land_side in ((y0, 1), (y1, -1)):
            k = np.argmin(np.abs(gt.y_nodes - edge))
            assert gt.y_nodes[k] == pytest.approx(edge, abs=1e-12)
            land_cell, groove_cell = (hy[k], hy[k - 1]) if land_side > 0 else (hy[k - 1], hy[k])
            assert land_cell == pytest.approx(p.h_land_edge, rel=0.2)
            assert groove_cell == pytest.approx(groove_edge or p.h_land_edge, rel=0.2)
    edges = [y for _, y0, y1 in gt.lands for y in (y0, y1)]
    inside = ~np.isin(np.round(gt.y_nodes[1:-1], 12), np.round(edges, 12))  # within a strip
    ratio = np.maximum(hy[1:] / hy[:-1], hy[:-1] / hy[1:])
    assert ratio[inside].max() <= p.growth * (1 + 1e-9)
    if groove_edge is not None:
        assert mesh_counts(p)[1] < mesh_counts(p.replace(h_groove_edge=None))[1]


@pytest.mark.parametrize("exit_size", [None, 10 * UM])
def test_wrap_exit_size(exit_size):
    """h_wrap_line at the entry line L1, h_wrap_exit (default h_wrap_line) at the exit line L2."""
    p = SingleLandGeometry(**{**SINGLE, "h_wrap_exit": exit_size})
    gt, _ = _build(build_single_land, p)
    x, hx = gt.x_nodes, np.diff(gt.x_nodes)
    for line, size in ((p.wrap_start, p.h_wrap_line), (p.wrap_end, exit_size or p.h_wrap_line)):
        k = np.argmin(np.abs(x - line))
        assert x[k] == pytest.approx(line, abs=1e-12)
        # the two cells at the line: the size asked for (the coarser end of a piece may shrink a little)
        assert 0.8 * size <= hx[k - 1] <= size * (1 + 1e-9) and 0.8 * size <= hx[k] <= size * (1 + 1e-9)
    assert hx.min() == pytest.approx(min(p.h_wrap_line, exit_size or 1.0), rel=0.2)
    assert hx.max() / hx.min() > 3 and (hx[1:] / hx[:-1]).max() <= p.growth * (1 + 1e-9)


@pytest.mark.parametrize("growth_x", [None, 1.2])
def test_x_grading(growth_x):
    """growth_x (default growth) bounds the neighbour ratio along x, growth along y."""
    p = SingleLandGeometry(**{**SINGLE, "growth": 1.5, "growth_x": growth_x})
    gt, _ = _build(build_single_land, p)
    hx = np.diff(gt.x_nodes)
    gx = max(np.maximum(hx[1:] / hx[:-1], hx[:-1] / hx[1:]))
    assert gx <= (growth_x or p.growth) * (1 + 1e-9)
    assert gx > (growth_x or p.growth) ** 0.5  # it does grade (not a uniform mesh)
    assert np.array_equal(gt.y_nodes, _build(build_single_land, p.replace(growth_x=None))[0].y_nodes)


def test_single_land():
    p = SingleLandGeometry(**SINGLE)
    gt, m = _build(build_single_land, p)
    ym = 400 * UM
    assert gt.y_min == pytest.approx(-ym) and gt.y_max == pytest.approx(ym)
    assert gt.cells == {"land_0": LAND_BASE, "groove": GROOVE}
    assert gt.facets == {"support_in": SUPPORT_IN, "support_out": SUPPORT_OUT,
                         "symmetry_low": SYMMETRY_LOW, "symmetry_high": SYMMETRY_HIGH}
    land = m["cells"][LAND_BASE]
    assert land[..., 1].min() == pytest.approx(-150 * UM) and land[..., 1].max() == pytest.approx(150 * UM)
    assert _area(land).sum() == pytest.approx(300 * UM * p.length, rel=1e-9)
    total = sum(_area(q).sum() for q in m["cells"].values())
    assert total == pytest.approx(2 * ym * p.length, rel=1e-9)
    assert np.allclose(m["facets"][SYMMETRY_LOW][:, 1], -ym)
    assert np.allclose(m["facets"][SYMMETRY_HIGH][:, 1], ym)
    assert m["types"] == [3]


def test_a_long_run_of_capped_cells_does_not_overflow():
    """Thousands of cells at h_max on one side: growth ** n was taken before the cap and
    overflowed (OverflowError past about 709 / ln(growth) cells, 1750 at growth 1.5: a smooth
    roller's width at h_land = 7 um), where the 1e7-cell guard should be the only limit."""
    from geometry import FullWidthGeometry, mesh_counts
    from geometry.grading import graded_sizes
    sizes = graded_sizes(0.0, 1e-2, 1e-6, 2e-6, 5e-6, 1.5)
    assert sizes.size > 1750 and sizes.max() <= 5e-6 * (1 + 1e-12)
    assert max((sizes[1:] / sizes[:-1]).max(), (sizes[:-1] / sizes[1:]).max()) <= 1.5 + 1e-12
    length = 7.1e-3
    p = FullWidthGeometry(length=length, width=12.7e-3, land_width=300e-6, groove_width=500e-6,
                          wrap_start=length / 4, wrap_end=3 * length / 4, grooved=False,
                          growth=1.5, h_land=7e-6, h_land_edge=5e-6)
    assert mesh_counts(p)[1] > 1750


@pytest.mark.parametrize("wrap, exit_size", [(105 * UM, None), (105 * UM, 6.25 * UM),
                                             (105 * UM, 5 * UM), (150 * UM, 6.25 * UM),
                                             (3e-3, None), (3e-3, 6.25 * UM)])
def test_x_grading_keeps_growth_across_the_wrap_lines(wrap, exit_size):
    """A wrap only a few cells long ends finer than asked at its coarser line (the surplus is
    blended towards its finer end), and the free piece beside it met that cell with the size
    asked for: ratios up to 1.88 at growth 1.3 (105 um wrap, 5 um exit). The free piece now
    meets the wrap's own end cell; where the ratio held, the nodes are those of before."""
    from geometry.builders import x_pieces
    p = SingleLandGeometry(**{**SINGLE, "wrap_end": SINGLE["wrap_start"] + wrap, "growth": 1.3,
                              "h_wrap_exit": exit_size})
    pieces = x_pieces(p)
    h = np.diff(np.unique(np.concatenate(pieces)))
    assert np.maximum(h[1:] / h[:-1], h[:-1] / h[1:]).max() <= 1.3 * (1 + 1e-9)
    he = exit_size or p.h_wrap_line
    plain = [graded_nodes(0.0, p.wrap_start, p.h_free, p.h_wrap_line, p.h_free, 1.3),
             graded_nodes(p.wrap_end, p.length, he, p.h_free, p.h_free, 1.3)]
    wrap_nodes = pieces[1]
    for side, (mine, before), end, asked in ((0, (pieces[0], plain[0]), wrap_nodes[1] - wrap_nodes[0], p.h_wrap_line),
                                             (1, (pieces[2], plain[1]), wrap_nodes[-1] - wrap_nodes[-2], he)):
        if asked <= 1.3 * end * (1 + 1e-9):
            assert np.array_equal(mine, before), side
