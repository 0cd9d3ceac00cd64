#!/usr/bin/env python3
"""Speed of the main job: the default scene on 1 and 2 ranks, same settings.

    python benchmark_default.py [--set table.key=value ...]

Runs run_full_width.py under mpirun with 1 and 2 ranks and prints DOFs, Newton and linear
iterations (those on the coarse mesh of the sequencing in brackets), continuation steps, wall time (the whole job, and the solve alone), peak memory and
the 2-rank speed-up, with the summary figures so that runs can be compared. Recorded output:
runs/recorded/benchmark_default.txt.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RUNS = Path(__file__).resolve().parents[1]


def job(ranks: int, overrides: list[str], *flags: str) -> tuple[dict | None, float,
                                                                 subprocess.CompletedProcess]:
    """run_full_width.py under ``mpirun -n ranks``, fields off, with ``--set`` ``overrides`` and
    ``flags``: (its summary, None where it failed; the process's wall time [s]; the process)."""
    with tempfile.TemporaryDirectory() as out:
        args = ["mpirun", "-n", str(ranks), sys.executable, str(RUNS / "run_full_width.py"),
                "--out", out, *flags, "--set", "output.fields=false"]
        for item in overrides:
            args += ["--set", item]
        start = time.perf_counter()
        proc = subprocess.run(args, capture_output=True, text=True, env=dict(os.environ))
        wall = time.perf_counter() - start
        if proc.returncode != 0:
            return None, wall, proc
        return json.loads((Path(out) / "summary.json").read_text()), wall, proc


def run(ranks: int, overrides: list[str]) -> dict:
    summary, wall, proc = job(ranks, overrides)
    if summary is None:
        sys.exit(f"run on {ranks} rank(s) failed:\n{proc.stderr[-2000:]}")
    summary["process_wall_s"] = wall
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    results = {ranks: run(ranks, args.overrides) for ranks in (1, 2)}
    print(f"scene: default{' + ' + ', '.join(args.overrides) if args.overrides else ''}")
    print("| ranks | dofs w + p | Newton its (on the coarse mesh; reusing a factorisation) | linear its | continuation steps | job wall s "
          "| solve s | peak RSS MB (max rank / all) | traction ratio | flying height nm |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for ranks, s in results.items():
        sol = s["solver"]
        print(f"| {ranks} | {s['mesh']['dofs']['w']} + {s['mesh']['dofs']['p']} | {sol['newton_iterations']} "
              f"({sol.get('coarse_mesh_newton_iterations', 0)}; {sol.get('reused_jacobians', 0)}) "
              f"| {sol['linear_iterations']} | {sol['continuation_steps']} | {s['process_wall_s']:.1f} "
              f"| {sol['solve_time_s']:.1f} | {sol['peak_rss_MB_max_rank']:.0f} / {sol['peak_rss_MB_all_ranks']:.0f} "
              f"| {s['traction_ratio']:.5f} | {1e9 * s['flying_height_m']:.2f} |")
    one, two = results[1], results[2]
    print(f"speed-up 2 vs 1 rank: job {one['process_wall_s'] / two['process_wall_s']:.2f}, "
          f"solve {one['solver']['solve_time_s'] / two['solver']['solve_time_s']:.2f}")


if __name__ == "__main__":
    main()
