#!/usr/bin/env python3
"""Figures from a saved groovefoil output: cross-sections and pressure maps, no re-solve.

    python postprocess.py DIR [--out FIGDIR] [--fields h,p,pc] [--x X] [--y Y] [--formats png,pdf]

DIR is what run_full_width.py writes (fields.xdmf + fields.h5, summary.json). Writes into
FIGDIR (default DIR):
  lateral.{png,pdf}       the fields across the width y at x = X (default: the wrap centre),
  longitudinal.{png,pdf}  the fields along x at y = Y (default: the flying-height point's y,
                          the centre of the land nearest the tape centre),
  map_<field>.{png,pdf}   colour maps over (x, y).
Fields: w, h [um], p = (p - pa)/BWP, pc = pc/BWP. A dry run (no air) has no p: it is skipped
with a message. X and Y are SI numbers [m] or lengths with a unit ("3.5 mm").
Serial, plain Python: needs numpy, h5py and matplotlib, not dolfinx or MPI.
Exit status: 0 written, 2 bad input (missing directory, file or field, cut outside the tape).
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from solver.fields_h5 import Fields, FieldsError, field_names, read_fields
from solver.outdir import make_writable
from solver.units import to_si


@dataclass(frozen=True)
class Plot:
    """One plotted quantity: the stored field, the factor to the plotted unit, the label,
    and whether its map takes a diverging colour scale centred on 0."""
    field: str
    scale: float
    label: str
    signed: bool = False


PLOTS = {
    "w": Plot("w", 1e6, "w [µm]"),
    "h": Plot("h", 1e6, "h [µm]"),
    "p": Plot("p_over_bwp", 1.0, "(p - pa)/BWP", signed=True),
    "pc": Plot("pc_over_bwp", 1.0, "pc/BWP"),
}
DEFAULT_FIELDS = "h,p,pc"


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The command line; --fields and --formats become lists (argparse exits 2 on errors)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 2)[2],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("directory", type=Path, metavar="DIR", help="output directory of run_full_width.py")
    parser.add_argument("--out", type=Path, default=None, metavar="FIGDIR",
                        help="figure directory (default: DIR)")
    parser.add_argument("--fields", default=DEFAULT_FIELDS,
                        help=f"comma-separated, from {', '.join(PLOTS)} (default: {DEFAULT_FIELDS})")
    parser.add_argument("--x", default=None, metavar="X", help="x of the lateral cut (default: wrap centre)")
    parser.add_argument("--y", default=None, metavar="Y",
                        help="y of the longitudinal cut (default: flying_height_point_m's y)")
    parser.add_argument("--formats", default="png,pdf", help="comma-separated (default: png,pdf)")
    args = parser.parse_args(argv)
    args.fields = [f.strip() for f in args.fields.split(",") if f.strip()]
    unknown = [f for f in args.fields if f not in PLOTS]
    if unknown or not args.fields:
        parser.error(f"--fields: unknown {', '.join(unknown) or '(none given)'}; "
                     f"choose from {', '.join(PLOTS)}")
    args.formats = [f.strip().lower() for f in args.formats.split(",") if f.strip()]
    supported = _figure_formats()
    bad = [f for f in args.formats if f not in supported]
    if bad or not args.formats:
        parser.error(f"--formats: unsupported {', '.join(bad) or '(none given)'}; "
                     f"choose from {', '.join(sorted(supported))}")
    return args


def _figure_formats() -> set[str]:
    """File formats matplotlib's Agg backend can write (png, pdf, svg, ...)."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return set(Figure().canvas.get_supported_filetypes())


def length(option: str, value: str) -> float:
    """A cut position [m] from an SI number or a string with a length unit."""
    try:
        return float(value)
    except ValueError:
        return to_si(option, value, "length")


def load_summary(directory: Path) -> dict:
    """summary.json of an output directory (FieldsError if absent or unreadable)."""
    path = directory / "summary.json"
    if not directory.is_dir():
        raise FieldsError(f"{directory}: no such output directory")
    if not path.is_file():
        raise FieldsError(f"{path}: not found (is {directory} an output of run_full_width.py?)")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise FieldsError(f"{path}: not valid JSON ({err})") from err


def available_plots(wanted: list[str], directory: Path, summary: dict, say) -> list[str]:
    """The requested plots the output holds. p of a dry run is skipped with a message; any
    other missing field is an error (FieldsError)."""
    stored = field_names(directory)
    dry = summary.get("mesh", {}).get("dofs", {}).get("p", 0) == 0
    keep = []
    for name in wanted:
        if PLOTS[name].field in stored:
            keep.append(name)
        elif name == "p" and dry:
            say("skipping p: the run has no air film (tape and roller at rest), so no pressure field")
        else:
            raise FieldsError(f"{directory / 'fields.xdmf'}: no field {PLOTS[name].field!r} "
                              f"for --fields {name} (it has: {', '.join(stored)})")
    return keep


@dataclass(frozen=True)
class Cuts:
    """Where the two cross-sections run [m], and the tape's outline for the plots."""
    x_lateral: float
    y_longitudinal: float
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    wrap: tuple[float, float]
    lands: list[tuple[float, float]]


def cut_positions(fields: Fields, summary: dict, x: str | None, y: str | None) -> Cuts:
    """The cut positions: given, or the wrap centre and the flying-height point's y."""
    lo, hi = fields.points.min(axis=0), fields.points.max(axis=0)
    roller = summary["scene"]["roller"]
    wrap = (float(roller["wrap_start"]), float(roller["wrap_end"]))
    x_c = length("--x", x) if x is not None else 0.5 * (wrap[0] + wrap[1])
    y_c = length("--y", y) if y is not None else float(summary["flying_height_point_m"][1])
    for option, value, a, b in (("--x", x_c, lo[0], hi[0]), ("--y", y_c, lo[1], hi[1])):
        if not a <= value <= b:
            raise FieldsError(f"{option} = {value:g} m is outside the tape [{a:g}, {b:g}] m")
    lands = [(land["y_min_m"], land["y_max_m"]) for land in summary.get("lands", [])]
    return Cuts(x_c, y_c, (lo[0], hi[0]), (lo[1], hi[1]), wrap, lands)


def cut_samples(fields: Fields, axis: int, at: float, names: list[str]) -> tuple[np.ndarray, dict]:
    """Positions along the cut [m] and the fields there: every node coordinate on the cut's
    axis (where the piecewise-bilinear fields kink) plus 1001 evenly spaced points."""
    c = fields.points[:, axis]
    s = np.unique(np.concatenate([np.round(c, 12), np.linspace(c.min(), c.max(), 1001)]))
    s = np.clip(s, c.min(), c.max())  # the rounding may step off the tape at its ends
    pts = np.empty((s.size, 2))
    pts[:, axis], pts[:, 1 - axis] = s, at
    return s, fields.sample(names, pts)


def plot_cut(fields: Fields, cuts: Cuts, names: list[str], lateral: bool):
    """A figure with one panel per plot along the lateral (across y at x_lateral) or the
    longitudinal (along x at y_longitudinal) cut; positions in mm."""
    import matplotlib.pyplot as plt

    axis, at = (1, cuts.x_lateral) if lateral else (0, cuts.y_longitudinal)
    s, values = cut_samples(fields, axis, at, [PLOTS[n].field for n in names])
    fig, axes = plt.subplots(len(names), 1, sharex=True, squeeze=False,
                             figsize=(8.0, 1.0 + 2.0 * len(names)), constrained_layout=True)
    for ax, name in zip(axes[:, 0], names):
        plot = PLOTS[name]
        ax.plot(s * 1e3, values[plot.field] * plot.scale, lw=1.0)
        ax.set_ylabel(plot.label)
        ax.grid(True, lw=0.3)
        if lateral:
            for y0, y1 in cuts.lands:
                ax.axvspan(y0 * 1e3, y1 * 1e3, color="0.85", lw=0)
        else:
            for xw in cuts.wrap:
                ax.axvline(xw * 1e3, color="0.5", ls="--", lw=0.8)
    if lateral:
        axes[-1, 0].set_xlabel("y [mm] (shaded: lands)")
        fig.suptitle(f"Lateral cross-section at x = {cuts.x_lateral * 1e3:.4g} mm")
    else:
        axes[-1, 0].set_xlabel("x [mm] (dashed: wrap lines)")
        fig.suptitle(f"Longitudinal cross-section at y = {cuts.y_longitudinal * 1e3:.4g} mm")
    return fig


def plot_map(fields: Fields, cuts: Cuts, name: str):
    """Colour map of one plot over (x, y) in mm (quads split into triangles, Gouraud shading),
    with the two cuts (dotted) and the wrap lines (dashed) drawn."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.tri import Triangulation

    plot = PLOTS[name]
    tri = Triangulation(fields.points[:, 0] * 1e3, fields.points[:, 1] * 1e3, fields.triangles())
    values = fields.values[plot.field] * plot.scale
    width, height = np.ptp(fields.points, axis=0)
    fig, ax = plt.subplots(figsize=(6.0, 1.2 + 4.0 * min(2.0, height / width)), constrained_layout=True)
    if plot.signed:
        bound = max(float(np.nanmax(np.abs(values))), 1e-30)
        art = ax.tripcolor(tri, values, shading="gouraud", cmap="RdBu_r",
                           norm=TwoSlopeNorm(0.0, -bound, bound))
    else:
        art = ax.tripcolor(tri, values, shading="gouraud", cmap="viridis")
    fig.colorbar(art, ax=ax, label=plot.label, shrink=0.8)
    ax.axvline(cuts.x_lateral * 1e3, color="k", ls=":", lw=0.8)
    ax.axhline(cuts.y_longitudinal * 1e3, color="k", ls=":", lw=0.8)
    for xw in cuts.wrap:
        ax.axvline(xw * 1e3, color="0.7", ls="--", lw=0.6)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm] (running direction)")
    ax.set_ylabel("y [mm] (across the width)")
    ax.set_title(f"{plot.label}: min {np.nanmin(values):.4g}, max {np.nanmax(values):.4g}")
    return fig


def save(fig, out_dir: Path, stem: str, formats: list[str], say) -> list[Path]:
    """Write ``fig`` as out_dir/stem.<format> for every format and close it."""
    import matplotlib.pyplot as plt

    paths = []
    for fmt in formats:
        path = out_dir / f"{stem}.{fmt}"
        fig.savefig(path, dpi=150)
        say(f"wrote {path}")
        paths.append(path)
    plt.close(fig)
    return paths


def make_figures(args: argparse.Namespace, say=print) -> list[Path]:
    """Read the output, draw the cuts and maps of the available plots, return the files."""
    summary = load_summary(args.directory)
    names = available_plots(args.fields, args.directory, summary, say)
    if not names:
        raise FieldsError("nothing to plot: none of the requested fields is in the output")
    fields = read_fields(args.directory, [PLOTS[n].field for n in names])
    cuts = cut_positions(fields, summary, args.x, args.y)
    out_dir = args.out or args.directory
    make_writable(out_dir, what="--out" if args.out else "DIR")
    written = save(plot_cut(fields, cuts, names, lateral=True), out_dir, "lateral", args.formats, say)
    written += save(plot_cut(fields, cuts, names, lateral=False), out_dir, "longitudinal",
                    args.formats, say)
    for name in names:
        written += save(plot_map(fields, cuts, name), out_dir, f"map_{name}", args.formats, say)
    return written


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the exit status (0 written, 2 bad input)."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        make_figures(args)
    except (FieldsError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
