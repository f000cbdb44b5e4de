"""The same sweep on an idle and on a loaded machine: with `trial.latency: device` every trial is identical.

Runs one sweep twice into two folders: first as the machine is, then with `--hogs` busy processes spinning on
every core beside it (another user's job, a slower host). Then compares every trial: its outcome, its tick count
and every column of steps.csv that is not this host's wall time (poses, commands, collisions, levels, MACs, the
simulated delay). With `--latency measured` the same comparison shows what the device model removes.

    python benchmarks/host_independence.py                         # barn:1, barn:92, yard x oracle, sgbm, network
    python benchmarks/host_independence.py --latency measured      # the same with this host's measured time
    python benchmarks/host_independence.py --quick                 # one world, 10 s limit
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import tempfile
import time
from pathlib import Path

import yaml
from common import host_independent, load, machine

from simnav.experiments.jobs import read_metrics
from simnav.experiments.specs import SweepSpec, load_sweep
from simnav.experiments.sweep import run_sweep
from simnav.resources import configs_dir


def spin(stop_at: float) -> None:
    """Busy-loop until `stop_at` (time.time()): one core's worth of someone else's job."""
    while time.time() < stop_at:
        sum(i * i for i in range(10_000))


def run_once(spec: SweepSpec, out: Path, workers: int, hogs: int) -> float:
    """Run the sweep into `out` with `hogs` busy processes beside it; return its wall time (s)."""
    ctx = mp.get_context("spawn")
    spinners = [ctx.Process(target=spin, args=(time.time() + 3600,), daemon=True) for _ in range(hogs)]
    for process in spinners:
        process.start()
    t0 = time.perf_counter()
    try:
        run_sweep(spec, out, workers=workers, progress=False)
    finally:
        for process in spinners:
            process.terminate()
    return time.perf_counter() - t0


def main() -> None:
    """Run the sweep idle and loaded; print a table comparing every trial."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--latency", default="device", choices=("device", "measured"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--hogs", type=int, default=2 * (os.cpu_count() or 1), help="busy processes when loaded")
    parser.add_argument("--worlds", nargs="+", default=["barn:1", "barn:92", "yard"])
    parser.add_argument("--backends", nargs="+", default=["oracle", "sgbm", "stereovoxelnet"])
    parser.add_argument("--timeout-s", type=float, default=30.0, help="simulated-time limit per trial (s)")
    parser.add_argument("--quick", action="store_true", help="one world, 10 s")
    args = parser.parse_args()
    worlds, timeout = (args.worlds[:1], 10.0) if args.quick else (args.worlds, args.timeout_s)
    with tempfile.TemporaryDirectory(prefix="simnav-host-") as tmp:
        sweep_file = Path(tmp) / "host-independence.yaml"
        sweep_file.write_text(yaml.safe_dump({
            "name": "host-independence", "configs": [str(configs_dir() / "trials" / "barn.yaml")],
            "set": ["trial.progress=false", f"trial.latency={args.latency}", f"trial.timeout_s={timeout:g}"],
            "grid": {"perception.backend": list(args.backends)}, "worlds": list(worlds), "seeds": [0]}))
        spec = load_sweep(sweep_file)
        idle_s = run_once(spec, Path(tmp) / "idle", args.workers, hogs=0)
        idle_load = load()
        loaded_s = run_once(spec, Path(tmp) / "loaded", args.workers, hogs=args.hogs)
        loaded_load = load()
        print(f"machine: {machine()}")
        print(f"idle run: {idle_s:.0f} s wall, then {idle_load}")
        print(f"loaded run ({args.hogs} busy processes beside it): {loaded_s:.0f} s wall, then {loaded_load}")
        print(f"trial.latency={args.latency}, {args.workers} workers, BARN protocol, {timeout:g} s limit\n")
        print("| world | perception | outcome idle | outcome loaded | ticks idle / loaded | mean delay idle / "
              "loaded (s) | steps.csv identical |")
        print("|---|---|---|---|---|---|---|")
        same = 0
        folders = sorted(p.parent for p in (Path(tmp) / "idle").rglob("metrics.json"))
        for folder in folders:
            twin = Path(tmp) / "loaded" / folder.relative_to(Path(tmp) / "idle")
            a, b = read_metrics(folder), read_metrics(twin)
            identical = host_independent(folder) == host_independent(twin)
            same += identical
            print(f"| {a.labels.world} | {a.labels.perception} | {a.outcome} | {b.outcome} | {a.ticks} / {b.ticks} "
                  f"| {a.latency_s.mean:.3f} / {b.latency_s.mean:.3f} | {'yes' if identical else 'no'} |")
        print(f"\n{same} of {len(folders)} trials identical")
        sys.exit(0)


if __name__ == "__main__":
    main()
