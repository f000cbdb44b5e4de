"""Data generation throughput: samples per second of `simnav gen-data` with 1 and 2 workers.

    python benchmarks/datagen.py [--config configs/data/sim.yaml] [--num 96] [--workers 1 2]

Each row generates a fresh dataset of --num samples into a temporary folder (the same samples for every worker
count, so the rows compare equal work) and reports the wall-clock samples/s including worker start-up and world
builds. The 1-minute load average is printed with each row: on a shared machine other processes take cores and
the scaling figure means little when the load before a run already exceeds the cores.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from simnav.config import SimnavConfig, format_override, load_config
from simnav.data import generate_dataset
from simnav.resources import configs_dir


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(configs_dir() / "data" / "sim.yaml"))
    parser.add_argument("--num", type=int, default=96, help="samples per run (a multiple of 2 worlds' worth)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    cfg = load_config(SimnavConfig, [Path(args.config)], [format_override("data.num_samples", args.num)])
    print(f"config {args.config}: {cfg.camera.width_px}x{cfg.camera.height_px} px, {cfg.occupancy.n_voxels}^3 "
          f"voxels, {args.num} samples, {cfg.data.samples_per_world} per world, {os.cpu_count()} cores")
    print(f"{'workers':>7} {'samples':>7} {'wall s':>7} {'samples/s':>9} {'speed-up':>8} {'load before':>11}")
    base = None
    for workers in args.workers:
        tmp = Path(tempfile.mkdtemp(prefix="simnav_datagen_"))
        try:
            load = os.getloadavg()[0]
            t0 = time.perf_counter()
            report = generate_dataset(cfg, tmp / "ds", workers=workers)
            wall = time.perf_counter() - t0
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        rate = report.generated / wall
        base = base or rate
        print(f"{workers:>7} {report.generated:>7} {wall:>7.1f} {rate:>9.2f} {rate / base:>7.2f}x {load:>11.2f}",
              flush=True)


if __name__ == "__main__":
    main()
