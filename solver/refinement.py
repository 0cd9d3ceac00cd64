"""Mesh-refinement arithmetic shared by runs/refinement_study.py and the work-precision and
scaling benchmarks (pure Python: importable where MPI must not start)."""
from __future__ import annotations

import math

SIZES = ("h_land_edge", "h_land", "h_groove", "h_wrap_line", "h_wrap", "h_free")  # [numerics], m
OPTIONAL_SIZES = ("h_groove_edge", "h_wrap_exit")  # [numerics], m; None: derived from SIZES


def mesh_sizes(numerics) -> dict[str, float]:
    """Every mesh size [m] of ``numerics`` (a Numerics): SIZES, and the optional ones
    (h_groove_edge, h_wrap_exit) where they are set."""
    keys = SIZES + tuple(k for k in OPTIONAL_SIZES if getattr(numerics, k) is not None)
    return {k: getattr(numerics, k) for k in keys}


def scaled_overrides(sizes: dict[str, float], factor: float) -> list[str]:
    """``--set`` overrides putting every size of ``sizes`` (as from mesh_sizes) times ``factor``."""
    return [f"numerics.{k}={v * factor!r}" for k, v in sizes.items()]


def scaled_sizes(numerics, factor: float) -> list[str]:
    """``--set`` overrides putting every mesh size of ``numerics`` (a Numerics) times ``factor``."""
    return scaled_overrides(mesh_sizes(numerics), factor)


def richardson(values, ratio: float) -> tuple[float, float]:
    """(order, extrapolated value) from three values on meshes refined by ``ratio``, coarse to
    fine; order nan when the three are not monotone (no asymptotic range to extrapolate from)."""
    f1, f2, f3 = values
    if (f2 - f3) == 0 or (f1 - f2) / (f2 - f3) <= 0:
        return float("nan"), f3
    order = math.log((f1 - f2) / (f2 - f3)) / math.log(ratio)
    return order, f3 + (f3 - f2) / (ratio**order - 1)
