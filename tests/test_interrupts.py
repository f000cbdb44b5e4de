"""Interrupted runs: SIGINT (Ctrl-C) and SIGKILL at several points of a trial, a sweep and gen-data.

After each, either nothing is left, or a state that the next run resumes from and completes exactly: the same
summary (every column but wall-clock timings) or the same bytes as an unbroken run. Every trial appears once, and
every completed trial has all its files. A SIGINT is one line on stderr and exit code 130. The runs are real
`python -m simnav` processes in a session of their own (a signal reaches the command and its workers, as Ctrl-C in
a terminal does), on tiny cameras and worlds.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from simnav import cli
from simnav.config import SimnavConfig, load_config
from simnav.data import generate_dataset
from simnav.experiments.jobs import sweep_jobs, trial_done
from simnav.experiments.specs import load_sweep
from simnav.experiments.sweep import run_sweep
from simnav.resources import configs_dir
from simnav.trials.runner import TRIAL_FILES, run_trial

REPO = Path(__file__).resolve().parents[1]
TINY_DATA = configs_dir() / "data" / "tiny.yaml"
TINY_SWEEP = configs_dir() / "sweeps" / "tiny.yaml"
SMALL = ["camera.width_px=160", "camera.height_px=96", "camera.fx_px=67", "camera.fy_px=67", "world.texture_px=64",
         "occupancy.n_voxels=32", "occupancy.voxel_size_m=0.2", "occupancy.y_min_m=-6.2", "occupancy.x_min_m=-3.2"]
# Fixed latency: the dynamics do not depend on this machine's speed, so runs compare exactly.
TRIAL_SET = [*SMALL, "perception.backend=oracle", "trial.latency=fixed", "trial.latency_fixed_s=0.05",
             "trial.timeout_s=3", "trial.progress=false"]
WORLD = "random:cluttered:2"
TIMING = {"perception_ms_mean", "real_time_factor"}  # wall-clock columns of summary.csv
OPTIONAL = {"trial.mp4", "error.txt"}  # trial files written only with --video or on an error


def start(argv: list[str], cwd: Path) -> subprocess.Popen:
    """`python -m simnav ARGV` in a session of its own (so a signal to its group reaches its workers too)."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen([sys.executable, "-m", "simnav", *argv], cwd=cwd, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def interrupt_when(proc: subprocess.Popen, ready: Callable[[], bool], sig: signal.Signals) -> tuple[int, str]:
    """Wait until `ready()`, send `sig` to the process group, and return (exit code, stderr)."""
    deadline = time.monotonic() + 180
    try:
        while not ready():
            assert proc.poll() is None, f"the run ended before it could be interrupted: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "timed out waiting for the point to interrupt at"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, sig)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err


def assert_quiet_interrupt(code: int, err: str, command: str) -> None:
    assert code == 130 and err.strip() == f"simnav {command}: interrupted", (code, err)


def digest(folder: Path) -> dict[str, str]:
    """Relative path -> sha256 of every file under `folder`."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def hidden(folder: Path) -> list[str]:
    """Staging leftovers anywhere under `folder`."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*"))


def csv_lines(path: Path) -> int:
    try:
        return max(0, len(path.read_text().splitlines()) - 1)
    except FileNotFoundError:
        return 0


# ------------------------------------------------------------------------------------------------------ trial


@pytest.fixture(scope="module")
def previous_trial(tmp_path_factory) -> Path:
    """A complete trial folder (seed 0) that interrupted runs must leave exactly as it is."""
    out = tmp_path_factory.mktemp("previous") / "t"
    run_trial(WORLD, load_config(overrides=[*TRIAL_SET, "seed=0"]), out)
    return out


def staging_steps(parent: Path) -> Path | None:
    found = sorted(parent.glob(".t.tmp-*/steps.csv"))
    return found[0] if found else None


EARLY = 1   # the loop has started: its first rows are in the staging folder
LATE = 25   # of 30 ticks: the loop is nearly done


@pytest.mark.parametrize("sig, rows, previous", [
    (signal.SIGINT, EARLY, False),
    (signal.SIGINT, LATE, True),
    (signal.SIGKILL, EARLY, True),
    (signal.SIGKILL, LATE, False),
], ids=["sigint-early-new", "sigint-late-over-previous", "sigkill-early-over-previous", "sigkill-late-new"])
def test_an_interrupted_trial_leaves_nothing_or_the_previous_run_whole(tmp_path, previous_trial, sig, rows, previous):
    out = tmp_path / "t"
    if previous:
        shutil.copytree(previous_trial, out)
    before = digest(out) if previous else None
    proc = start(["trial", "--world", WORLD, *[a for s in TRIAL_SET for a in ("--set", s)], "--seed", "7",
                  "--out", str(out)], tmp_path)
    code, err = interrupt_when(proc, lambda: (s := staging_steps(tmp_path)) is not None and csv_lines(s) >= rows,
                               sig)
    if previous:
        assert digest(out) == before  # the previous run, untouched
    else:
        assert not out.exists()
    if sig == signal.SIGINT:
        assert_quiet_interrupt(code, err, "trial")
        assert sorted(p.name for p in tmp_path.iterdir()) == (["t"] if previous else [])
        return
    assert code == -signal.SIGKILL
    assert all(p.name.startswith(".t.tmp-") for p in tmp_path.iterdir() if p.name != "t")  # a killed staging folder
    # The next run cleans the killed run's staging folder up and completes.
    run_trial(WORLD, load_config(overrides=[*TRIAL_SET, "seed=7"]), out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t"]
    assert json.loads((out / "metrics.json").read_text())["seed"] == 7
    assert {p.name for p in out.iterdir()} == set(TRIAL_FILES) - OPTIONAL


# ------------------------------------------------------------------------------------------------------ sweep


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory) -> tuple[Path, list[dict]]:
    """A three-trial sweep file (the tiny sweep's settings, one policy, three seeds) and its unbroken summary."""
    folder = tmp_path_factory.mktemp("sweep")
    spec = yaml.safe_load(TINY_SWEEP.read_text())
    spec.update(name="three", grid={"early_exit.policy": ["always-full"]}, seeds=[0, 1, 2])
    path = folder / "three.yaml"
    path.write_text(yaml.safe_dump(spec))
    run_sweep(load_sweep(path), folder / "unbroken", workers=1, progress=False)
    return path, summary(folder / "unbroken")


def summary(out: Path) -> list[dict]:
    with open(out / "summary.csv", newline="") as f:
        return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(f)]


def assert_every_trial_once_and_whole(spec_path: Path, out: Path) -> None:
    jobs = sweep_jobs(load_sweep(spec_path), out)
    rows = summary(out)
    assert sorted((r["config_id"], r["world"], r["seed"]) for r in rows) == \
           sorted((j.config_id, j.world, str(j.seed)) for j in jobs)
    for job in jobs:
        assert {p.name for p in Path(job.out_dir).iterdir()} == set(TRIAL_FILES) - OPTIONAL, job.out_dir
    assert hidden(out) == []


@pytest.mark.parametrize("sig, workers", [(signal.SIGINT, 2), (signal.SIGKILL, 1)], ids=["sigint", "sigkill"])
def test_an_interrupted_sweep_resumes_to_the_unbroken_summary(tmp_path, small_sweep, sig, workers):
    spec_path, unbroken = small_sweep
    out = tmp_path / "out"
    jobs = sweep_jobs(load_sweep(spec_path), out)
    proc = start(["sweep", str(spec_path), "--out", str(out), "--no-progress", "--workers", str(workers)], tmp_path)
    code, err = interrupt_when(proc, lambda: any(trial_done(Path(j.out_dir)) for j in jobs), sig)
    if sig == signal.SIGINT:
        assert_quiet_interrupt(code, err, "sweep")
        assert hidden(out) == []  # the workers unwound: no staging folder left
    done_before = {j.out_dir: Path(j.out_dir, "metrics.json").stat().st_mtime_ns
                   for j in jobs if trial_done(Path(j.out_dir))}
    assert 1 <= len(done_before) < len(jobs)
    for folder in done_before:
        assert {p.name for p in Path(folder).iterdir()} == set(TRIAL_FILES) - OPTIONAL

    # --summary-only summarises what finished and runs nothing.
    assert cli.run(["sweep", str(spec_path), "--out", str(out), "--summary-only"]) == 0
    assert len(summary(out)) == len(done_before)
    assert sum(trial_done(Path(j.out_dir)) for j in jobs) == len(done_before)

    result = run_sweep(load_sweep(spec_path), out, workers=1, progress=False)
    assert result.ran == len(jobs) - len(done_before) and result.skipped == len(done_before)
    for folder, mtime in done_before.items():  # finished trials were not run again
        assert Path(folder, "metrics.json").stat().st_mtime_ns == mtime
    assert summary(out) == unbroken
    assert_every_trial_once_and_whole(spec_path, out)
    assert run_sweep(load_sweep(spec_path), out, workers=1, progress=False).ran == 0


# ------------------------------------------------------------------------------------------------------ gen-data


def manifest_lines(root: Path) -> int:
    try:
        return len((root / "manifest.jsonl").read_text().splitlines())
    except FileNotFoundError:
        return 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["sigint", "sigkill"])
def test_interrupted_gen_data_resumes_to_the_same_bytes(tmp_path, tiny_dataset, sig):
    out = tmp_path / "ds"
    proc = start(["gen-data", "--config", str(TINY_DATA), "--out", str(out), "--workers", "2", "--no-progress"],
                 tmp_path)
    code, err = interrupt_when(proc, lambda: manifest_lines(out) >= 2, sig)
    if sig == signal.SIGINT:
        assert_quiet_interrupt(code, err, "gen-data")
    assert 2 <= manifest_lines(out) < 8
    assert not json.loads((out / "dataset.json").read_text())["complete"]  # nothing that looks finished
    report = generate_dataset(load_config(SimnavConfig, [TINY_DATA]), out, workers=1)
    assert report.already_done + report.generated == 8
    assert digest(out) == digest(tiny_dataset)  # every file, manifest and checksums included
    assert hidden(out) == []
