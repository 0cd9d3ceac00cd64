#!/usr/bin/env python3
"""The most a 2-rank run can gain on this machine: two independent 1-rank jobs at once.

    python two_core_ceiling.py [--rounds 3] [--set table.key=value ...]

Each round runs the default scene (fields off, as benchmark_default.py) three ways, in an order
that rotates from round to round:

- solo: one 1-rank job pinned to CPU 0, the other CPU idle;
- pair: two 1-rank jobs at the same time, pinned to CPUs 0 and 1;
- 2 ranks: the job itself on 2 ranks (mpirun's own binding, one rank per core).

A job split perfectly over 2 ranks, with no serial part and no communication, does half the work
on each core while the other core works too: it takes the pair's time / 2. So 2 x solo / pair is
the speed-up that the two cores allow this workload (the cores' shared caches and memory
bandwidth), and solo / 2-rank is what the job gets. Both for the whole job (mpirun to exit), the
solve, and MUMPS's numeric factorisations (PETSc's -log_view, MatLUFactorNum plus
MatCholFctrNum). An estimate, not a strict bound: half of the job's data per core may fit the
caches better than the whole. Recorded output: runs/recorded/two_core_ceiling.txt.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RUNS = Path(__file__).resolve().parents[1]
FACTOR_EVENTS = ("MatLUFactorNum", "MatCholFctrNum")
SAME_TRACTION = 1e-9  # relative: every run solves the same problem on the same mesh


def _command(ranks: int, cpu: int | None, out: str, overrides: list[str]) -> list[str]:
    launch = ["mpirun", "-n", str(ranks)]
    if cpu is not None:
        launch += ["--bind-to", "none", "taskset", "-c", str(cpu)]
    args = launch + [sys.executable, str(RUNS / "run_full_width.py"), "--out", out,
                     "--set", "output.fields=false"]
    for item in overrides:
        args += ["--set", item]
    return args


def _start(ranks: int, cpu: int | None, out: str, overrides: list[str]):
    env = dict(os.environ)
    env["PETSC_OPTIONS"] = f"{env.get('PETSC_OPTIONS', '')} -log_view :{out}/log_view.txt".strip()
    return subprocess.Popen(_command(ranks, cpu, out, overrides), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env), time.perf_counter()


def _finish(proc, start: float, out: str, what: str) -> dict:
    _, err = proc.communicate()
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"{what} failed (exit {proc.returncode}):\n{err[-2000:]}")
    summary = json.loads((Path(out) / "summary.json").read_text())
    return {"job": wall, "solve": summary["solver"]["solve_time_s"],
            "factor": factor_time((Path(out) / "log_view.txt").read_text()),
            "traction": summary["traction_ratio"]}


def factor_time(log: str) -> float:
    """Seconds in MUMPS's numeric factorisations in a -log_view report (the slowest rank's)."""
    return sum(float(m.group(1)) for name in FACTOR_EVENTS
               for m in re.finditer(rf"^{name}\s+\d+\s+\S+\s+(\S+)", log, re.M))


def run_jobs(specs: list[tuple[int, int | None]], overrides: list[str]) -> list[dict]:
    """Run the (ranks, cpu) jobs at the same time; their timings."""
    with tempfile.TemporaryDirectory() as root:
        outs = [tempfile.mkdtemp(dir=root) for _ in specs]
        started = [_start(r, c, o, overrides) for (r, c), o in zip(specs, outs)]
        return [_finish(p, t, o, f"{r} rank(s) on cpu {c}")
                for (p, t), o, (r, c) in zip(started, outs, specs)]


WAYS = {"solo": [(1, 0)], "pair": [(1, 0), (1, 1)], "2 ranks": [(2, None)]}
FIGURES = ("job", "solve", "factor")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    if args.rounds < 1:
        sys.exit(f"--rounds {args.rounds}: at least 1")
    names = list(WAYS)
    times = {name: {f: [] for f in FIGURES} for name in names}
    tractions = []
    print(f"scene: default{' + ' + ', '.join(args.overrides) if args.overrides else ''}; "
          f"{args.rounds} rounds; seconds as job / solve / factorisations")
    print("| round | order | solo (CPU 0) | pair (mean of CPU 0 and 1) | 2 ranks |")
    print("|---|---|---|---|---|")
    for k in range(args.rounds):
        order = names[k % 3:] + names[:k % 3]
        row = {}
        for name in order:
            results = run_jobs(WAYS[name], args.overrides)
            tractions += [r["traction"] for r in results]
            row[name] = {f: statistics.fmean(r[f] for r in results) for f in FIGURES}
            for f in FIGURES:
                times[name][f].append(row[name][f])
        cells = " | ".join(" / ".join(f"{row[n][f]:.1f}" for f in FIGURES) for n in names)
        print(f"| {k + 1} | {', '.join(order)} | {cells} |", flush=True)
    spread = (max(tractions) - min(tractions)) / abs(statistics.fmean(tractions))
    if spread > SAME_TRACTION:
        sys.exit(f"the runs disagree on the traction ratio by {spread:.1e} (relative): "
                 "not the same problem, no comparison")
    med = {n: {f: statistics.median(times[n][f]) for f in FIGURES} for n in names}
    print("medians: " + "; ".join(f"{n} " + " / ".join(f"{med[n][f]:.1f}" for f in FIGURES)
                                  for n in names))
    print("| figure | ceiling 2 x solo / pair | 2-rank speed-up solo / 2 ranks | share of the ceiling |")
    print("|---|---|---|---|")
    for f in FIGURES:
        ceiling = 2 * med["solo"][f] / med["pair"][f]
        got = med["solo"][f] / med["2 ranks"][f]
        print(f"| {f} | {ceiling:.2f} | {got:.2f} | {got / ceiling:.0%} |")
    print(f"all {len(tractions)} runs: the same traction ratio to {spread:.1e}")


if __name__ == "__main__":
    main()
