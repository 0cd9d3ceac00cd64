"""Every difference between dolfinx 0.5.2 (Debian 12) and 0.9.0 (Debian 13), and the stacks
that come with them, and nothing else.

The rest of the code is written against the 0.9 API and calls these shims where 0.5.2 differs.
On Debian 12, FFCx 0.5 builds each new form with distutils, whose progress setuptools (66, in a
venv) logs on the root logger at INFO, to the stderr handler FFCx's import installs: a fresh
machine's first run printed 68 lines of 'INFO:root:x86_64-linux-gnu-gcc ...' (FFCx captures
stdout only). Importing this module drops those records (QuietBuild); Debian 13 prints none.
"""
from __future__ import annotations

import logging

import dolfinx
import numpy as np
from dolfinx import fem, geometry
from dolfinx import mesh as dmesh

DOLFINX_VERSION = tuple(int(p) for p in dolfinx.__version__.split(".")[:2])


class QuietBuild(logging.Filter):
    """Drops what distutils logs on the root logger below WARNING (its build progress); its
    warnings and errors, and every other record, pass."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not (record.name == "root" and record.levelno < logging.WARNING
                    and "distutils" in record.pathname)


if not any(isinstance(f, QuietBuild) for f in logging.getLogger().filters):
    logging.getLogger().addFilter(QuietBuild())


def functionspace(mesh, family: str, degree: int, shape: tuple[int, ...] | None = None):
    """A Lagrange-type function space (``fem.functionspace`` in 0.9, ``FunctionSpace`` in 0.5)."""
    if hasattr(fem, "functionspace"):
        return fem.functionspace(mesh, (family, degree) if shape is None else (family, degree, shape))
    return fem.FunctionSpace(mesh, (family, degree) if shape is None else (family, degree, shape[0]))


def mixed_space(mesh, parts: list[tuple[str, int]]):
    """A mixed space of scalar Lagrange-type parts, e.g. [("Lagrange", 2), ("Lagrange", 1)]."""
    if hasattr(fem, "functionspace"):
        import basix.ufl
        cell = mesh.basix_cell()
        return fem.functionspace(mesh, basix.ufl.mixed_element(
            [basix.ufl.element(family, cell, degree) for family, degree in parts]))
    import ufl
    cell = mesh.ufl_cell()
    return fem.FunctionSpace(mesh, ufl.MixedElement(
        [ufl.FiniteElement(family, cell, degree) for family, degree in parts]))


def petsc_vec(u: fem.Function):
    """The PETSc vector wrapping a Function's values (``u.x.petsc_vec`` / ``u.vector``)."""
    return u.x.petsc_vec if hasattr(u.x, "petsc_vec") else u.vector


def model_to_mesh(model, comm, rank: int = 0, gdim: int = 2):
    """gmsh model -> (mesh, cell_tags, facet_tags), ghosted across shared facets.

    Interior-facet integrals (the C0 interior penalty) need ghost cells on shared facets;
    0.9 no longer ghosts by default in parallel.
    """
    from dolfinx.io import gmshio
    if DOLFINX_VERSION >= (0, 6):
        partitioner = dmesh.create_cell_partitioner(dmesh.GhostMode.shared_facet)
        out = gmshio.model_to_mesh(model, comm, rank, gdim=gdim, partitioner=partitioner)
    else:
        out = gmshio.model_to_mesh(model, comm, rank, gdim=gdim)
    if hasattr(out, "mesh"):  # 0.10 returns a MeshData record
        return out.mesh, out.cell_tags, out.facet_tags
    return out


def interpolation_points(V):
    """Reference interpolation points of a space's element (a method in 0.5, a property later)."""
    pts = V.element.interpolation_points
    return pts() if callable(pts) else pts


def expression(ufl_expr, V) -> fem.Expression:
    """A compiled UFL expression evaluated at V's interpolation points."""
    return fem.Expression(ufl_expr, interpolation_points(V))


def cell_candidates(mesh, points: np.ndarray):
    """The bounding-box tree's candidate cells of the (n, 3) points (an AdjacencyList: cells
    whose box holds the point; dolfinx.geometry.bb_tree since 0.7, BoundingBoxTree before)."""
    tdim = mesh.topology.dim
    if hasattr(geometry, "bb_tree"):
        return geometry.compute_collisions_points(geometry.bb_tree(mesh, tdim), points)
    return geometry.compute_collisions(geometry.BoundingBoxTree(mesh, tdim), points)


def geometry_cells(mesh) -> np.ndarray:
    """The mesh geometry's nodes of every local cell, a (cells, nodes) int32 array."""
    return _cell_array(mesh.geometry.dofmap)


def dofmap_cells(dofmap) -> np.ndarray:
    """The dofmap's cell dofs as a (cells, dofs per cell) int32 array."""
    return _cell_array(dofmap.list)


def _cell_array(links) -> np.ndarray:
    """A per-cell table as a (cells, entries) int32 array: an AdjacencyList in 0.5, an array
    since 0.7 (dofmaps and the geometry's dofmap alike)."""
    if hasattr(links, "array"):
        links = links.array.reshape(len(links.offsets) - 1, -1)
    return np.ascontiguousarray(links, dtype=np.int32)


def finalize_pattern(pattern) -> None:
    """Finalise a dolfinx SparsityPattern (``assemble`` in 0.5, ``finalize`` since 0.6)."""
    if hasattr(pattern, "finalize"):
        pattern.finalize()
    else:
        pattern.assemble()


def pattern_csr(pattern) -> tuple[np.ndarray, np.ndarray]:
    """A finalised SparsityPattern's owned rows as (offsets, local column indices): its
    ``graph`` is an AdjacencyList in 0.5, the tuple (columns, offsets) since 0.8."""
    graph = pattern.graph
    if isinstance(graph, tuple):
        columns, offsets = graph
        return np.asarray(offsets), np.asarray(columns)
    return np.asarray(graph.offsets), np.asarray(graph.array)
