"""The coarse mesh most tests solve on: the default mesh sizes coarsened (30 um land edges, 1 mm
cells inside and outside the wrap), as scene overrides and as run_full_width.py's --set args."""
COARSE = ["numerics.h_land_edge=30 um", "numerics.h_land=75 um", "numerics.h_groove=200 um",
          "numerics.h_wrap_line=150 um", "numerics.h_wrap=1 mm", "numerics.h_free=1 mm"]


def set_args(overrides: list[str]) -> list[str]:
    """``overrides`` as command-line ``--set`` pairs."""
    return [arg for item in overrides for arg in ("--set", item)]


COARSE_ARGS = set_args(COARSE)
