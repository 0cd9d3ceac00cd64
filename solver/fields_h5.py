"""Read the saved fields (``fields.xdmf`` + ``fields.h5``) and sample them, without dolfinx.

``solver.output.write_fields`` stores degree-1 nodal fields on a quadrilateral mesh through
dolfinx's XDMFFile. The HDF5 dataset paths are taken from the XDMF XML (not hard-coded), so
files of dolfinx 0.5.2 and 0.9.0 both read. Only numpy, h5py and the standard library are
imported here: post-processing needs neither dolfinx nor MPI.

Coordinates are in metres; field values in the units they were written with (``w``, ``h``
[m], ``pc``, ``p_minus_pa`` [Pa], ``pc_over_bwp``, ``p_over_bwp`` [-]).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

XDMF_NAME = "fields.xdmf"


class FieldsError(Exception):
    """The output directory, its XDMF/HDF5 files or a requested field are missing or unreadable."""


@dataclass(frozen=True)
class Fields:
    """The nodal fields of one output.

    ``points``: (n, 2) node coordinates [m]; ``quads``: (m, 4) node indices per cell,
    counter-clockwise; ``values``: field name -> (n,) nodal values; ``datasets``: what was read,
    ``"geometry"``, ``"topology"`` and each field name -> its HDF5 path.
    """

    points: np.ndarray
    quads: np.ndarray
    values: dict[str, np.ndarray]
    datasets: dict[str, str] = field(default_factory=dict)

    def triangles(self) -> np.ndarray:
        """(2m, 3) node indices: every quadrilateral split along its 0-2 diagonal."""
        q = self.quads
        return np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])

    def sample(self, names: list[str], at: np.ndarray) -> dict[str, np.ndarray]:
        """Values of the fields ``names`` at (k, 2) points ``at`` [m] by the bilinear (Q1)
        interpolation of the solver's degree-1 Functions; NaN outside the mesh."""
        missing = [n for n in names if n not in self.values]
        if missing:
            raise FieldsError(f"no field {', '.join(missing)} in the output "
                              f"(it has: {', '.join(self.values)})")
        cells, weights = locate(self.points, self.quads, at)
        inside = cells >= 0
        out = {}
        for name in names:
            v = np.full(cells.size, np.nan)
            v[inside] = np.einsum("kj,kj->k", weights[inside], self.values[name][self.quads[cells[inside]]])
            out[name] = v
        return out


@dataclass(frozen=True)
class _Layout:
    """Where the XDMF file says the mesh and the fields are in its HDF5 file."""

    h5_file: Path
    geometry: str
    topology: str
    topology_type: str
    attributes: dict[str, str]   # field name -> dataset path (the latest time)


def read_fields(out_dir: Path | str, names: list[str] | None = None) -> Fields:
    """Read the mesh and the fields ``names`` (default: every field) of an output directory."""
    layout = _parse_xdmf(Path(out_dir) / XDMF_NAME)
    wanted = list(layout.attributes) if names is None else list(names)
    missing = [n for n in wanted if n not in layout.attributes]
    if missing:
        raise FieldsError(f"{layout.h5_file.parent / XDMF_NAME} has no field {', '.join(missing)} "
                          f"(it has: {', '.join(layout.attributes)})")
    if layout.topology_type.lower() != "quadrilateral":
        raise FieldsError(f"expected quadrilateral cells, the XDMF says {layout.topology_type!r}")
    with _open_h5(layout.h5_file) as h5:
        points = _dataset(h5, layout.geometry)[:, :2].astype(float)
        quads = _counter_clockwise(points, _dataset(h5, layout.topology).astype(np.int64))
        values = {}
        for name in wanted:
            v = _dataset(h5, layout.attributes[name])
            if v.shape[0] != points.shape[0] or v.size != points.shape[0]:
                raise FieldsError(f"field {name!r}: {v.shape} values for {points.shape[0]} nodes "
                                  "(expected one scalar per node)")
            values[name] = v.reshape(-1).astype(float)
    datasets = {"geometry": layout.geometry, "topology": layout.topology,
                **{n: layout.attributes[n] for n in wanted}}
    return Fields(points=points, quads=quads, values=values, datasets=datasets)


def field_names(out_dir: Path | str) -> list[str]:
    """Names of the fields an output's XDMF file lists."""
    return list(_parse_xdmf(Path(out_dir) / XDMF_NAME).attributes)


def _parse_xdmf(path: Path) -> _Layout:
    """Find the mesh grid (Topology and Geometry with HDF DataItems) and every node attribute."""
    if not path.parent.is_dir():
        raise FieldsError(f"{path.parent}: no such output directory")
    if not path.is_file():
        raise FieldsError(f"{path}: not found (run_full_width.py writes it unless output.fields = false)")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise FieldsError(f"{path}: not valid XML ({err})") from err
    mesh = next((g for g in root.iter("Grid") if g.find("Topology/DataItem") is not None
                 and g.find("Geometry/DataItem") is not None), None)
    if mesh is None:
        raise FieldsError(f"{path}: no grid with a Topology and a Geometry")
    h5_name, geometry = _hdf_ref(mesh.find("Geometry/DataItem"), path)
    h5_topo, topology = _hdf_ref(mesh.find("Topology/DataItem"), path)
    attributes: dict[str, tuple[float, str]] = {}
    for grid in root.iter("Grid"):
        time = grid.find("Time")
        t = float(time.get("Value", "0")) if time is not None else 0.0
        for attr in grid.findall("Attribute"):
            if attr.get("Center", "Node") != "Node":
                continue
            name = attr.get("Name")
            if name not in attributes or t >= attributes[name][0]:
                attributes[name] = (t, _hdf_ref(attr.find("DataItem"), path)[1])
    if h5_topo != h5_name:
        raise FieldsError(f"{path}: mesh geometry and topology in different files")
    return _Layout(h5_file=path.parent / h5_name, geometry=geometry, topology=topology,
                   topology_type=mesh.find("Topology").get("TopologyType", ""),
                   attributes={n: p for n, (_, p) in attributes.items()})


def _hdf_ref(item, xdmf: Path) -> tuple[str, str]:
    """(file name, dataset path) of an HDF DataItem such as ``fields.h5:/Function/w/0``."""
    if item is None or item.get("Format") != "HDF" or not (item.text or "").strip():
        raise FieldsError(f"{xdmf}: expected an HDF DataItem")
    name, _, dataset = item.text.strip().partition(":")
    return name, dataset


def _open_h5(path: Path) -> h5py.File:
    if not path.is_file():
        raise FieldsError(f"{path}: not found (the XDMF file refers to it)")
    try:
        return h5py.File(path, "r")
    except OSError as err:
        raise FieldsError(f"{path}: not a readable HDF5 file ({err})") from err


def _dataset(h5: h5py.File, path: str) -> np.ndarray:
    if path not in h5 or not isinstance(h5[path], h5py.Dataset):
        raise FieldsError(f"{h5.filename}: no dataset {path} (the XDMF file refers to it)")
    return h5[path][...]


def _counter_clockwise(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Quadrilaterals as counter-clockwise cycles. XDMF stores VTK order (a cycle); the
    tensor-product order (0, 1, 3, 2) of dolfinx's internal numbering is accepted too."""
    if quads.ndim != 2 or quads.shape[1] != 4 or quads.max(initial=0) >= points.shape[0]:
        raise FieldsError(f"topology of shape {quads.shape} is not a quadrilateral mesh "
                          f"on {points.shape[0]} nodes")
    for order in ([0, 1, 2, 3], [0, 1, 3, 2]):
        q = quads[:, order]
        a1, a2 = _signed_area(points, q[:, [0, 1, 2]]), _signed_area(points, q[:, [0, 2, 3]])
        if np.all(a1 > 0) and np.all(a2 > 0):
            return q
        if np.all(a1 < 0) and np.all(a2 < 0):
            return q[:, ::-1]
    raise FieldsError("the quadrilaterals are neither cycles nor in tensor-product order")


def _signed_area(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    a, b, c = points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]))


def locate(points: np.ndarray, quads: np.ndarray, at: np.ndarray,
           chunk: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """The cell holding each of the (k, 2) points ``at`` [m] (-1 outside every cell) and its
    (k, 4) Q1 shape-function values there, on counter-clockwise ``quads``. Candidate cells by
    bounding box, then the reference coordinates by Newton's method on the bilinear map."""
    at = np.asarray(at, dtype=float).reshape(-1, 2)
    corners = points[quads]                                      # (m, 4, 2)
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    tol = 1e-9 * float(np.ptp(points, axis=0).max())
    cells, weights = np.full(at.shape[0], -1), np.zeros((at.shape[0], 4))
    for start in range(0, at.shape[0], chunk):
        p = at[start:start + chunk]
        inside = np.all((p[:, None, :] >= lo - tol) & (p[:, None, :] <= hi + tol), axis=2)
        pi, ci = np.nonzero(inside)
        st = _reference_coordinates(corners[ci], p[pi])
        ok = np.all((st > -1e-8) & (st < 1 + 1e-8), axis=1)
        pi, ci, st = pi[ok], ci[ok], st[ok]
        first = np.unique(pi, return_index=True)[1]               # one cell per point
        cells[start + pi[first]] = ci[first]
        weights[start + pi[first]] = _shape(np.clip(st[first], 0.0, 1.0))
    return cells, weights


def _shape(st: np.ndarray) -> np.ndarray:
    """Q1 shape functions (k, 4) at reference points (s, t) in [0, 1]^2, counter-clockwise."""
    s, t = st[:, 0], st[:, 1]
    return np.column_stack([(1 - s) * (1 - t), s * (1 - t), s * t, (1 - s) * t])


def _reference_coordinates(corners: np.ndarray, p: np.ndarray, its: int = 12) -> np.ndarray:
    """(s, t) of points p (k, 2) in cells with corners (k, 4, 2): Newton on x(s, t) = p
    (exact after one step on parallelograms)."""
    st = np.full((p.shape[0], 2), 0.5)
    for _ in range(its):
        s, t = st[:, 0], st[:, 1]
        r = np.einsum("kj,kjd->kd", _shape(st), corners) - p
        ds = np.column_stack([-(1 - t), 1 - t, t, -t])
        dt = np.column_stack([-(1 - s), -s, s, 1 - s])
        j = np.stack([np.einsum("kj,kjd->kd", ds, corners),
                      np.einsum("kj,kjd->kd", dt, corners)], axis=2)   # (k, 2 [x, y], 2 [s, t])
        det = j[:, 0, 0] * j[:, 1, 1] - j[:, 0, 1] * j[:, 1, 0]
        det = np.where(np.abs(det) > 0, det, np.inf)
        st = st - np.column_stack([(j[:, 1, 1] * r[:, 0] - j[:, 0, 1] * r[:, 1]) / det,
                                   (-j[:, 1, 0] * r[:, 0] + j[:, 0, 0] * r[:, 1]) / det])
    return st
