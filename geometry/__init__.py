"""Geometry and structured quad meshes of a tape over a grooved roller (gmsh, no dolfinx)."""

from . import tags
from .builders import (GeometryTags, build_full_width, build_single_land, mesh_counts,
                       strip_layout, strip_nodes, x_pieces)
from .grading import graded_nodes, graded_sizes, layer_heights
from .params import FullWidthGeometry, SingleLandGeometry
from .pattern import land_intervals, strips
from .tags import (EDGE_HIGH, EDGE_LOW, GROOVE, LAND_BASE, SUPPORT_IN, SUPPORT_OUT,
                   SYMMETRY_HIGH, SYMMETRY_LOW, is_land_tag, land_tag)

__all__ = [
    "GeometryTags", "build_full_width", "build_single_land", "mesh_counts", "strip_layout",
    "strip_nodes", "x_pieces", "graded_nodes", "graded_sizes", "layer_heights",
    "FullWidthGeometry", "SingleLandGeometry", "land_intervals", "strips", "tags",
    "EDGE_HIGH", "EDGE_LOW", "GROOVE", "LAND_BASE", "SUPPORT_IN", "SUPPORT_OUT",
    "SYMMETRY_HIGH", "SYMMETRY_LOW", "is_land_tag", "land_tag",
]
