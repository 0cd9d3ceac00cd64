"""gmsh model -> dolfinx mesh, tags and cellwise indicators: the only place the two meet."""
from __future__ import annotations

import re
from dataclasses import dataclass

import gmsh
import numpy as np
import ufl
from dolfinx import fem
from dolfinx import mesh as dmesh
from mpi4py import MPI

from geometry import FullWidthGeometry, SingleLandGeometry, build_full_width, build_single_land
from solver import compat
from solver.mpi_main import on_root
from solver.scene import Scene, SceneError

AIR_CELLS, DRY_CELLS = 1, 0  # values of Domain.air_cells: lands carry air, grooves do not


@dataclass
class Domain:
    """The mesh with its tags, the land/groove pattern and DG0 indicators.

    ``land`` is 1 on land cells, ``wrap`` is 1 on cells inside the wrap (L1 < x < L2),
    ``land_index`` is the land number k (0, 1, ...) or -1 in a groove; ``air_cells`` tags every
    local cell AIR_CELLS (land) or DRY_CELLS (groove): the air terms are integrated over the lands
    only.
    """
    mesh: object
    cell_tags: object
    facet_tags: object
    tags: object  # geometry.GeometryTags (identical on every rank)
    land: fem.Function
    wrap: fem.Function
    land_index: fem.Function
    air_cells: object

    @property
    def comm(self):
        return self.mesh.comm

    @property
    def lands(self) -> list[tuple[int, float, float]]:
        """(cell tag, y_min, y_max) for each land [m]."""
        return list(self.tags.lands)

    def cell_sizes(self):
        """UFL (hx, hy) of the axis-aligned rectangular cells [m], from the cell Jacobian."""
        J = ufl.Jacobian(self.mesh)
        return abs(J[0, 0]) + abs(J[0, 1]), abs(J[1, 0]) + abs(J[1, 1])


EXIT_CELLS = 3.5  # cells of numerics.h_wrap_exit per exit length below which run_full_width warns
TRANSIENT_EXIT_RATIO = 4.0  # h_wrap_line / h_wrap_exit of a transient run that leaves it unset


def wrap_exit_size(scene: Scene) -> float:
    """The cell size along x at the wrap exit line L2 [m]: ``numerics.h_wrap_exit`` where set;
    otherwise ``h_wrap_line`` for a steady run and ``h_wrap_line / TRANSIENT_EXIT_RATIO`` for
    ``analysis.kind = "transient"``. A transient start passes through the thin films of low
    speed, whose exit length sqrt(2 R h) is a few cells of h_wrap_line (0.4 um, two 50 um cells
    on the default scene: the TS steps fall to 4e-7 s there); the steady continuation steps over
    them, and on its converged state the finer exit moves the figures by 0.05 % for +10 % time
    (README, Transient runs; runs/recorded/benchmark_transient.txt)."""
    n = scene.numerics
    if n.h_wrap_exit is not None:
        return n.h_wrap_exit
    return n.h_wrap_line / (TRANSIENT_EXIT_RATIO if scene.analysis.kind == "transient" else 1.0)


TRANSIENT_GROWTH_X = 1.3  # the largest x grading of a transient run that leaves it unset


def x_growth(scene: Scene) -> float:
    """The largest ratio of neighbouring cell sizes along x: ``numerics.growth_x`` where set;
    otherwise ``growth`` for a steady run and at most TRANSIENT_GROWTH_X for ``analysis.kind =
    "transient"``. A transient start carries the exit's pressure spike 50-130 um downstream of
    the exit line L2 as the film builds up; at growth 1.5 the cells there grow to 15-25 um, and
    from 0.24 of the speed on Newton fails at the outermost lands' edges at every step the TS
    tries (the default scene's adaptive transient crawled at 0.28 of its speed after 8 minutes).
    At 1.3 along x it reaches the steady state (README, Transient runs;
    runs/recorded/benchmark_transient.txt)."""
    n = scene.numerics
    if n.growth_x is not None:
        return n.growth_x
    if scene.analysis.kind == "transient":
        return min(n.growth, TRANSIENT_GROWTH_X)
    return n.growth


# geometry/'s parameter names -> the scene keys they come from
SCENE_KEYS = {**{k: f"tape.{k}" for k in ("length", "width")},
              **{k: f"roller.{k}" for k in ("land_width", "groove_width", "wrap_start", "wrap_end",
                                            "pattern_offset")}}
_GEOMETRY_NAME = re.compile(r"(?<![\w.])(h_\w+|growth_x|growth|" + "|".join(SCENE_KEYS) + r")(?!\w)")


def geometry_params(scene: Scene):
    """The geometry parameters of a scene (full-width or single-land cell); a SceneError naming
    the scene's keys where geometry/ refuses them."""
    try:
        return _geometry_params(scene)
    except ValueError as err:
        raise SceneError(_GEOMETRY_NAME.sub(
            lambda m: SCENE_KEYS.get(m.group(1), f"numerics.{m.group(1)}"), str(err))) from None


def _geometry_params(scene: Scene):
    t, r, n = scene.tape, scene.roller, scene.numerics
    sizes = dict(h_land_edge=n.h_land_edge, h_groove_edge=n.h_groove_edge, h_land=n.h_land,
                 h_groove=n.h_groove, h_wrap_line=n.h_wrap_line, h_wrap_exit=wrap_exit_size(scene), h_wrap=n.h_wrap,
                 h_free=n.h_free, growth=n.growth, growth_x=x_growth(scene))
    if scene.analysis.domain == "single-land":
        return SingleLandGeometry(length=t.length, land_width=r.land_width, groove_width=r.groove_width,
                                  wrap_start=r.wrap_start, wrap_end=r.wrap_end, **sizes)
    return FullWidthGeometry(length=t.length, width=t.width, land_width=r.land_width,
                             groove_width=r.groove_width, wrap_start=r.wrap_start,
                             wrap_end=r.wrap_end, pattern_offset=r.pattern_offset,
                             grooved=r.grooved, **sizes)


class MeshError(RuntimeError):
    """gmsh or a builder failed on a geometry that passed the checks (raised on every rank)."""


def build_domain(params, comm=MPI.COMM_WORLD) -> Domain:
    """Mesh the geometry with gmsh on rank 0 and distribute it over ``comm``. Raises, on every
    rank, ValueError for what the builder refuses (too many cells) and MeshError where gmsh or
    the builder fails."""
    builder = build_single_land if isinstance(params, SingleLandGeometry) else build_full_width
    if comm.rank == 0:
        gmsh.initialize(["gmsh", "-nopopup"], False)
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("groovefoil")
    try:
        tags = _built(comm, builder, params)
        mesh, cell_tags, facet_tags = compat.model_to_mesh(gmsh.model if comm.rank == 0 else None,
                                                           comm, 0, gdim=2)
    finally:
        if comm.rank == 0:
            gmsh.finalize()
    return _with_indicators(mesh, cell_tags, facet_tags, tags)


def _built(comm, builder, params):
    """The builder's tags, from gmsh on rank 0; what it refuses (ValueError) or where gmsh fails
    (MeshError) is raised on every rank, not on rank 0 alone."""
    try:
        return on_root(comm, builder, gmsh.model, params)
    except ValueError:
        raise
    except Exception as err:  # noqa: BLE001 - gmsh raises plain Exception
        raise MeshError(f"gmsh could not mesh this geometry ({type(err).__name__}: {err})") from err


def _with_indicators(mesh, cell_tags, facet_tags, tags) -> Domain:
    V0 = compat.functionspace(mesh, "DG", 0)
    land, wrap, land_index = fem.Function(V0), fem.Function(V0), fem.Function(V0)
    edges = np.array([(y0, y1) for _, y0, y1 in tags.lands]).reshape(-1, 2)

    def index_of(x):
        inside = (x[1][:, None] > edges[:, 0]) & (x[1][:, None] < edges[:, 1])
        return np.where(inside.any(axis=1), inside.argmax(axis=1), -1).astype(float)

    land_index.interpolate(index_of)
    land.interpolate(lambda x: (index_of(x) >= 0).astype(float))
    wrap.interpolate(lambda x: ((x[0] > tags.wrap_start) & (x[0] < tags.wrap_end)).astype(float))
    for f in (land, wrap, land_index):
        f.x.scatter_forward()
    return Domain(mesh, cell_tags, facet_tags, tags, land, wrap, land_index, _air_cells(mesh, land))


def _air_cells(mesh, land: fem.Function):
    """Cell tags AIR_CELLS / DRY_CELLS from the DG0 land indicator (owned and ghost cells)."""
    dim = mesh.topology.dim
    imap = mesh.topology.index_map(dim)
    cells = np.arange(imap.size_local + imap.num_ghosts, dtype=np.int32)
    dofs = np.array([land.function_space.dofmap.cell_dofs(c)[0] for c in cells], dtype=np.int64)
    values = np.where(land.x.array[dofs] > 0.5, AIR_CELLS, DRY_CELLS).astype(np.int32)
    return dmesh.meshtags(mesh, dim, cells, values)
