"""Point evaluation (solver.metrics.point_values, behind the CSV cross-sections, the flying
point and the refinement study's centre-land profile) finds every point inside the mesh, also
inside the thin cells at the land edges (dolfinx's compute_colliding_cells missed some)."""
import numpy as np
import pytest
from mpi4py import MPI

from dolfinx import fem

from solver import compat, metrics
from solver.mesh import build_domain, geometry_params
from solver.scene import load_scene


@pytest.fixture(scope="module")
def linear():
    """x + 1000 y [m] on Q1 over the default scene's mesh (5 um land edges), and its tags."""
    domain = build_domain(geometry_params(load_scene(None, [])), MPI.COMM_WORLD)
    f = fem.Function(compat.functionspace(domain.mesh, "Lagrange", 1))
    f.interpolate(lambda x: x[0] + 1000.0 * x[1])
    return f, domain.tags


@pytest.mark.parametrize("y", [0.0965e-3, 0.0975e-3, 12.604e-3, 6.35e-3])
def test_points_along_the_wrap_exit_are_all_found(linear, y):
    """Along x past the exit line on the edge lands (cells of 5 by 36 um there): before, 3 of
    these 26 points at y = 0.0965 mm came back NaN on dolfinx 0.5.2."""
    f, _ = linear
    x = np.linspace(5.25e-3, 5.5e-3, 26)
    got = metrics.point_values(f, np.column_stack([x, np.full_like(x, y)]))
    assert np.all(np.isfinite(got))
    assert got == pytest.approx(x + 1000.0 * y, rel=1e-12)


def test_a_grid_over_the_whole_tape_is_all_found_and_outside_is_nan(linear):
    f, tags = linear
    x, y = np.meshgrid(np.linspace(0.0, tags.length, 97), np.linspace(tags.y_min, tags.y_max, 203))
    points = np.column_stack([x.ravel(), y.ravel()])
    got = metrics.point_values(f, points)
    assert np.all(np.isfinite(got))
    assert got == pytest.approx(points[:, 0] + 1000.0 * points[:, 1], rel=1e-12)
    outside = metrics.point_values(f, np.array([[-1e-4, 1e-3], [1e-3, tags.y_max + 1e-4]]))
    assert np.all(np.isnan(outside))
