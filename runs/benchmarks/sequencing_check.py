#!/usr/bin/env python3
"""Mesh sequencing against the direct path over speed, tension and mesh size.

    python sequencing_check.py [--speeds 0.5 1 2] [--tensions 0.1 0.7 1] [--factors 1 2]
        [--ranks 2] [--set table.key=value ...]

For each (tape speed [m/s], tension [N], mesh factor: every [numerics] size of the default scene
times it) it runs runs/run_full_width.py under ``mpirun -n RANKS`` twice, with
``numerics.coarse_mesh = "auto"`` and ``"off"`` (the direct speed path on the scene's mesh), and
prints whether "auto" sequenced and with which coarse wrap exit, the Newton iterations, the job's
wall time of each, and the two runs' relative difference in traction ratio and flying height
(they solve the same discrete problem, so it is the solver tolerance's). A failed run is a row
saying so. Exit 1 if any run failed or the two differ by more than 1e-6.
Recorded output: runs/recorded/sequencing_coarse_exit.txt.
"""
from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

RUNS = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(RUNS.parent))
sys.path.insert(0, str(RUNS / "benchmarks"))
import benchmark_default  # noqa: E402  (its launcher)
from solver import refinement, sequencing  # noqa: E402  (the rule itself; each run is its own mpirun)
from solver.mesh import wrap_exit_size  # noqa: E402
from solver.scene import SceneError, load_scene  # noqa: E402

AGREE = 1e-6  # relative, both figures: the two paths reach the same discrete state


def job(ranks: int, overrides: list[str]) -> tuple[dict | None, float, str]:
    """(summary or None, wall s, the run's last error line where it failed)."""
    summary, wall, proc = benchmark_default.job(ranks, overrides, "--quiet")
    if summary is not None:
        return summary, wall, ""
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("error")] or [""]
    return None, wall, f"exit {proc.returncode}: {lines[-1][:200]}"


def case_overrides(speed: float, tension: float, factor: float, extra: list[str]) -> list[str]:
    base = load_scene(None, extra)
    return (extra + [f"operation.tape_speed={speed!r}", f"operation.tension={tension!r}"]
            + refinement.scaled_sizes(base.numerics, factor))


def coarse_exit(scene) -> str:
    """How "auto" treats ``scene``: 'direct' or the coarse level's wrap exit [um]."""
    if not sequencing.applies(scene):
        return "direct"
    return f"{1e6 * wrap_exit_size(sequencing.coarse_scene(scene)):.1f} um"


def cases(args) -> list[tuple]:
    """(speed, tension, factor, overrides, scene) of every case, each scene validated (SceneError)."""
    out = []
    for factor, tension, speed in itertools.product(args.factors, args.tensions, args.speeds):
        overrides = case_overrides(speed, tension, factor, args.overrides)
        out.append((speed, tension, factor, overrides, load_scene(None, overrides)))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    parser.add_argument("--tensions", type=float, nargs="+", default=[0.1, 0.7, 1.0])
    parser.add_argument("--factors", type=float, nargs="+", default=[1.0, 2.0])
    parser.add_argument("--ranks", type=int, default=2)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    try:  # every case's scene, before any run
        todo = cases(args)
    except SceneError as err:
        parser.error(str(err))
    print(f"# sequencing_check.py --ranks {args.ranks}; coarse_mesh auto against off")
    print("| V m/s | T N | mesh factor | exit length um | auto: coarse exit | Newton its auto / off "
          "| job s auto / off | traction auto | flying height nm auto | rel. diff traction, flying h |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    bad = 0
    for speed, tension, factor, ov, scene in todo:
        (a, ta, why_a), (o, to, why_o) = (job(args.ranks, ov + [f"numerics.coarse_mesh={m}"])
                                          for m in ("auto", "off"))
        head = (f"| {speed:g} | {tension:g} | {factor:g} | {1e6 * sequencing.exit_length(scene):.0f} "
                f"| {coarse_exit(scene)} ")
        if a is None or o is None:
            bad += 1
            print(head + f"| failed: auto {why_a or 'ok'}; off {why_o or 'ok'} | {ta:.1f} / {to:.1f} | | | |")
            continue
        diff = [abs(a[k] / o[k] - 1) for k in ("traction_ratio", "flying_height_m")]
        bad += max(diff) > AGREE
        print(head + f"| {a['solver']['newton_iterations']} / {o['solver']['newton_iterations']} "
              f"| {ta:.1f} / {to:.1f} | {a['traction_ratio']:.5f} | {1e9 * a['flying_height_m']:.1f} "
              f"| {diff[0]:.1e}, {diff[1]:.1e} |", flush=True)
    print(f"{bad} case(s) failed or disagree" if bad else "every case converged both ways, to the same figures")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
