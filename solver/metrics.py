"""The figures that matter, reduced over the communicator (every rank gets the same numbers).

Contact loads are taken from the nodal contact forces f_i = integral of pc phi_i (asperity) or
the VI reaction at the active nodes (rigid), so both models share one path. The line load of a
land at the wrap centre is the weak evaluation sum_i f_i g(x_i) over the land's dofs, with g a
cos^2 bump of unit integral centred on the wrap centre (half-width a quarter of the wrap).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem import petsc as fem_petsc
from mpi4py import MPI
from petsc4py import PETSc

from solver import compat
from solver.contact import guide_recess
from solver.problem import LENGTH_SCALE


@dataclass
class Owned:
    """Owned dof data of the deflection space as numpy arrays (physical units)."""
    x: np.ndarray
    y: np.ndarray
    w: np.ndarray          # [m]
    h: np.ndarray          # clearance to the land plane [m]
    land: np.ndarray       # land number of the dof, -1 off the lands
    contact: np.ndarray    # nodal contact force [N] (law + VI reaction)
    reaction: np.ndarray   # the VI reaction part of it [N] (zero without a VI)
    residual: np.ndarray   # the shell residual without BC modification [N] (support reactions)
    air: np.ndarray        # nodal air force, integral of (p - pa) phi_i [N]
    area: np.ndarray       # lumped nodal area [m^2]
    dirichlet: np.ndarray  # bool


def _owned(problem) -> int:
    imap = problem.V.dofmap.index_map
    return imap.size_local * problem.V.dofmap.index_map_bs


def _assemble_owned(form) -> np.ndarray:
    vec = fem_petsc.assemble_vector(fem.form(form))
    vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    out = vec.array.copy()
    vec.destroy()
    return out


def owned_data(problem) -> Owned:
    """Gather the nodal data the metrics need, on the owned dofs of this rank."""
    n = _owned(problem)
    coords = problem.V.tabulate_dof_coordinates()[:n]
    t, scene = problem.domain.tags, problem.scene
    w = problem.w.x.array[:n] * LENGTH_SCALE
    h = w + guide_recess(coords[:, 0], t.wrap_start, t.wrap_end, scene.roller.radius)
    land = np.full(n, -1)
    for k, (_, y0, y1) in enumerate(problem.domain.lands):
        land[(coords[:, 1] >= y0 - 1e-9) & (coords[:, 1] <= y1 + 1e-9)] = k
    v = ufl.TestFunction(problem.V)
    area = _assemble_owned(v * ufl.dx(domain=problem.domain.mesh))
    dirichlet = np.zeros(n, dtype=bool)
    dirichlet[problem.support_dofs[problem.support_dofs < n]] = True
    dxq = ufl.dx(domain=problem.domain.mesh,
                 metadata={"quadrature_degree": scene.numerics.quadrature_degree})
    contact = _assemble_owned(problem.contact_pressure() * v * dxq)
    residual = _assemble_owned(problem.shell_residual_ufl) * problem.scene.belt_wrap_pressure
    reaction = np.zeros(n)
    if problem.rigid:  # the VI reaction: the residual at the active land nodes
        reaction = np.where((land < 0) | dirichlet, 0.0, residual)
    air = np.zeros(n)
    if problem.with_air:
        air = _assemble_owned(problem.c["bwp"] * problem.p * v * dxq)  # a Constant: one compiled form per sweep
    return Owned(coords[:, 0], coords[:, 1], w, h, land, contact + reaction, reaction, residual,
                 air, area, dirichlet)


def centre_weight(x: np.ndarray, wrap_start: float, wrap_end: float) -> np.ndarray:
    """g(x): cos^2 bump of unit integral on the central half of the wrap [1/m]."""
    centre, half = 0.5 * (wrap_start + wrap_end), 0.25 * (wrap_end - wrap_start)
    s = (x - centre) / half
    return np.where(np.abs(s) < 1, np.cos(0.5 * np.pi * s) ** 2 / half, 0.0)


def wrap_weight(x: np.ndarray, wrap_start: float, wrap_end: float, tol: float = 1e-12) -> np.ndarray:
    """Nodal weights of the wrap indicator: 1 inside, 1/2 on the tangency lines."""
    inside = (x > wrap_start + tol) & (x < wrap_end - tol)
    on = (np.abs(x - wrap_start) <= tol) | (np.abs(x - wrap_end) <= tol)
    return inside + 0.5 * on


@dataclass
class LandLoads:
    index: int
    y_min_m: float
    y_max_m: float
    contact_line_load_N_per_m: float
    air_line_load_N_per_m: float
    contact_force_N: float
    air_force_N: float


def land_loads(problem, data: Owned) -> list[LandLoads]:
    """Per-land contact line load at the wrap centre and contact force in the wrap."""
    comm, t = problem.domain.comm, problem.domain.tags
    g = centre_weight(data.x, t.wrap_start, t.wrap_end)
    chi = wrap_weight(data.x, t.wrap_start, t.wrap_end)
    out = []
    for k, (_, y0, y1) in enumerate(problem.domain.lands):
        on = data.land == k
        sums = [float(np.sum(f[on] * wt[on])) for f in (data.contact, data.air) for wt in (g, chi)]
        line, force, air_line, air_force = comm.allreduce(np.array(sums), op=MPI.SUM)
        out.append(LandLoads(k, y0, y1, line, air_line, force, air_force))
    return out


def cells_containing(mesh, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local cells that hold the (n, 3) points: (indices of the points found, one cell each).

    The meshes are axis-aligned rectangles (geometry.builders), so a candidate of the
    bounding-box tree holds a point where the point lies in the cell's own box (to 1e-9 of its
    size). dolfinx's compute_colliding_cells is not used: with its absolute tolerance it missed
    points inside cells of a few um (FEniCS/dolfinx#2774; dolfinx 0.5.2: 3 of 26 points along the
    default scene's edge land at the wrap exit, whose cells are 5 by 36 um)."""
    candidates = compat.cell_candidates(mesh, points)
    nodes = compat.geometry_cells(mesh)
    xy = mesh.geometry.x[:, :2]
    found, cells = [], []
    for i in range(points.shape[0]):
        for c in candidates.links(i):
            corners = xy[nodes[c]]
            lo, hi = corners.min(axis=0), corners.max(axis=0)
            tol = 1e-9 * (hi - lo).max()
            if np.all(points[i, :2] >= lo - tol) and np.all(points[i, :2] <= hi + tol):
                found.append(i)
                cells.append(c)
                break
    return np.asarray(found, dtype=np.int32), np.asarray(cells, dtype=np.int32)


def point_values(u: fem.Function, points: np.ndarray) -> np.ndarray:
    """Values of a scalar Function at (n, 2) points, on every rank (NaN where outside)."""
    comm = u.function_space.mesh.comm
    pts = np.zeros((points.shape[0], 3))
    pts[:, :2] = points
    found, cells = cells_containing(u.function_space.mesh, pts)
    local = np.full(points.shape[0], -np.inf)
    if found.size:
        local[found] = u.eval(pts[found], cells).reshape(-1)
    values = np.empty_like(local)
    comm.Allreduce(local, values, op=MPI.MAX)
    return np.where(np.isfinite(values), values, np.nan)


@dataclass
class ForceBalance:
    """Vertical force balance of the tape [N]: the belt-wrap pull-down is carried by contact,
    air, the hoop stiffness (-integral of Ds w) and the supports (their reactions)."""
    belt_wrap: float
    contact: float
    air: float
    hoop: float
    supports: float
    residual: float = field(init=False)

    def __post_init__(self):
        carried = self.contact + self.air + self.hoop + self.supports
        # relative to the belt-wrap load; with none (a tension schedule at 0), to what is carried
        scale = self.belt_wrap or sum(abs(v) for v in (self.contact, self.air, self.hoop, self.supports))
        self.residual = abs(self.belt_wrap - carried) / scale if scale > 0 else 0.0


def traction_ratio(contact: float, load: float) -> float:
    """The traction ratio: the contact's share [-] of the belt-wrap ``load`` [N] at the tension
    applied; NaN where there is no load (a transient tension schedule at 0)."""
    return contact / load if load > 0 else float("nan")


def force_balance(problem, data: Owned) -> ForceBalance:
    comm, c, d = problem.domain.comm, problem.c, problem.domain
    bwp = problem.belt_wrap_pressure  # at the tension applied (a transient schedule's)
    supports = comm.allreduce(float(data.residual[data.dirichlet].sum()), op=MPI.SUM)
    hoop_form = fem.form(c["Ds"] * d.wrap * c["W"] * problem.w * ufl.dx(domain=d.mesh))
    hoop = comm.allreduce(fem.assemble_scalar(hoop_form), op=MPI.SUM)
    area = comm.allreduce(fem.assemble_scalar(fem.form(d.wrap * ufl.dx(domain=d.mesh))), op=MPI.SUM)
    contact = comm.allreduce(float(data.contact.sum()), op=MPI.SUM)
    air = comm.allreduce(float(data.air.sum()), op=MPI.SUM)
    return ForceBalance(bwp * area, contact, air, -hoop, supports)


def load_shares(balance: dict) -> dict:
    """Shares of the belt-wrap load that the air, the contact, the hoop stiffness and the
    supports carry (``balance``: summary.json's force_balance_N), and air / contact (inf
    without contact). The traction ratio is the contact's share, so where the air carries
    several times more, a relative error e of the air's moves it by about -(air / contact) e
    (README, Ch. 4: 8.5-8.7 times observed on the (250, 250) um roller)."""
    shares = {k: balance[k] / balance["belt_wrap"] for k in ("air", "contact", "hoop", "supports")}
    shares["amplification"] = balance["air"] / balance["contact"] if balance["contact"] > 0 else float("inf")
    return shares


def centre_line_overpressure(problem) -> float:
    """max over the wrap-centre line of (p - pa) / BWP (0 without air), from the pressure's nodes
    on the node column nearest the wrap centre."""
    if not problem.with_air:
        return 0.0
    comm, t = problem.domain.comm, problem.domain.tags
    n = problem.Q.dofmap.index_map.size_local
    x = problem.Q.tabulate_dof_coordinates()[:n, 0]
    centre = 0.5 * (t.wrap_start + t.wrap_end)
    gaps = comm.allgather(np.abs(x - centre).min(initial=np.inf))
    column = np.abs(np.abs(x - centre) - min(gaps)) < 1e-12
    return comm.allreduce(float(problem.p.x.array[:n][column].max(initial=-np.inf)), op=MPI.MAX)


def air_pressure_extremes(problem) -> dict:
    """Smallest and largest absolute air pressure p [Pa] over the pressure nodes and where
    they lie (x, y) [m]; empty without air. Reduced over the communicator."""
    if not problem.with_air:
        return {}
    comm, s = problem.domain.comm, problem.scene
    n = problem.Q.dofmap.index_map.size_local
    p = s.air.ambient_pressure + problem.c["bwp"].value * problem.p.x.array[:n]
    xy = problem.Q.tabulate_dof_coordinates()[:n, :2]
    out = {}
    for name, pick in (("min", np.argmin), ("max", np.argmax)):
        k = int(pick(p)) if n else None
        local = (float(p[k]), [float(v) for v in xy[k]]) if n else None
        found = [c for c in comm.allgather(local) if c is not None]
        value, point = (min if name == "min" else max)(found, key=lambda c: c[0])
        out[name] = {"p_Pa": value, "point_m": point}
    return out


def nodal_contact_pressure(problem, data: Owned) -> np.ndarray:
    """Contact pressure at the owned dofs [Pa]: the contact law at the nodes, plus (VI) the
    reaction divided by the lumped nodal area (mesh dependent at the corner line loads)."""
    c = problem.c
    if problem.rigid:
        law = np.where(data.h < 0, c["P_pen"].value * (data.h / c["delta"].value) ** 2, 0.0)
    else:
        sigma = c["sigma"].value
        law = np.where(data.h < sigma, c["P0"].value * (1 - data.h / sigma) ** 2, 0.0)
    safe = np.where(data.area > 0, data.area, 1.0)
    return np.where(data.land >= 0, law + np.maximum(data.reaction, 0.0) / safe, 0.0)


def _land_column(problem, data: Owned, land: int, x: float, *fields: np.ndarray) -> tuple:
    """(y [m], then each nodal field of ``fields``) on the dofs of land ``land`` on the node
    column nearest to ``x``, gathered on every rank and sorted by y."""
    comm = problem.domain.comm
    xs = np.concatenate(comm.allgather(data.x))
    x_col = xs[np.argmin(np.abs(xs - x))]
    on = (data.land == land) & np.isclose(data.x, x_col, rtol=0, atol=1e-12)
    y, first = np.unique(np.concatenate(comm.allgather(data.y[on])), return_index=True)
    return (y, *(np.concatenate(comm.allgather(f[on]))[first] for f in fields))


@dataclass
class ContactPattern:
    """Where a land touches, across the land at one x (the closed form's three states)."""
    state: int                # 1 corners only, 2 corners and centre line, 3 corners and a patch
    corners: bool
    patch_width_m: float      # extent of the central contact (0 for none, ~one cell for a line)
    cell_size_m: float        # the largest cell across the land, to judge a line from a patch


def contact_pattern(problem, data: Owned, land: int, x: float, threshold: float = 0.5) -> ContactPattern:
    """Classify the contact of land ``land`` on the node column nearest to ``x``: a node is in
    contact where its nodal pressure exceeds ``threshold`` * BWP."""
    y, f = _land_column(problem, data, land, x, nodal_contact_pressure(problem, data))
    active = f > threshold * problem.scene.belt_wrap_pressure
    corners = bool(active[0] and active[-1])
    inner = active.copy()
    inner[[0, -1]] = False
    cell = _largest_cell(y, problem.scene.numerics.degree)
    if not inner.any():
        return ContactPattern(1, corners, 0.0, cell)
    width = float(y[inner].max() - y[inner].min())
    return ContactPattern(2 if width <= cell else 3, corners, width, cell)


def _largest_cell(y: np.ndarray, degree: int) -> float:
    """The largest cell [m] across a node column ``y`` of Q_degree nodes (every degree-th
    node a cell's vertex, whatever the spacing inside a cell)."""
    if y.size <= degree:
        return 0.0
    return float(np.max(y[degree::degree] - y[:-degree:degree]))


@dataclass
class EdgeContact:
    """The contact at a land's lower edge, across the land at one x."""
    clearance_m: float    # h at the edge
    width_m: float        # how far from the edge h < sigma (0: no contact)
    seal_width_m: float   # how far from the edge h < the film floor (0: none)
    edge_cell_m: float    # the edge cell's size across the land (degree node gaps)


def _width_below(s: np.ndarray, h: np.ndarray, level: float) -> float:
    """How far from s[0] the nodal h stays below ``level`` (linear between nodes; 0 where h[0]
    is not below it, s[-1] where h never reaches it)."""
    if not h[0] < level:
        return 0.0
    out = np.flatnonzero(h >= level)
    if not out.size:
        return float(s[-1])
    k = out[0]
    return float(s[k - 1] + (level - h[k - 1]) * (s[k] - s[k - 1]) / (h[k] - h[k - 1]))


def edge_contact(problem, data: Owned, land: int, x: float) -> EdgeContact:
    """The contact of land ``land`` at its lower edge, on the node column nearest to ``x``: where
    the air lifts the land's interior, this strip of a few um carries all its contact, and the
    band of it where h is below the film floor seals the air over the land (README, Ch. 4)."""
    _, y0, y1 = problem.domain.lands[land]
    y, h = _land_column(problem, data, land, x, data.h)
    s = y - y0
    lower = s <= 0.5 * (y1 - y0)
    s, h = s[lower], h[lower]
    scene = problem.scene
    return EdgeContact(float(h[0]), _width_below(s, h, scene.contact.engagement_height),
                       _width_below(s, h, scene.air.film_floor),
                       _edge_cell(s, scene.numerics.degree))


def _edge_cell(s: np.ndarray, degree: int) -> float:
    """The size [m] of the cell at s[0] of a Q_degree node column (NaN without one)."""
    return float(s[degree] - s[0]) if s.size > degree else float("nan")
