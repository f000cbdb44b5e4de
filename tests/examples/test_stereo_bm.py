"""examples/stereo_bm.py drives trials and renders like a built-in backend: logs, plots, early exit."""

from __future__ import annotations

import json
from pathlib import Path

from simnav.cli import run
from simnav.trials.records import read_steps

ROOT = Path(__file__).resolve().parents[2]
TINY = ["trial.progress=false", "trial.latency=fixed", "trial.latency_fixed_s=0.05", "trial.timeout_s=3",
        "camera.width_px=160", "camera.height_px=96", "camera.fx_px=67", "camera.fy_px=67", "occupancy.n_voxels=32",
        "occupancy.voxel_size_m=0.2", "world.texture_px=64", "perception.options.num_disparities=32"]


def sets(*overrides: str) -> list[str]:
    return [arg for o in (*TINY, *overrides) for arg in ("--set", o)]


def test_a_short_trial_with_early_exit_logs_and_plots_it(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "t"
    assert run(["trial", "--world", "random:cluttered:2", "--early-exit", "fixed", "--out", str(out),
                *sets("perception.backend=examples.stereo_bm:build", "early_exit.fixed_level=2",
                      "trial.score_perception=true")]) == 0
    printed = capsys.readouterr().out
    assert "perception examples.stereo_bm:build" in printed and "perception against the truth" in printed
    for name in ("config.yaml", "steps.csv", "metrics.json", "trajectory.png", "compute.png"):
        assert (out / name).is_file(), name
    rows = read_steps(out / "steps.csv")
    assert len(rows) >= 20 and {r["level"] for r in rows} == {"2"}  # the early-exit policy's max_level reached it
    assert all(float(r["perception_ms"]) > 0 and len(r["active_voxels"].split(";")) == 2 for r in rows)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["perception"] == "examples.stereo_bm:build" and metrics["perception_ms"]["mean"] > 0
    assert "num_disparities: 32" in (out / "config.yaml").read_text()


def test_render_scores_it_beside_sgbm(tmp_path, capsys):
    out = tmp_path / "r"
    assert run(["render", "--world", "random:cluttered:2", "--out", str(out), "--perception",
                f"{ROOT / 'examples' / 'stereo_bm.py'}:build", "--perception", "sgbm", *sets()]) == 0
    printed = capsys.readouterr().out
    assert "stereo_bm: IoU " in printed and "sgbm: IoU " in printed
    import numpy as np

    with np.load(out / "occupancy.npz") as npz:
        assert {"stereo_bm_4", "stereo_bm_32", "sgbm_32"} <= set(npz.files)
