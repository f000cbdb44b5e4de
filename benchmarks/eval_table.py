"""Checkpoints side by side on the same frames: per-level IoU and Chamfer distance from `simnav eval` outputs.

Reads the `results.json` that `simnav eval` writes for each run, checks that the runs scored the same frames (their
SGBM rows must be identical: same dataset, split and frames), and prints one markdown table: SGBM's IoU / CD
per level, each run's sparse-decoder IoU / CD, and the last run's ratio to SGBM (the targets of the perception
work are IoU at least 1.4x SGBM's and CD at most 0.5x).

    python benchmarks/eval_table.py NAME=EVAL_DIR [NAME=EVAL_DIR ...]
    python benchmarks/eval_table.py --datasets NAME=EVAL_DIR ...   # one checkpoint on several datasets

With `--datasets` the runs are of different datasets (for example one scene set drawn by two renderers): no
same-frames check, and every run's SGBM and network rows side by side, with the largest network IoU difference
between runs per level.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from common import exit_code, markdown_table


def main(argv: list[str] | None = None) -> int:
    return exit_code(run, argv)


def load_run(spec: str) -> tuple[str, dict]:
    """`NAME=DIR` -> (NAME, the results.json of the eval in DIR)."""
    name, sep, folder = spec.partition("=")
    if not sep or not name or not folder:
        raise ValueError(f"expected NAME=EVAL_DIR, got {spec!r}")
    path = Path(folder) / "results.json"
    if not path.is_file():
        raise ValueError(f"{path} not found: run `simnav eval ... --out {folder}` first")
    return name, json.loads(path.read_text(encoding="utf-8"))


def run(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", metavar="NAME=EVAL_DIR")
    parser.add_argument("--datasets", action="store_true", help="runs of different datasets: see the docstring")
    args = parser.parse_args(argv)
    try:
        runs = [load_run(spec) for spec in args.runs]
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    if args.datasets:
        return dataset_table(runs)
    first_name, first = runs[0]
    sgbm = first["methods"]["sgbm"]["levels"]
    for name, result in runs[1:]:
        # The shared-frames CD depends on which frames every method of a run predicts something on: left out.
        same = all(a["iou"] == b["iou"] and a["cd_m2"] == b["cd_m2"]
                   for a, b in zip(result["methods"]["sgbm"]["levels"], sgbm, strict=True))
        if not same or result["frames"] != first["frames"]:
            print(f"{name} scored other frames than {first_name} (their SGBM rows differ): compare evals of the "
                  f"same dataset, split and --num", file=sys.stderr)
            return 2
    header = ["level", "SGBM IoU / CD", *(f"{name} IoU / CD" for name, _ in runs),
              f"{runs[-1][0]} / SGBM: IoU, CD"]
    rows = []
    for li, s in enumerate(sgbm):
        cells = [f"{r['methods']['network_sparse']['levels'][li]['iou']:.3f} / "
                 f"{r['methods']['network_sparse']['levels'][li]['cd_m2']:.2f}" for _, r in runs]
        last = runs[-1][1]["methods"]["network_sparse"]["levels"][li]
        size = 8 * 2 ** (s["level"] - 1)
        rows.append([f"{size}^3", f"{s['iou']:.3f} / {s['cd_m2']:.2f}", *cells,
                     f"{last['iou'] / s['iou']:.2f}x, {last['cd_m2'] / s['cd_m2']:.2f}x"])
    print(f"data: {first['dataset'].rsplit('/', 1)[-1]} ({first['split']}, {first['frames']} frames); sparse "
          f"decoder; CD in m^2")
    print(markdown_table(header, rows))
    return 0


def dataset_table(runs: list[tuple[str, dict]]) -> int:
    """Print each run's SGBM and sparse-network IoU / CD per level, and the network's largest IoU spread."""
    header = ["level", *(f"{name}: SGBM IoU / CD" for name, _ in runs),
              *(f"{name}: network IoU / CD" for name, _ in runs), "network IoU spread"]
    rows = []
    for li in range(len(runs[0][1]["methods"]["sgbm"]["levels"])):
        levels = {method: [r["methods"][method]["levels"][li] for _, r in runs]
                  for method in ("sgbm", "network_sparse")}
        cells = [f"{lv['iou']:.3f} / {lv['cd_m2']:.2f}" for method in levels for lv in levels[method]]
        ious = [lv["iou"] for lv in levels["network_sparse"]]
        rows.append([f"{8 * 2 ** li}^3", *cells, f"{max(ious) - min(ious):.3f}"])
    for name, result in runs:
        record = result.get("renderer", {}).get("dataset", {})
        print(f"{name}: {result['dataset'].rsplit('/', 1)[-1]} ({result['split']}, {result['frames']} frames"
              + (f", renderer {record['renderer']}" if record else "") + ")")
    print("sparse decoder; CD in m^2\n")
    print(markdown_table(header, rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
