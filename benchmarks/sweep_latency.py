"""The modelled latency of the ticks of finished sweeps: what the device profile charged, per configuration.

A sweep's summary gives each trial's perception wall ms, which depend on the host and its load; with
`trial.latency: device` the delay a command actually waited for is the profile's model of the tick's work
(simnav.trials.device), the same on any host. This reads `latency_s` from every trial's metrics.json under each
sweep folder and prints, per configuration, the mean over its trials of the per-trial mean and 95th percentile.

    python benchmarks/sweep_latency.py results/sweeps/barn-lifted-sgbm results/sweeps/barn-lifted-sgbm-half
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

from common import markdown_table


def config_latencies(sweep: Path) -> dict[str, list[dict[str, float]]]:
    """{config id: [latency_s stats of each trial]} of one sweep folder (`<sweep>/<config>/<world>/seed<N>/`)."""
    found: dict[str, list[dict[str, float]]] = {}
    for path in sorted(sweep.glob("*/*/seed*/metrics.json")):
        stats = json.loads(path.read_text()).get("latency_s")
        if stats:
            found.setdefault(path.parts[-4], []).append(stats)
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", nargs="+", type=Path, help="sweep output folders (simnav sweep --out)")
    args = parser.parse_args(argv)
    rows = []
    for sweep in args.sweeps:
        configs = config_latencies(sweep)
        if not configs:
            print(f"error: {sweep}: no trial metrics.json with latency_s under it; give a sweep's output folder",
                  file=sys.stderr)
            return 2
        for config, trials in configs.items():
            rows.append((sweep.name, config, len(trials), f"{statistics.mean(t['mean'] for t in trials) * 1e3:.1f}",
                         f"{statistics.mean(t['p95'] for t in trials) * 1e3:.1f}"))
    print(markdown_table(("sweep", "config", "trials", "modelled latency ms / tick (mean)", "95th percentile ms"),
                         rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
