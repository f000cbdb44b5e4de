"""Bad input through the real CLI: exit code 2, one line on stderr naming the problem, no traceback, nothing left.

One parametrised case per catalogued bad input (issue 17), each a `python -m simnav` subprocess on tiny configs.
Every case runs in a folder of its own (its working directory and output location); afterwards that folder
holds exactly what it held before. The inputs several cases read (the tiny dataset, broken checkpoints) are
made once and must be unchanged at the end. The selected cases run two at a time, when the module starts.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TINY_DATA = REPO / "configs" / "data" / "tiny.yaml"
TINY_SWEEP = REPO / "configs" / "sweeps" / "tiny.yaml"
LIFTED = REPO / "simnav" / "weights" / "stereovoxelnet-lifted.pt"
SMALL = ["--set", "camera.width_px=160", "--set", "camera.height_px=96", "--set", "camera.fx_px=67",
         "--set", "camera.fy_px=67", "--set", "world.texture_px=64"]
TRIAL = ["--world", "office", "--perception", "oracle", *SMALL, "--set", "occupancy.n_voxels=32",
         "--set", "occupancy.voxel_size_m=0.2", "--set", "trial.timeout_s=1", "--set", "trial.progress=false"]
NOT_UTF8 = "# caf\xe9\n".encode("latin-1")
# Ahead of the repository on PYTHONPATH: makes `import charset_normalizer` fail, as where it is not installed.
NO_CHARSET_DETECTOR = "charset_normalizer/__init__.py"


@dataclass(frozen=True)
class Case:
    """One bad input: the arguments after `simnav`, the words the error must contain, files the case needs.

    `{out}` in an argument is the case's output location, `{shared}` the folder of the shared inputs, `{here}` the
    case's own folder, `{ro}` (with `readonly`) a folder this user cannot write to. `files` maps a path in the
    case folder to its bytes.
    """

    argv: tuple[str, ...]
    fragments: tuple[str, ...]
    files: dict[str, bytes] = field(default_factory=dict)
    readonly: bool = False
    pythonpath: str = ""


def out_is_a_file(command: list[str]) -> Case:
    return Case((*command, "--out", "{here}/taken"), ("is a file, not a folder",), {"taken": b"keep me"})


def out_is_read_only(command: list[str]) -> Case:
    return Case((*command, "--out", "{ro}/out"), ("is not writable",), readonly=True)


SWEEP_NAMED = TINY_SWEEP.read_text().replace("name: tiny", "name: ../../x").encode()
OBJ_WORLD = (b"start: [0, 0, 0]\ngoal: [3, 0]\ngoal_tolerance_m: 0.5\ntimeout_s: 60\n"
             b"obstacles:\n  - mesh: {file: garbage.obj}\n    position: [2, 2]\n")
COMMANDS = {
    "trial": ["trial", *TRIAL],
    "render": ["render", *SMALL],
    "sweep": ["sweep", str(TINY_SWEEP), "--no-progress"],
    "eval": ["eval", "--data", "{shared}/ds", "--split", "all", "--no-progress"],
    "train": ["train", "--data", "{shared}/ds", "--model", "tiny"],
    "gen-data": ["gen-data", "--config", str(TINY_DATA), "--no-progress"],
}
CASES: dict[str, Case] = {
    **{f"{name}-out-is-a-file": out_is_a_file(cmd) for name, cmd in COMMANDS.items()},
    **{f"{name}-out-is-read-only": out_is_read_only(cmd) for name, cmd in COMMANDS.items()},
    # A run replaces its folder whole, so a folder holding anything else is refused (not emptied).
    "render-out-holds-other-files": Case(("render", *SMALL, "--out", "{out}"), ("notes.txt", "a render does not write"),
                                         {"out/notes.txt": b"mine", "out/left.png": b"an earlier render's"}),
    "eval-out-holds-other-files": Case((*COMMANDS["eval"], "--out", "{out}"),
                                       ("notes.txt", "an evaluation does not write"), {"out/notes.txt": b"mine"}),
    # Text files that are not UTF-8, each where its command reads it.
    "config-yaml-not-utf8": Case(("render", *SMALL, "--config", "c.yaml", "--out", "{out}"),
                                 ("c.yaml", "not UTF-8"), {"c.yaml": b"camera:\n  width_px: 160\n" + NOT_UTF8}),
    "sweep-file-not-utf8": Case(("sweep", "s.yaml", "--out", "{out}"), ("s.yaml", "not UTF-8"),
                                {"s.yaml": b"name: s\nworlds: [office]\n" + NOT_UTF8}),
    "tune-file-not-utf8": Case(("tune", "t.yaml", "--out", "{out}"), ("t.yaml", "not UTF-8"),
                               {"t.yaml": b"name: t\nworlds: [office]\n" + NOT_UTF8}),
    "world-yaml-not-utf8": Case(("render", "--world", "w.yaml", *SMALL, "--out", "{out}"), ("w.yaml", "not UTF-8"),
                                {"w.yaml": b"start: [0, 0, 0]\ngoal: [3, 0]\n" + NOT_UTF8}),
    "barn-json-not-utf8": Case(("render", "--world", "w.json", *SMALL, "--out", "{out}"), ("w.json", "not UTF-8"),
                               {"w.json": '{"name": "caf\xe9"}'.encode("latin-1")}),
    "model-preset-not-utf8": Case(("model-info", "--model", "m.yaml", "--no-thop"), ("m.yaml", "not UTF-8"),
                                  {"m.yaml": b"n_voxels: 64\n" + NOT_UTF8}),
    # Checkpoints with the right format tag and an entry missing, where each command loads one.
    **{f"render-checkpoint-without-{key}": Case(
        ("render", "--perception", "stereovoxelnet", "--set", "perception.model=lifted", "--set",
         f"perception.checkpoint={{shared}}/no-{key}.pt", "--out", "{out}"), (f"no-{key}.pt", f"no '{key}' entry"))
       for key in ("model_config", "state_dict")},
    **{f"eval-checkpoint-without-{key}": Case(
        (*COMMANDS["eval"], "--checkpoint", f"{{shared}}/no-{key}.pt", "--out", "{out}"),
        (f"no-{key}.pt", f"no '{key}' entry")) for key in ("model_config", "state_dict")},
    **{f"train-init-without-{key}": Case(
        ("train", "--data", "{shared}/ds", "--model", "lifted", "--init", f"{{shared}}/no-{key}.pt", "--out",
         "{out}"), (f"no-{key}.pt", f"no '{key}' entry")) for key in ("model_config", "state_dict")},
    **{f"train-resume-without-{key}": Case(
        ("train", "--data", "{shared}/ds", "--model", "tiny", "--resume", f"{{shared}}/train-no-{key}.pt", "--out",
         "{out}"), (f"train-no-{key}.pt", f"no '{key}' entry")) for key in ("training_config", "state_dict")},
    "render-checkpoint-of-another-architecture": Case(
        ("render", "--perception", "stereovoxelnet", "--set", "perception.model=sim", "--set",
         f"perception.checkpoint={LIFTED}", "--out", "{out}"), ("architecture 'lifted' vs 'paper'",)),
    # Values that parse but mean nothing physically.
    "camera-fx-1e-6": Case(("render", *SMALL, "--set", "camera.fx_px=1.0e-6", "--out", "{out}"),
                           ("fx_px 1e-06 px gives a 180.0 degree field of view",)),
    "voxel-size-1e-9": Case(("render", *SMALL, "--set", "occupancy.voxel_size_m=1.0e-9", "--out", "{out}"),
                            ("occupancy.voxel_size_m: must be >= 0.01",)),
    "unknown-config-key": Case(("render", *SMALL, "--set", "camera.nope=1", "--out", "{out}"),
                               ("camera.nope: unknown key",)),
    "wrong-type": Case(("render", *SMALL, "--set", "camera.width_px=wide", "--out", "{out}"),
                       ("camera.width_px: expected an integer, got 'wide'",)),
    # Counts below one.
    "eval-num-0": Case(("eval", "--data", "{shared}/ds", "--num", "0", "--out", "{out}"), ("--num 0",)),
    "eval-num-minus-1": Case(("eval", "--data", "{shared}/ds", "--num", "-1", "--out", "{out}"), ("--num -1",)),
    "sweep-workers-0": Case(("sweep", str(TINY_SWEEP), "--workers", "0", "--out", "{out}"), ("--workers 0",)),
    "sweep-workers-minus-1": Case(("sweep", str(TINY_SWEEP), "--workers", "-1", "--out", "{out}"),
                                  ("--workers -1",)),
    "gen-data-workers-minus-1": Case(("gen-data", "--config", str(TINY_DATA), "--workers", "-1", "--out", "{out}"),
                                     ("--workers -1",)),
    # A smaller --num on the existing (shared) dataset; the shared check sees it untouched.
    "gen-data-smaller-num": Case(("gen-data", "--config", str(TINY_DATA), "--out", "{shared}/ds", "--num", "1"),
                                 ("already holds 8 samples, more than data.num_samples=1",)),
    "eval-incomplete-dataset": Case((*COMMANDS["eval"][:1], "--data", "{shared}/incomplete", "--out", "{out}"),
                                    ("incomplete dataset", "--allow-incomplete")),
    "sweep-name-is-a-path": Case(("sweep", "named.yaml", "--out", "{out}"), ("'../../x'", "plain folder name"),
                                 {"named.yaml": SWEEP_NAMED}),
    "garbage-obj-mesh": Case(("render", "--world", "mesh.yaml", *SMALL, "--out", "{out}"),
                             ("garbage.obj", "is not a valid OBJ mesh"),
                             {"mesh.yaml": OBJ_WORLD, "garbage.obj": bytes(range(256)) * 8,
                              "block/" + NO_CHARSET_DETECTOR: b"raise ImportError('not installed')\n"},
                             pythonpath="{here}/block"),
}


def digest(folder: Path) -> dict[str, str]:
    """Relative path -> sha256 of every file under `folder` (folders as 'dir')."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(folder.rglob("*"))}


def simnav(argv: list[str], cwd: Path, pythonpath: str = "") -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (pythonpath, str(REPO)) if p)}
    return subprocess.run([sys.executable, "-m", "simnav", *argv], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=300)


def make_shared(folder: Path, dataset: Path) -> None:
    """Copies of the tiny dataset (one marked incomplete), and checkpoints with the right format tag and one entry
    missing."""
    import torch

    from simnav.training.state import FORMAT

    shutil.copytree(dataset, folder / "ds")
    # A dataset whose generation was interrupted: dataset.json says so (gen-data writes it complete last).
    shutil.copytree(dataset, folder / "incomplete")
    info = json.loads((folder / "incomplete" / "dataset.json").read_text())
    (folder / "incomplete" / "dataset.json").write_text(json.dumps({**info, "complete": False}))
    weights = torch.load(LIFTED, weights_only=True)
    for key in ("model_config", "state_dict"):
        torch.save({k: v for k, v in weights.items() if k != key}, folder / f"no-{key}.pt")
    training = {"format": FORMAT, "model_config": weights["model_config"], "camera": weights["camera"],
                "state_dict": {}, "optimizer": {}, "scheduler": {}, "epoch": 0, "batch_in_epoch": 0, "step": 0,
                "samples_seen": 0, "rng": {}, "training_config": {}}
    for key in ("training_config", "state_dict"):
        torch.save({k: v for k, v in training.items() if k != key}, folder / f"train-no-{key}.pt")


def read_only_location(here: Path) -> str | None:
    """A folder this user cannot write to: `ro/` made read-only, or (root writes through permissions) /proc/1."""
    ro = here / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    if not os.access(ro, os.W_OK):
        return str(ro)
    if Path("/proc/1").is_dir() and not os.access("/proc/1", os.W_OK):  # not writable even for root (Linux)
        return "/proc/1"
    return None


def prepare(name: str, case: Case, root: Path, shared: Path) -> tuple[list[str] | None, Path, str]:
    """The case's folder with its files, and its arguments (None: no read-only folder for this user)."""
    here = root / name
    here.mkdir()
    for rel, data in case.files.items():
        (here / rel).parent.mkdir(parents=True, exist_ok=True)
        (here / rel).write_bytes(data)
    ro = read_only_location(here) if case.readonly else ""
    if ro is None:
        return None, here, ""
    return [a.format(out=here / "out", shared=shared, here=here, ro=ro) for a in case.argv], here, \
        case.pythonpath.format(here=here)


@pytest.fixture(scope="module")
def runs(request, tmp_path_factory, tiny_dataset):
    """Run every selected case (two at a time): name -> (completed process, folder digest before, after)."""
    selected = {item.callspec.params["name"] for item in request.session.items
                if item.module is request.module and hasattr(item, "callspec") and "name" in item.callspec.params}
    root = tmp_path_factory.mktemp("bad-inputs")
    shared = root / "shared"
    shared.mkdir()
    make_shared(shared, tiny_dataset)
    shared_before = digest(shared)
    jobs = {name: prepare(name, CASES[name], root, shared) for name in sorted(selected)}
    before = {name: digest(here) for name, (_, here, _) in jobs.items()}
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {name: pool.submit(simnav, args, here, pythonpath) for name, (args, here, pythonpath)
                   in jobs.items() if args is not None}
    results = {name: (f.result(), before[name], digest(jobs[name][1])) for name, f in futures.items()}
    yield results, shared, shared_before
    for _, here, _ in jobs.values():
        if (here / "ro").exists():
            (here / "ro").chmod(0o755)


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(runs, name):
    results = runs[0]
    if name not in results:
        pytest.skip("no folder this user cannot write to")
    proc, before, after = results[name]
    err = proc.stderr.strip()
    assert proc.returncode == 2, f"exit {proc.returncode}; stderr:\n{proc.stderr}"
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert err.startswith("simnav ") and ": error: " in err, err
    for fragment in CASES[name].fragments:
        assert fragment in err, err
    assert after == before, f"the case left {sorted(set(after) - set(before))} or changed files"


def test_the_shared_inputs_are_untouched(runs):
    _, shared, shared_before = runs
    assert digest(shared) == shared_before


def test_an_exponent_number_in_set_parses(tmp_path):
    proc = simnav(["render", *SMALL, "--set", "sensor.noise_std=1e-6", "--out", str(tmp_path / "out")], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "noise_std: 1.0e-06" in (tmp_path / "out" / "config.yaml").read_text()

