"""Shared bits of the benchmark scripts: the machine description, markdown tables, the network on stored frames."""

from __future__ import annotations

import argparse
import os
import platform
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any


def machine() -> str:
    """One line naming the machine a table was measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            names = [line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")]
        if names:
            cpu = names[0]
    except OSError:
        pass
    try:
        import torch

        torch_version = f", torch {torch.__version__} ({torch.get_num_threads()} threads)"
    except ImportError:
        torch_version = ""
    system = f"{platform.system()} {platform.release()}"
    return f"{system}, {cpu}, {os.cpu_count()} CPUs, Python {platform.python_version()}{torch_version}"


def load() -> str:
    """The load average over 1, 5 and 15 minutes against the CPU count (other jobs slow every figure)."""
    try:
        one, five, fifteen = os.getloadavg()
    except OSError:
        return "load average unavailable"
    return f"load average {one:.2f} / {five:.2f} / {fifteen:.2f} (1 / 5 / 15 min) on {os.cpu_count()} CPUs"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def exit_code(run: Callable[[list[str] | None], int], argv: list[str] | None = None) -> int:
    """`run(argv)`, with a SimnavError (a bad dataset or checkpoint) printed as one line and exit code 2, as the
    CLI does."""
    from simnav.errors import SimnavError

    try:
        return run(argv)
    except SimnavError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def add_split_arguments(parser: argparse.ArgumentParser, split: str) -> None:
    """--data, --split, --num, --checkpoint and --threads of the scripts that score the network on stored frames."""
    parser.add_argument("--data", required=True, help="a simnav dataset folder")
    parser.add_argument("--split", default=split)
    parser.add_argument("--num", type=int, default=300, help="frames spread evenly over the split")
    parser.add_argument("--checkpoint", default=None, help="network weights (default: the shipped checkpoint)")
    parser.add_argument("--threads", type=int, default=2)


def sparse_network_on_split(args: argparse.Namespace) -> tuple[Any, Any, Any, Any, Any]:
    """What `add_split_arguments` names: (dataset, camera, grid, checkpoint path, sparse network perceiver).

    Raises:
        SimnavError: not a dataset, an empty split, or a checkpoint that does not fit it (one line).
    """
    import torch

    from simnav.data import DatasetError
    from simnav.perception.network_backend import shipped_checkpoint
    from simnav.training.data import calib_camera, calib_grid, open_split
    from simnav.training.evaluate import network_perceiver

    torch.set_num_threads(args.threads)
    dataset = open_split(args.data, args.split, "raise", False)
    if dataset is None:
        raise DatasetError(f"dataset {args.data}: the {args.split} split holds no samples")
    camera, grid = calib_camera(dataset.calib), calib_grid(dataset.calib)
    checkpoint = args.checkpoint or shipped_checkpoint()
    network, _ = network_perceiver(checkpoint, camera, "sparse", dataset.root, dataset.calib, grid)
    return dataset, camera, grid, checkpoint, network


#: steps.csv columns that are this host's wall time; every other column is the same on any host with
#: `trial.latency: device`.
WALL_COLUMNS = frozenset({"perception_ms", "mapping_ms", "planner_ms", "render_ms", "physics_ms"})


def host_independent(folder: Path) -> list[dict[str, str]]:
    """A finished trial's steps.csv rows (trial folder `folder`) without the wall-time columns."""
    from simnav.trials.records import read_steps

    return [{k: v for k, v in row.items() if k not in WALL_COLUMNS} for row in read_steps(Path(folder) / "steps.csv")]
