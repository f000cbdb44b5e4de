"""Sweep throughput: trials per hour on the local pool with 1 and 2 workers, and on a local Ray instance.

Runs the tiny sweep (configs/sweeps/tiny.yaml: short oracle trials at a small camera size) with more seeds, each
configuration into a fresh folder, and prints a markdown table with the machine and its load (other jobs on the
machine slow every row; the load average is printed before and after so the figures can be judged).

    python benchmarks/sweep_scaling.py [--seeds 6] [--sim-seconds 2] [--workers 1 2] [--no-ray]

One local worker runs the trials in this process; more workers start a fresh process per trial (about 1-2 s of
imports here), so short trials understate the pool's scaling: use --sim-seconds 20 or more for figures that
reflect real sweeps (BARN trials run 10-100 simulated seconds).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import platform
import tempfile
import time
from pathlib import Path

from simnav.config import format_override
from simnav.experiments.specs import load_sweep
from simnav.experiments.sweep import run_sweep
from simnav.resources import configs_dir


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def measure(spec, workers: int, executor: str) -> tuple[int, float]:
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        result = run_sweep(spec, Path(out), workers=workers, progress=False, executor=executor)
        wall = time.perf_counter() - t0
    failed = sum(1 for r in result.rows if r.outcome in ("failed", "error"))
    if failed:
        raise SystemExit(f"{failed} trials failed in the {executor} x{workers} run")
    return result.ran, wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=6, help="seeds per configuration (2 configurations)")
    parser.add_argument("--sim-seconds", type=float, default=2.0, help="simulated seconds per trial (its timeout)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="local pool sizes to measure")
    parser.add_argument("--ray-cpus", type=int, default=2, help="CPUs of the local Ray instance")
    parser.add_argument("--no-ray", action="store_true", help="skip the Ray row")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)

    tiny = load_sweep(configs_dir() / "sweeps" / "tiny.yaml")
    spec = dataclasses.replace(tiny, seeds=tuple(range(args.seeds)),
                               set=(*tiny.set, format_override("trial.timeout_s", args.sim_seconds)))
    runs = [("local", w) for w in args.workers] + ([] if args.no_ray else [("ray", args.ray_cpus)])
    load_before = os.getloadavg()
    rows = []
    for executor, workers in runs:
        ran, wall = measure(spec, workers, executor)
        rows.append((executor, workers, ran, wall, ran / wall * 3600))
    load_after = os.getloadavg()

    base = next((r[4] for r in rows if r[0] == "local" and r[1] == 1), None)
    print(f"Machine: {cpu_name()}, {os.cpu_count()} cores; load average (1/5/15 min) before "
          f"{'/'.join(f'{x:.1f}' for x in load_before)}, after {'/'.join(f'{x:.1f}' for x in load_after)}.")
    print(f"Sweep: configs/sweeps/tiny.yaml with {args.seeds} seeds ({len(spec.variants()) * args.seeds} trials of "
          f"{args.sim_seconds:g} s simulated time, oracle perception, 160x96 camera); wall time includes process "
          "start-up.\n")
    print("| executor | workers | trials | wall s | trials / hour | speed-up vs 1 local |")
    print("|---|---|---|---|---|---|")
    for executor, workers, ran, wall, per_hour in rows:
        speedup = f"{per_hour / base:.2f}x" if base else "-"
        print(f"| {executor} | {workers} | {ran} | {wall:.1f} | {per_hour:.0f} | {speedup} |")


if __name__ == "__main__":
    main()
