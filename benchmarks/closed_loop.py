"""Closed-loop speed: real-time factor and per-component wall ms per control tick for each perception backend.

Runs `simnav trial` (the default stereo_dwa agent, 10 Hz control, 240 Hz physics, measured latency) on one
world for a fixed simulated time per backend, then reads each trial's steps.csv. A real-time factor of 1.0
means one simulated second costs one wall second on this machine.

    python benchmarks/closed_loop.py                   # 20 s of simulated time per backend on barn:1
    python benchmarks/closed_loop.py --quick           # 5 s
    python benchmarks/closed_loop.py --world office --backends oracle sgbm
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import machine, markdown_table  # noqa: E402

from simnav.config import format_override, load_config  # noqa: E402
from simnav.errors import SimnavError  # noqa: E402
from simnav.trials.records import read_steps  # noqa: E402
from simnav.trials.runner import run_trial  # noqa: E402

COMPONENTS = ("render_ms", "perception_ms", "mapping_ms", "planner_ms", "physics_ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="barn:1")
    parser.add_argument("--backends", nargs="+", default=["oracle", "sgbm", "stereovoxelnet"])
    parser.add_argument("--sim-seconds", type=float, default=20.0)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    sim_s = 5.0 if args.quick else args.sim_seconds
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for backend in args.backends:
            cfg = load_config(overrides=[format_override("perception.backend", backend),
                                         format_override("trial.timeout_s", sim_s), "trial.progress=false",
                                         "trial.stuck_time_s=1000"])
            try:
                result = run_trial(args.world, cfg, Path(tmp) / backend)
            except SimnavError as exc:
                rows.append((backend, f"skipped: {exc}", *[""] * 8))
                continue
            steps = read_steps(Path(tmp) / backend / "steps.csv")
            medians = [statistics.median(float(r[c]) for r in steps) for c in COMPONENTS]
            m = result.metrics
            rows.append((backend, f"{m.real_time_factor:.2f}", len(steps), *(f"{v:.1f}" for v in medians),
                         f"{m.macs_per_tick / 1e9:.2f}", m.outcome))
    print(f"machine: {machine()}")
    print(f"world {args.world}, {sim_s:g} s simulated per backend, control 10 Hz, physics 240 Hz, measured latency\n")
    print(markdown_table(("backend", "real-time factor", "ticks", "render ms", "perception ms", "mapping ms",
                          "planning ms", "physics ms/tick", "GMAC/tick", "outcome"), rows))


if __name__ == "__main__":
    main()
