"""Closed-loop speed: real-time factor and per-component wall ms per control tick for each perception backend.

Runs `simnav trial` (the default stereo_dwa agent, 10 Hz control, 240 Hz physics, the default device latency)
on one world for a fixed simulated time per backend, then reads each trial's steps.csv. A real-time factor of
1.0 means one simulated second costs one wall second on this machine. Per-stage figures are medians over the
ticks that ran the stage (a tick the agent was still busy for is skipped: nothing rendered or perceived).
With `--side-by-side N`, N copies of each trial run at once in separate processes (as `simnav sweep --workers
N` runs them), each with cores / N perception threads; the row gives the slowest copy's real-time factor.
Each backend runs with both eyes rendered in the trial's process and with `camera.parallel_eyes` (the right eye
in a second process that holds a copy of the world; the same images); `--parallel-eyes off|on` runs one of them.

    python benchmarks/closed_loop.py                   # 20 s of simulated time per backend on barn:1
    python benchmarks/closed_loop.py --quick           # 5 s
    python benchmarks/closed_loop.py --side-by-side 2  # two trials at once
    python benchmarks/closed_loop.py --world office --backends oracle sgbm
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import load, machine, markdown_table  # noqa: E402

from simnav.config import format_override, load_config  # noqa: E402
from simnav.errors import SimnavError  # noqa: E402
from simnav.trials.records import read_steps  # noqa: E402
from simnav.trials.runner import run_trial  # noqa: E402

COMPONENTS = ("render_ms", "perception_ms", "mapping_ms", "planner_ms", "physics_ms")
#: Stages that run only on perceived ticks: their medians are over those.
PERCEPTION_COLUMNS = ("perception_ms", "mapping_ms")


def run_one(world: str, overrides: list[str], out: str) -> tuple[float, list[dict[str, str]], float, str, int]:
    """One trial; returns (real-time factor, steps.csv rows, GMAC per tick, outcome, control ticks of its time)."""
    result = run_trial(world, load_config(overrides=overrides), Path(out))
    m = result.metrics
    ticks = round(m.sim_time_s * load_config(overrides=overrides).trial.control_rate_hz)
    return m.real_time_factor, read_steps(Path(out) / "steps.csv"), m.macs_per_tick / 1e9, m.outcome, ticks


def measure(pool: mp.pool.Pool, world: str, backend: str, parallel_eyes: bool, sim_s: float, threads: int,
            copies: int, extra: list[str], tmp: Path) -> tuple[str, ...]:
    """One table row after the label: `copies` trials at once; the slowest copy's RTF and per-stage medians."""
    overrides = [format_override("perception.backend", backend), format_override("trial.timeout_s", sim_s),
                 "trial.progress=false", "trial.stuck_time_s=1000", format_override("perception.threads", threads),
                 format_override("camera.parallel_eyes", parallel_eyes), *extra]
    try:
        results = pool.starmap(run_one, [(world, overrides, str(tmp / f"{backend}-{parallel_eyes}-{i}"))
                                         for i in range(copies)])
    except SimnavError as exc:
        return (f"skipped: {exc}", *[""] * 9)
    rtf, steps, gmacs, outcome, ticks = min(results, key=lambda r: r[0])
    perceived = [r for r in steps if int(r["level"]) > 0]
    medians = []
    for column in COMPONENTS:
        ticks_of_stage = perceived if column in PERCEPTION_COLUMNS else steps
        medians.append(statistics.median(float(r[column]) for r in ticks_of_stage) if ticks_of_stage else math.nan)
    delay = statistics.median(float(r["latency_s"]) for r in steps) * 1e3
    return (f"{rtf:.2f}", f"{len(steps)} of {ticks}", *(f"{v:.1f}" for v in medians), f"{delay:.0f}",
            f"{gmacs:.2f}", outcome)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="barn:1")
    parser.add_argument("--backends", nargs="+", default=["oracle", "sgbm", "stereovoxelnet"])
    parser.add_argument("--sim-seconds", type=float, default=20.0)
    parser.add_argument("--side-by-side", type=int, default=1, help="copies of each trial run at once")
    parser.add_argument("--set", action="append", default=[], dest="overrides", help="config override; repeatable")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--parallel-eyes", choices=("off", "on", "both"), default="both",
                        help="camera.parallel_eyes for each backend's trials (default both, one row each)")
    args = parser.parse_args()
    eye_settings = {"off": [False], "on": [True], "both": [False, True]}[args.parallel_eyes]
    sim_s = 5.0 if args.quick else args.sim_seconds
    copies = max(1, args.side_by_side)
    threads = max(1, (os.cpu_count() or 1) // copies)
    rows = []
    with tempfile.TemporaryDirectory() as tmp, mp.get_context("spawn").Pool(copies) as pool:
        for backend in args.backends:
            for parallel in eye_settings:
                label = f"{backend}, {'eyes in 2 processes' if parallel else 'eyes in 1 process'}"
                rows.append((label, *measure(pool, args.world, backend, parallel, sim_s, threads, copies,
                                             args.overrides, Path(tmp))))
        # Let the workers exit on their own: the context manager's terminate() leaves the resource tracker
        # warning of a leaked semaphore.
        pool.close()
        pool.join()
    cfg = load_config(overrides=args.overrides)
    latency = cfg.trial.latency + (f" ({cfg.trial.device})" if cfg.trial.latency == "device" else "")
    print(f"machine: {machine()}")
    print(load())
    print(f"world {args.world}, {sim_s:g} s simulated per backend, control 10 Hz, physics 240 Hz, latency "
          f"{latency}, {copies} trial(s) at once with {threads} perception thread(s) each\n")
    print(markdown_table(("backend", "real-time factor", "ticks run", "render ms", "perception ms", "mapping ms",
                          "planning ms", "physics ms/tick", "delay ms", "GMAC/tick", "outcome"), rows))


if __name__ == "__main__":
    main()
