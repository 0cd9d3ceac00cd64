#!/usr/bin/env python3
"""Work-precision benchmark: run time against error of the summary figures, over the mesh,
the grading, the element degree, the interior-penalty parameter and the linear solver.

    python work_precision.py [SCENE.toml] [--ranks 2] [--out DIR] [--only NAME ...]
        [--timeout 900] [--report] [--set table.key=value ...] [--reference JSON]

Every setting is one run of runs/run_full_width.py under ``mpirun -n RANKS`` (fields off), so
each has the same start-up cost a user pays and its own peak memory. The reference is the
scene's mesh refined by the factors 1, 1/sqrt(2) and 1/2 (every [numerics] mesh size times the
factor): each figure is Richardson-extrapolated from those three when they are in the
asymptotic range (monotone, observed order in [0.5, 8]), else the finest of them is the
reference and the printed table says so. The per-land contact load error is
max_i |F_i - F_i,ref| / max_i |F_i,ref| over the contact forces of the lands in the wrap,
against the finest level. With ``--reference JSON`` (an earlier sweep's work_precision.json of
the same scene), that sweep's three levels are the reference and none is run here: a sweep about
another mesh of the scene, where that mesh refined has no reference of its own.

Writes DIR/work_precision.json (all raw summaries; rerunning into DIR skips finished
settings), DIR/work_precision.csv, DIR/work_precision.png (error against solve time, log-log)
and prints a Markdown table with, last, the cheapest setting within 1 % on every figure.
Recorded output: runs/recorded/work_precision_growth_1_5/ (txt, csv, png, json: the sweep about
the current default, against the reference levels of work_precision_reference_smooth_tau/);
work_precision_default/ is the sweep about growth 1.3 with the min SUPG tau of before 2026-12-22.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RUNS = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(RUNS.parent))
from solver import refinement  # noqa: E402  (pure Python: no MPI in this driver process)
from solver.scene import TABLES, identity_values, load_scene  # noqa: E402  (likewise)

SIZES = refinement.SIZES
FIGURES = ("traction_ratio", "flying_height_m", "air_overpressure_over_bwp_centre")
REFERENCE = (("default", 1.0), ("ref 0.707", 2 ** -0.5), ("ref 0.5", 0.5))
# The default runs 1 + len(REPEATS) times: the spread of its job times is the sweep's noise, and a
# setting is only called cheaper than the default when it ran quicker than the quickest of them
# by more than that spread.
REPEATS = ("default, again", "default, once more")
GROWTHS = (1.2, 1.3, 1.5)  # the gradings swept, the scene's own left out
BUDGET = 0.01  # the accuracy the defaults must keep on every summary figure
EXTRAPOLATED = "Richardson"  # how a reference figure that was extrapolated is described
# settings that change the model, not its discretisation: measured (a skip's cost, README
# Skips), never picked as the default
MODEL_CHANGES = ("no tape inertia",)


def mesh(factor: float, base: dict) -> list[str]:
    """Every mesh size of ``base`` (refinement.mesh_sizes) times ``factor``."""
    return refinement.scaled_overrides(base, factor)


def settings(base: dict, growth: float) -> list[tuple[str, list[str], list[str]]]:
    """(name, --set overrides, PETSc options) of every setting swept, the scene's own first;
    ``base`` the scene's mesh sizes [m], ``growth`` its grading."""
    n = base
    return [
        ("default", [], []),
        ("mesh x1.2", mesh(1.2, n), []),
        ("mesh x1.414", mesh(2 ** 0.5, n), []),
        ("mesh x2", mesh(2.0, n), []),
        ("h_land_edge x1.5", [f"numerics.h_land_edge={1.5 * n['h_land_edge']!r}"], []),
        ("h_land_edge x2", [f"numerics.h_land_edge={2 * n['h_land_edge']!r}"], []),
        *((f"growth {g:g}", [f"numerics.growth={g:g}"], []) for g in GROWTHS if g != growth),
        ("h_groove x2", [f"numerics.h_groove={2 * n['h_groove']!r}"], []),
        ("h_wrap, h_free x2", [f"numerics.h_wrap={2 * n['h_wrap']!r}",
                               f"numerics.h_free={2 * n['h_free']!r}"], []),
        ("h_wrap_line x2", [f"numerics.h_wrap_line={2 * n['h_wrap_line']!r}"], []),
        *((f"{k} x0.5", [f"numerics.{k}={0.5 * n[k]!r}"], [])
          for k in ("h_land_edge", "h_land", "h_groove", "h_wrap_line", "h_wrap")),
        # the edge-refined family: the land edges halved, with the wrap lines along x halved or
        # quartered (h_land_edge x0.5 alone stalls at 0.83 of the speed: docs/performance.md)
        *((f"h_land_edge x0.5, h_wrap_line x{f:g}", [f"numerics.h_land_edge={0.5 * n['h_land_edge']!r}",
                                                     f"numerics.h_wrap_line={f * n['h_wrap_line']!r}"], [])
          for f in (0.5, 0.25)),
        ("pressure Q1", ["numerics.pressure_degree=1"], []),
        ("no tape inertia", ["tape.density=1e-6 kg/m^3"], []),
        ("deflection Q3, mesh x2", ["numerics.degree=3", *mesh(2.0, n)], []),
        ("penalty 4", ["numerics.penalty=4.0"], []),
        ("penalty 16", ["numerics.penalty=16.0"], []),
        ("LU on the whole matrix (no row dropping)", [], ["-steady_pc_type", "lu", "-steady_pc_factor_mat_solver_type", "mumps"]),
        ("GMRES + ASM/ILU(1)", [], ["-steady_reduced_ksp_type", "gmres",
                                    "-steady_reduced_pc_type", "asm",
                                    "-steady_reduced_sub_pc_type", "ilu",
                                    "-steady_reduced_sub_pc_factor_levels", "1",
                                    "-steady_reduced_ksp_rtol", "1e-10",
                                    "-steady_reduced_ksp_max_it", "2000"]),
        ("GMRES + BoomerAMG", [], ["-steady_reduced_ksp_type", "gmres",
                                   "-steady_reduced_pc_type", "hypre",
                                   "-steady_reduced_ksp_rtol", "1e-10",
                                   "-steady_reduced_ksp_max_it", "2000"]),
    ]


def run_one(scene, ranks, overrides, petsc, timeout) -> dict:
    with tempfile.TemporaryDirectory() as out:
        args = ["mpirun", "-n", str(ranks), sys.executable, str(RUNS / "run_full_width.py"),
                *([scene] if scene else []), "--out", out, "--set", "output.fields=false"]
        for item in overrides:
            args += ["--set", item]
        args += petsc
        start = time.perf_counter()
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=dict(os.environ), start_new_session=True)
        try:
            stdout, stderr = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            _stop(proc)  # mpirun and its ranks: a killed mpirun alone leaves them running
            return {"converged": False, "message": f"timeout after {timeout} s"}
        except BaseException:  # Ctrl-C: in its own session the job does not get the SIGINT
            _stop(proc)
            raise
        wall = time.perf_counter() - start
        proc = subprocess.CompletedProcess(args, proc.returncode, stdout, stderr)
        path = Path(out) / "summary.json"
        if proc.returncode != 0 or not path.exists():
            return {"converged": False, "message": f"exit {proc.returncode}: {_reason(proc)}"}
        s = json.loads(path.read_text())
    s["process_wall_s"] = wall
    return s


def _stop(proc: subprocess.Popen) -> None:
    """Terminate the process group of ``proc`` (its own session), then kill what is left."""
    for sig, wait in ((signal.SIGTERM, 10), (signal.SIGKILL, 30)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.communicate(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def _reason(proc) -> str:
    """The solver's own error line(s), not mpirun's abort banner nor the progress lines."""
    lines = [ln.strip() for ln in (proc.stderr + proc.stdout).splitlines()]
    own = [ln for ln in lines if ln.startswith("error:")] or \
        [ln for ln in lines if "converge" in ln.lower() or "error" in ln.lower()]
    own = [ln for ln in own if not ln.startswith(("Primary job", "mpirun", "prterun"))]
    return " / ".join((own or lines[-3:])[:2])[:400]


def richardson(values, ratio):
    """(order, extrapolated) from coarse -> fine values; outside the asymptotic range (order nan
    or not in [0.5, 8]) the finest value stands for the limit."""
    order, value = refinement.richardson(values, ratio)
    return order, value if 0.5 <= order <= 8 else values[-1]

def reference(results: dict) -> dict:
    """Reference value of every figure, the finest level's land forces and how each was got,
    from the REFERENCE levels in ``results``."""
    named = {name: results.get(name, {"message": "not run"}) for name, _ in REFERENCE}
    failed = [name for name, lv in named.items() if not lv.get("converged")]
    if failed:
        sys.exit(f"work_precision: reference level(s) {', '.join(failed)} did not converge: "
                 f"{named[failed[0]].get('message', '')}")
    levels = list(named.values())
    ref = {"how": {}, "lands": _land_forces(levels[-1]), "uncertainty": {}}
    for key in FIGURES:
        order, value = richardson([lv[key] for lv in levels], 2 ** 0.5)
        ref[key] = value
        ref["how"][key] = (f"{EXTRAPOLATED}, order {order:.2f}" if 0.5 <= order <= 8
                           else f"finest level (order {order:.2f}: not asymptotic)")
    ref["uncertainty"] = uncertainty(levels, ref)
    return ref


GCI_MARGIN = 0.25  # the grid convergence index's safety factor 1.25, less the correction itself


def uncertainty(levels: list[dict], ref: dict) -> dict:
    """The reference's own error, per figure, relative. Where it is extrapolated, a quarter of
    its correction |f_ext - f_finest| (Roache's GCI with safety factor 1.25 bounds the finest
    level's error by 1.25 times the correction). Where the finest level stands for the limit
    (the levels not in the asymptotic range), the largest change of the coarser levels from
    it: with changes that do not shrink, the last change alone understates the finest level's
    error. The land forces (always the finest level's) likewise. A setting counts as within
    BUDGET when its error plus this is (``bound``)."""
    changes = [errors(level, ref) for level in levels[:-1]]
    out = {}
    for key in FIGURES:
        if ref["how"][key].startswith(EXTRAPOLATED):
            out[key] = GCI_MARGIN * abs(ref[key] - levels[-1][key]) / abs(ref[key])
        else:
            out[key] = max(_or_inf(c[key]) for c in changes)
    out["land_contact_force"] = max(_or_inf(c["land_contact_force"]) for c in changes)
    return out


def _or_inf(value: float) -> float:
    return math.inf if math.isnan(value) else value


def bound(errs: dict, ref: dict) -> float:
    """The largest of error + reference uncertainty over the figures (``uncertainty``); inf
    where a figure could not be compared (nan)."""
    total = (errs[k] + ref["uncertainty"].get(k, 0.0) for k in (*FIGURES, "land_contact_force"))
    return max(_or_inf(v) for v in total)


def _land_forces(s: dict) -> list[float]:
    return [land["contact_force_N"] for land in s["lands"]]


def errors(s: dict, ref: dict) -> dict:
    out = {key: abs(s[key] - ref[key]) / abs(ref[key]) for key in FIGURES}
    f, fr = _land_forces(s), ref["lands"]
    scale = max(abs(v) for v in fr)
    out["land_contact_force"] = (max(abs(a - b) for a, b in zip(f, fr)) / scale
                                 if len(f) == len(fr) else float("nan"))
    # a figure that cannot be compared (another land count: nan) is no error of 0
    out["max"] = max(_or_inf(v) for v in out.values())
    return out


def rows(results: dict, names: list[str], ref: dict) -> list[dict]:
    table = []
    for name in names:
        s = results[name]
        row = {"setting": name, "converged": bool(s.get("converged"))}
        if row["converged"]:
            sol, errs = s["solver"], errors(s, ref)
            row.update(dofs_w=s["mesh"]["dofs"]["w"], dofs_p=s["mesh"]["dofs"]["p"],
                       newton=sol["newton_iterations"], linear=sol["linear_iterations"],
                       solve_s=sol["solve_time_s"], job_s=s["process_wall_s"],
                       peak_MB=sol["peak_rss_MB_max_rank"],
                       **{k: s[k] for k in FIGURES},
                       **{f"err_{k}": v for k, v in errs.items()}, bound=bound(errs, ref))
        else:
            row["message"] = s.get("message", "")
        table.append(row)
    return table


SAME_FIGURES = 1e-6  # relative: far below BUDGET, far above Newton's tolerance across ranks
PHYSICAL = tuple(t for t in TABLES if t not in ("numerics", "transient", "output"))  # not the mesh


def borrowed_reference(path: Path, default: dict) -> tuple[dict, str]:
    """(The REFERENCE levels, a line saying what was checked) of an earlier sweep's
    work_precision.json at ``path``. They must be of this sweep's scene (every table but the
    mesh's, against this sweep's ``default`` summary) and, where that sweep ran this sweep's
    default setting too, of the same discretisation: the summary figures must agree to
    SAME_FIGURES, else the code has changed since and its levels must be run again."""
    other = json.loads(Path(path).read_text())
    mine = default.get("scene")
    if not default.get("converged") or mine is None:
        sys.exit(f"work_precision: this sweep's default did not converge: {default.get('message', '')}")
    for name, _ in REFERENCE:
        theirs = other.get(name, {}).get("scene")
        if theirs is None or any(theirs[k] != mine[k] for k in PHYSICAL):
            sys.exit(f"work_precision: --reference {path}: its level '{name}' is missing or of "
                     f"another scene (tables {', '.join(PHYSICAL)} must match)")
    same = [n for n, s in other.items() if s.get("converged")
            and identity_values(s.get("scene", {})) == identity_values(mine)]
    for name in same:
        for key in FIGURES:
            if abs(other[name][key] - default[key]) > SAME_FIGURES * abs(default[key]):
                sys.exit(f"work_precision: --reference {path}: its setting '{name}' is this "
                         f"sweep's default but gave {key} = {other[name][key]!r} against "
                         f"{default[key]!r}: another discretisation (the code changed); run "
                         f"the reference levels again")
    note = (f"# reference levels from {path}" + (f"; its setting '{same[0]}' is this default, "
            f"the same figures to {SAME_FIGURES:g}" if same else "; none of its settings is this default: "
            "the discretisation was not checked"))
    return {name: other[name] for name, _ in REFERENCE}, note


def write_csv(path: Path, table: list[dict]) -> None:
    keys = list(dict.fromkeys(k for row in table for k in row))
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(table)


def plot(path: Path, table: list[dict], title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 5.5))
    for row in (r for r in table if r["converged"]):
        err = max(row["err_max"], 1e-6)
        ax.loglog(row["job_s"], err, "o", color="C3" if row["setting"].startswith("ref") else "C0")
        ax.annotate(row["setting"], (row["job_s"], err), fontsize=7, xytext=(3, 3),
                    textcoords="offset points")
    ax.axhline(BUDGET, color="k", lw=0.8, ls="--", label="1 % budget")
    ax.set_xlabel("job wall time (mpirun to summary) [s]")
    ax.set_ylabel("largest relative error of the summary figures")
    ax.set_title(title, fontsize=9)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def print_table(table: list[dict], ref: dict) -> None:
    print("| setting | dofs w + p | Newton | linear | solve s | job s | peak MB/rank | traction "
          "| err traction | err flying h | err overpressure | err land loads | max err "
          "| max (err + ref uncertainty) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in table:
        if not r["converged"]:
            print(f"| {r['setting']} | failed: {r['message'][:160]} |{'|' * 12}")
            continue
        print(f"| {r['setting']} | {r['dofs_w']} + {r['dofs_p']} | {r['newton']} | {r['linear']} "
              f"| {r['solve_s']:.1f} | {r['job_s']:.1f} | {r['peak_MB']:.0f} | {r['traction_ratio']:.5f} "
              f"| {r['err_traction_ratio']:.2%} | {r['err_flying_height_m']:.2%} "
              f"| {r['err_air_overpressure_over_bwp_centre']:.2%} | {r['err_land_contact_force']:.2%} "
              f"| {r['err_max']:.2%} | {r['bound']:.2%} |")
    unc = ref["uncertainty"]
    print("\nReference: " + "; ".join(f"{k} = {ref[k]:.6g} ({ref['how'][k]}, uncertainty "
                                      f"{unc[k]:.2%})" for k in FIGURES)
          + f"; land contact forces: finest level (uncertainty {unc['land_contact_force']:.2%}).")
    ok = [r for r in table if r["converged"] and r["bound"] <= BUDGET
          and not r["setting"].startswith("ref") and r["setting"] not in (*REPEATS, *MODEL_CHANGES)]
    if ok:
        best = min(ok, key=lambda r: r["job_s"])
        print(f"Cheapest setting within {BUDGET:.0%} on every figure, the reference's uncertainty "
              f"added (model changes, {', '.join(MODEL_CHANGES)}, left out): {best['setting']} (job {best['job_s']:.1f} s, max error {best['err_max']:.2%}, "
              f"with the uncertainty {best['bound']:.2%}).")
        print(noise_note(best, table))
    else:
        print(f"No setting is within {BUDGET:.0%} on every figure.")


def noise_note(best: dict, table: list[dict]) -> str:
    """Whether ``best`` ran quicker than every run of the default (the default and REPEATS) by
    more than their spread."""
    runs = [r["job_s"] for r in table if r["converged"] and r["setting"] in ("default", *REPEATS)]
    if len(runs) < 2:
        return "The default ran once: the sweep's noise is not known."
    spread = f"{min(runs):.1f}-{max(runs):.1f} s over its {len(runs)} runs"
    if best["setting"] == "default" or best["job_s"] >= 2 * min(runs) - max(runs):
        return (f"Within the noise of the default's own job times ({spread}): no setting within "
                f"the budget is shown to be cheaper; only alternating runs side by side can tell.")
    return f"Quicker than every run of the default by more than their spread ({spread})."


def check_same_request(store: Path, name: str, stored: dict, request: dict) -> None:
    """Refuse to reuse the stored run of setting ``name`` unless it was run for the same scene
    file, rank count, overrides and PETSc options (a sweep rerun into its DIR goes on; one with
    another scene or --set must not mix its settings with the other sweep's)."""
    if stored.get("request") != request:
        sys.exit(f"work_precision: {store} holds setting '{name}' of another request "
                 f"({stored.get('request', 'not recorded: an older sweep')}, this one {request}): "
                 f"use another --out, or --report to print that sweep")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", nargs="?", help="scene TOML (default: the built-in default scene)")
    parser.add_argument("--ranks", type=int, default=2)
    parser.add_argument("--out", default="results/work_precision")
    parser.add_argument("--only", nargs="*", default=None, help="run only these settings")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds per run")
    parser.add_argument("--report", action="store_true", help="only print the table from DIR")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--reference", help="an earlier sweep's work_precision.json of the same "
                        "scene whose reference levels this sweep uses instead of its own (a "
                        "sweep about another mesh of it)")
    args = parser.parse_args()
    numerics = load_scene(args.scene, args.overrides).numerics
    base = refinement.mesh_sizes(numerics)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    store = out / "work_precision.json"
    results = json.loads(store.read_text()) if store.exists() else {}
    sweep = settings(base, numerics.growth)
    own_levels = [] if args.reference else [(n, mesh(f, base), []) for n, f in REFERENCE[1:]]
    plan = sweep[:1] + [(n, [], []) for n in REPEATS] + own_levels + sweep[1:]
    for name, overrides, petsc in plan:
        wanted = (args.only is None or name in args.only or name in dict(REFERENCE)
                  or name in REPEATS)
        if not wanted or args.report:
            continue
        request = {"scene": args.scene, "ranks": args.ranks,
                   "overrides": args.overrides + overrides, "petsc": petsc}
        if name in results:
            check_same_request(store, name, results[name], request)
            continue
        print(f"[work_precision] {name} ...", file=sys.stderr, flush=True)
        results[name] = {**run_one(args.scene, args.ranks, request["overrides"], petsc, args.timeout),
                         "request": request}
        store.write_text(json.dumps(results, indent=1))
    names = [n for n, _, _ in plan if n in results]
    note = ""
    if args.reference:
        levels, note = borrowed_reference(args.reference, results.get("default", {}))
        ref = reference(levels)
    else:
        ref = reference(results)
    table = rows(results, names, ref)
    write_csv(out / "work_precision.csv", table)
    plot(out / "work_precision.png", table, f"{args.scene or 'default scene'}, {args.ranks} ranks")
    print(f"# work_precision.py {args.scene or '(default scene)'} --ranks {args.ranks} "
          f"{' '.join('--set ' + o for o in args.overrides)}"
          f"{' --reference ' + args.reference if args.reference else ''}")
    if note:
        print(note)
    print_table(table, ref)


if __name__ == "__main__":
    main()
