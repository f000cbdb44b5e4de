"""BARN sweep throughput: trials per hour at `--workers 2`, for the working tree and for earlier revisions.

Runs one BARN sweep (worlds spread over the 300, each with the oracle, SGBM and the network; BARN protocol) with
the code of each revision named, one after the other: `python -m simnav sweep --workers 2` in a fresh process with
that revision's tree first on the import path. Every revision runs the same experiment: `trial.latency: device`
(a tick's delay is the device profile's cost of its work, not this host's time) and the same network weights
(`--checkpoint`, default the working tree's shipped one). So the trials of every revision must agree tick for
tick; the table says whether they do, which shows that a speed-up changed no outcome.

Prints the machine and its load before and after every run: other jobs slow every row, and the same command has
run 3x slower on one host than on another, so compare rows of one run only.

    python benchmarks/sweep_throughput.py                              # the working tree
    python benchmarks/sweep_throughput.py --revisions c4d4527 .        # an earlier commit, then the working tree
    python benchmarks/sweep_throughput.py --quick                      # 2 worlds, 10 s limit
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml
from common import host_independent, load, machine, markdown_table

from simnav.experiments.jobs import read_metrics

REPO = Path(__file__).resolve().parent.parent
#: Every 50th BARN world from 1: density rises with the index, so the sample spans easy to hard.
DEFAULT_WORLDS = ("barn:1", "barn:51", "barn:101", "barn:151", "barn:201", "barn:251")
BACKENDS = ("oracle", "sgbm", "stereovoxelnet")


def export_tree(revision: str, into: Path) -> Path:
    """The source tree of `revision`: "." is the working tree itself, anything else is `git archive`d into `into`."""
    if revision == ".":
        return REPO
    into.mkdir()
    archive = subprocess.run(["git", "-C", str(REPO), "archive", revision], capture_output=True, check=False)
    if archive.returncode != 0:
        raise SystemExit(f"error: git archive {revision}: {archive.stderr.decode().strip()}")
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    return into


def sweep_file(tree: Path, worlds: list[str], timeout_s: float | None, checkpoint: Path, folder: Path) -> Path:
    """Write the sweep YAML for `tree` (its own BARN trial preset) and return its path."""
    settings = ["trial.progress=false", "trial.latency=device", f"perception.checkpoint={checkpoint}"]
    if timeout_s is not None:
        settings.append(f"trial.timeout_s={timeout_s:g}")
    path = folder / "throughput.yaml"
    path.write_text(yaml.safe_dump({
        "name": "throughput", "configs": [str(tree / "configs" / "trials" / "barn.yaml")], "set": settings,
        "grid": {"perception.backend": list(BACKENDS)}, "worlds": worlds, "seeds": [0]}))
    return path


def run_sweep_with(tree: Path, spec: Path, out: Path, workers: int) -> float:
    """Run the sweep with `tree`'s code in a fresh process; return its wall time (s)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tree), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "simnav", "sweep", str(spec), "--workers", str(workers),
                           "--out", str(out), "--no-progress"], cwd=tree, env=env, capture_output=True, text=True,
                          check=False)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"error: the sweep with {tree} failed (exit {done.returncode}): "
                         f"{done.stderr.strip().splitlines()[-1] if done.stderr.strip() else 'no message'}")
    return wall


def trial_folders(out: Path) -> list[Path]:
    """The trial folders of a finished sweep, in a stable order."""
    return sorted(p.parent for p in out.rglob("metrics.json"))


def main() -> None:
    """Run the sweep once per revision; print trials per hour and whether the trials agree."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--revisions", nargs="+", default=["."],
                        help="git revisions to time, in order; '.' is the working tree (default)")
    parser.add_argument("--worlds", nargs="+", default=list(DEFAULT_WORLDS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--timeout-s", type=float, default=None,
                        help="simulated-time limit per trial (s); default the BARN protocol's")
    parser.add_argument("--checkpoint", type=Path, default=REPO / "simnav" / "weights" / "stereovoxelnet-lifted.pt",
                        help="network weights every revision runs")
    parser.add_argument("--quick", action="store_true", help="the first 2 worlds, 10 s limit")
    args = parser.parse_args()
    worlds, timeout = (args.worlds[:2], 10.0) if args.quick else (args.worlds, args.timeout_s)
    if not args.checkpoint.is_file():
        raise SystemExit(f"error: no checkpoint at {args.checkpoint}; pass --checkpoint FILE.pt")

    rows, lines, first_trials = [], [f"machine: {machine()}", f"before the first run: {load()}"], None
    with tempfile.TemporaryDirectory(prefix="simnav-throughput-") as tmp:
        for index, revision in enumerate(args.revisions):
            work = Path(tmp) / f"rev{index}"
            work.mkdir()
            tree = export_tree(revision, work / "tree")
            out = work / "out"
            wall = run_sweep_with(tree, sweep_file(tree, worlds, timeout, args.checkpoint.resolve(), work), out,
                                  args.workers)
            lines.append(f"after {revision}: {load()}")
            folders = trial_folders(out)
            metrics = [read_metrics(f) for f in folders]
            sim_s = sum(m.sim_time_s for m in metrics)
            trials = [host_independent(f) for f in folders]
            if first_trials is None:
                first_trials, same = trials, "-"
            else:
                matching = sum(a == b for a, b in zip(first_trials, trials, strict=False))
                same = f"{matching} of {len(trials)}" if len(trials) == len(first_trials) else "different trial set"
            rows.append((revision, len(folders), f"{wall:.0f}", f"{len(folders) / wall * 3600:.0f}",
                         f"{sim_s / wall:.2f}", f"{sum(m.outcome == 'goal' for m in metrics)} of {len(metrics)}",
                         same))
    print("\n".join(lines))
    print(f"sweep: {len(worlds)} BARN worlds x {', '.join(BACKENDS)}, seed 0, BARN protocol"
          f"{f', {timeout:g} s limit' if timeout else ''}, trial.latency=device, --workers {args.workers}; "
          f"network weights {args.checkpoint.name}\n")
    print(markdown_table(("revision", "trials", "wall s", "trials / hour", "simulated s per wall s", "goals",
                          "trials identical to the first row's"), rows))


if __name__ == "__main__":
    main()
