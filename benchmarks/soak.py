"""Soak: many short trials in one process; resident memory and open pybullet clients must not grow.

A sweep or `simnav tune` with one worker, and notebooks, run trial after trial in one process, so whatever a
trial fails to release (a pybullet client, a matplotlib figure, a file, cached arrays) accumulates. This runs
`--trials` short trials (oracle perception, a 160x96 camera, `--sim-seconds` each, a new seed per trial, one
procedural world) through `run_trial` and prints, after the 1st, the middle and the last trial: resident memory
(after a full garbage collection: a closed matplotlib figure is cyclic garbage that Python frees only at its
occasional full collection), the same after glibc's malloc_trim (what the process holds; `run_trial` itself
collects and trims after each trial, so the two should agree), open pybullet clients, open file descriptors and
open matplotlib figures, with the machine and its load. torch is
imported only after the last trial (the machine line names its version): oracle trials never load it, and its
~180 MiB would otherwise sit in the baseline that growth is measured against.

    nice python benchmarks/soak.py                      # 100 trials of 1 simulated second
    python benchmarks/soak.py --trials 20 --sim-seconds 2

Pass: resident memory grows less than 5% from the first trial to the last, and no pybullet client, descriptor or
figure is left open between trials.
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import load, machine, markdown_table  # noqa: E402

from simnav.config import load_config  # noqa: E402
from simnav.trials.runner import run_trial  # noqa: E402

TINY = ["camera.width_px=160", "camera.height_px=96", "camera.fx_px=67", "camera.fy_px=67", "world.texture_px=64",
        "occupancy.n_voxels=32", "occupancy.voxel_size_m=0.2", "occupancy.y_min_m=-6.2", "occupancy.x_min_m=-3.2",
        "perception.backend=oracle", "trial.latency=fixed", "trial.latency_fixed_s=0.05", "trial.progress=false"]
MAX_CLIENTS = 1024  # pybullet's client table


def rss_mib() -> float:
    """Resident memory of this process now (MiB), from /proc; the peak (ru_maxrss) where there is no /proc."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def trimmed_rss_mib() -> float | None:
    """Resident memory after glibc's malloc_trim hands free heap back to the system (None without glibc).

    What is left is what the process holds; the difference is heap it freed but had not returned (its first
    trial's peak, say), which is no leak.
    """
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        return None
    return rss_mib()


def open_clients() -> int:
    import pybullet as p

    return sum(p.isConnected(physicsClientId=i) for i in range(MAX_CLIENTS))


def open_fds() -> int | str:
    try:
        return len(os.listdir("/proc/self/fd")) - 1  # less the descriptor listdir itself holds
    except OSError:
        return "n/a"


def open_figures() -> int:
    import matplotlib.pyplot as plt

    return len(plt.get_fignums())


def growth(mib: float, first: float) -> str:
    """`mib` and its change from `first`, in MiB and percent."""
    return f"{mib:.1f} ({mib - first:+.1f} MiB, {100 * (mib / first - 1):+.1f}%)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--sim-seconds", type=float, default=1.0)
    parser.add_argument("--world", default="random:cluttered:2")
    parser.add_argument("--every", type=int, default=0, help="also report after every N-th trial")
    args = parser.parse_args()
    marks = {1, max(1, args.trials // 2), args.trials}
    if args.every > 0:
        marks |= set(range(args.every, args.trials + 1, args.every))
    print(f"before: {load()}")
    rows, first, first_trimmed = [], None, None
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(1, args.trials + 1):
            cfg = load_config(overrides=[*TINY, f"trial.timeout_s={args.sim_seconds}", f"seed={i}"])
            outcome = run_trial(args.world, cfg, Path(tmp) / "trial").metrics.outcome
            if i in marks:
                gc.collect()
                rss = rss_mib()
                trimmed = trimmed_rss_mib()
                first, first_trimmed = first or rss, first_trimmed or trimmed
                held = "n/a" if trimmed is None else growth(trimmed, first_trimmed)
                rows.append((i, growth(rss, first), held, open_clients(), open_fds(),
                             open_figures(), outcome, f"{time.perf_counter() - start:.0f}"))
    print(f"after: {load()}")
    print(f"machine: {machine()}")
    print(f"{args.trials} trials of {args.sim_seconds:g} simulated s on {args.world} in one process "
          f"(oracle, 160x96 camera, fixed latency 0.05 s)\n")
    print(markdown_table(("after trial", "resident MiB (vs trial 1)", "after malloc_trim MiB (vs trial 1)",
                          "pybullet clients open", "open fds", "open figures", "outcome", "wall s"), rows))
    middle = next(float(r[1].split()[0]) for r in rows if r[0] == max(1, args.trials // 2))
    last = float(rows[-1][1].split()[0])
    print(f"\nresident memory, first -> last trial: {100 * (last / first - 1):+.1f}%; "
          f"middle -> last: {100 * (last / middle - 1):+.1f}%")


if __name__ == "__main__":
    main()
