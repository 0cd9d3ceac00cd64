"""The tape's Jacobian matrix with the nonzero pattern its forms can fill, and no more.

dolfinx gives a form with interior-facet integrals the couplings of every dof of the two cells
on each interior facet. On the mixed (w, p) space that includes the pressure's, which no term
fills: only the plate's C0 interior-penalty terms couple across facets, and they hold w alone.
On the default scene those structural zeros were 38 % of the reduced system MUMPS factorises
(8.65e6 entries against 5.38e6), and they doubled its factorisation (2.25e10 against 1.09e10
operations, 6.3e7 against 4.2e7 factor entries, the largest front 898 against 557:
docs/performance.md, The Jacobian's pattern). Here the pattern is every field's couplings
within a cell plus the deflection's across the interior facets.

Assemblies of facet forms into such a matrix skip zero values (MAT_IGNORE_ZERO_ENTRIES): the
facet kernels' pressure blocks, exact zeros, fall outside the pattern. A nonzero value outside
it would be lost: PETSc refuses the new entry, and dolfinx's release assemblers do not look at
MatSetValuesLocal's error code. So a new form that couples other dofs across facets must widen
the pattern; tests/test_sparsity.py assembles every Jacobian the solvers use (steady, dry,
transient) into it and into dolfinx's own pattern and compares them, and fails then.
"""
from __future__ import annotations

import numpy as np
from dolfinx import cpp
from petsc4py import PETSc

from solver import compat


def _facet_neighbours(mesh) -> np.ndarray:
    """For every local cell (ghosts included), the cells across each of its facets, as a
    (cells, facets per cell) array; the cell itself stands in where a facet has no other cell
    (the boundary, or a ghost cell's facet whose far cell is not on this rank)."""
    topology, tdim = mesh.topology, mesh.topology.dim
    topology.create_connectivity(tdim, tdim - 1)
    topology.create_connectivity(tdim - 1, tdim)
    c2f, f2c = topology.connectivity(tdim, tdim - 1), topology.connectivity(tdim - 1, tdim)
    c2f_offsets, f2c_offsets = np.asarray(c2f.offsets), np.asarray(f2c.offsets)
    facets_per_cell = np.diff(c2f_offsets)
    if facets_per_cell.min() != facets_per_cell.max():
        raise ValueError("jacobian_pattern: one cell type per mesh is handled, not a mix")
    f2c_array = np.asarray(f2c.array)
    first = f2c_array[f2c_offsets[:-1]]
    second = np.where(np.diff(f2c_offsets) == 2, f2c_array[np.minimum(f2c_offsets[:-1] + 1,
                                                                      len(f2c_array) - 1)], -1)
    facets = np.asarray(c2f.array).reshape(len(c2f_offsets) - 1, facets_per_cell[0])
    cell = np.arange(facets.shape[0])[:, None]
    other = np.where(first[facets] == cell, second[facets], first[facets])
    return np.where(other >= 0, other, cell)


def jacobian_pattern(space, deflection_dofmap):
    """The finalised sparsity pattern on ``space`` (the mixed W, or V without air): all of a
    cell's dofs with each other, and the deflection's dofs (``deflection_dofmap``, in
    ``space``'s numbering: W.sub(0).dofmap, or V's own) with those of the cells across each of
    the cell's facets. The column blocks are gathered with numpy, so the loop over the cells
    only inserts (two dense blocks a cell; a repeated column, the cell standing in for a
    missing neighbour, is merged when the pattern is finalised)."""
    dofmap = space.dofmap
    imap, bs = dofmap.index_map, dofmap.index_map_bs
    if bs != 1:
        raise ValueError(f"jacobian_pattern: a dofmap block size of 1 is handled, not {bs}")
    pattern = cpp.la.SparsityPattern(space.mesh.comm, [imap, imap], [bs, bs])
    cells = compat.dofmap_cells(dofmap)
    w_cells = compat.dofmap_cells(deflection_dofmap)
    neighbours = _facet_neighbours(space.mesh)
    w_columns = np.ascontiguousarray(
        np.concatenate([w_cells, w_cells[neighbours].reshape(len(w_cells), -1)], axis=1))
    insert = pattern.insert
    for rows, w_rows, columns in zip(cells, w_cells, w_columns):
        insert(rows, rows)
        insert(w_rows, columns)
    compat.finalize_pattern(pattern)
    return pattern


def jacobian_matrix(problem) -> PETSc.Mat:
    """An AIJ matrix for ``problem``'s Jacobian (a TapeProblem) on :func:`jacobian_pattern`,
    its whole structure set (to zeros), then set to skip zero values on assembly (module
    docstring). The structure is set through the CSR preallocation: PETSc drops the entries an
    assembly leaves unset, and a later nonzero there would be a new one. Rows and columns are
    W's dofs in its global numbering, with its local-to-global map for dolfinx's assemblers."""
    W, comm = problem.W, problem.W.mesh.comm
    deflection = W.sub(0).dofmap if problem.with_air else W.dofmap
    pattern = jacobian_pattern(W, deflection)
    imap = W.dofmap.index_map
    n, N = imap.size_local, imap.size_global
    offsets, local = compat.pattern_csr(pattern)
    offsets = offsets[:n + 1]  # the owned rows (0.5 keeps the ghost rows after them)
    local = local[:offsets[-1]]
    columns = _sorted_rows(offsets, local, n,
                           pattern.column_index_map().local_to_global(local.astype(np.int32)))
    A = PETSc.Mat().createAIJ(((n, N), (n, N)), comm=comm,
                              csr=(offsets.astype(PETSc.IntType), columns.astype(PETSc.IntType)))
    lgmap = PETSc.LGMap().create(
        imap.local_to_global(np.arange(n + imap.num_ghosts, dtype=np.int32)).astype(PETSc.IntType),
        comm=comm)
    A.setLGMap(lgmap, lgmap)
    lgmap.destroy()
    A.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)
    A.setOption(PETSc.Mat.Option.IGNORE_ZERO_ENTRIES, True)
    return A


def _sorted_rows(offsets, local, n: int, columns) -> np.ndarray:
    """The global ``columns`` (of the local ones ``local``, sorted in each row) sorted in each
    row, as PETSc's CSR preallocation wants them. The owned columns (local < n) keep their order
    in the global numbering; only the rows with a ghost column are sorted again."""
    ghost = np.flatnonzero(local >= n)
    if ghost.size == 0:
        return columns
    rows = np.unique(np.searchsorted(offsets, ghost, side="right") - 1)
    starts, lengths = offsets[rows], offsets[rows + 1] - offsets[rows]
    first = np.cumsum(lengths) - lengths
    part = np.repeat(starts - first, lengths) + np.arange(lengths.sum())  # those rows' entries
    order = np.lexsort((columns[part], np.repeat(rows, lengths)))
    columns[part] = columns[part[order]]
    return columns

