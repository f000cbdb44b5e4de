"""Perception plug-ins through the real command line, in subprocesses: lookup forms, bad plug-ins, sweeps."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
WORLD = "random:cluttered:2"
#: A small camera and ROI, a fixed latency and a 2 s limit: a trial takes seconds.
TINY = ["trial.progress=false", "trial.latency=fixed", "trial.latency_fixed_s=0.05", "trial.timeout_s=2",
        "camera.width_px=160", "camera.height_px=96", "camera.fx_px=67", "camera.fy_px=67", "occupancy.n_voxels=32",
        "occupancy.voxel_size_m=0.2", "world.texture_px=64", "perception.options.num_disparities=32"]
RAISING = '''
class Raising:
    name = "raising"

    def infer(self, frame, max_level=4):
        raise RuntimeError("my model file is corrupt\\nsecond line")

def build(cfg):
    return Raising()

def wrong(cfg):
    return "not a perceiver"
'''


def simnav(args: list[str], cwd: Path, script: Path | None = None) -> subprocess.CompletedProcess:
    """Run the command line in a subprocess: `python -m simnav` or, with `script`, a console-script-like file."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    head = [sys.executable, str(script)] if script else [sys.executable, "-m", "simnav"]
    return subprocess.run([*head, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def sets(*overrides: str) -> list[str]:
    return [arg for o in (*TINY, *overrides) for arg in ("--set", o)]


def one_line_error(result: subprocess.CompletedProcess) -> str:
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if not line.startswith("pybullet build time")]
    assert len(lines) == 1, result.stderr
    return lines[0]


def test_a_module_in_the_current_directory_is_found_by_the_console_script(tmp_path):
    # The console script's sys.path[0] is its own folder, not the current directory: the module is found as a file.
    script = tmp_path / "bin" / "simnav"
    script.parent.mkdir()
    script.write_text("import sys\nfrom simnav.cli import main\nsys.exit(main())\n")
    work = tmp_path / "work"
    (work / "my_backends").mkdir(parents=True)
    shutil.copy(ROOT / "examples" / "stereo_bm.py", work / "my_backends" / "bm.py")
    result = simnav(["trial", "--world", WORLD, "--out", str(tmp_path / "t"),
                     *sets("perception.backend=my_backends.bm:build")], work, script)
    assert result.returncode == 0, result.stderr
    assert "perception my_backends.bm:build" in result.stdout
    metrics = json.loads((tmp_path / "t" / "metrics.json").read_text())
    assert metrics["perception"] == "my_backends.bm:build" and metrics["ticks"] > 0


def test_bad_plugins_are_one_line_and_exit_2(tmp_path):
    (tmp_path / "raising.py").write_text(RAISING)
    out = tmp_path / "t"
    line = one_line_error(simnav(["trial", "--world", WORLD, "--out", str(out),
                                  *sets("perception.backend=no_such_pkg.backend:build")], tmp_path))
    assert line.startswith("simnav trial: error: perception.backend: cannot import 'no_such_pkg.backend'")
    line = one_line_error(simnav(["trial", "--world", WORLD, "--out", str(out),
                                  *sets("perception.backend=raising.py:wrong")], tmp_path))
    assert line == ("simnav trial: error: perception.backend: 'raising.py:wrong' returned a str, not a Perceiver "
                    "(no infer(frame, max_level) method); see docs/perception-plugins.md")
    line = one_line_error(simnav(["trial", "--world", WORLD, "--out", str(out),
                                  *sets("perception.backend=raising.py:build")], tmp_path))
    assert line == ("simnav trial: error: perception backend 'raising.py:build': infer raised RuntimeError: my model "
                    "file is corrupt second line")
    line = one_line_error(simnav(["trial", "--world", WORLD, "--out", str(out), *sets("perception.backend=lidar")],
                                 tmp_path))
    assert "perception.backend: must be one of oracle, sgbm, stereovoxelnet, package.module:callable" in line
    assert not out.exists()


def test_in_a_sweep_the_failing_plugin_trial_is_recorded_and_the_others_finish(tmp_path):
    (tmp_path / "raising.py").write_text(RAISING)
    sweep = {"name": "plugins", "set": TINY, "worlds": [WORLD], "seeds": [0],
             "grid": {"perception.backend": [f"{ROOT / 'examples' / 'stereo_bm.py'}:build",
                                             str(tmp_path / "raising.py") + ":build", "oracle"]}}
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(sweep))
    out = tmp_path / "out"
    result = simnav(["sweep", str(tmp_path / "sweep.yaml"), "--out", str(out), "--no-progress"], tmp_path)
    assert result.returncode == 0, result.stderr
    assert "3 trials run" in result.stdout and "(1 failed)" in result.stdout
    done = sorted(p.parent.parent.parent.name for p in out.rglob("metrics.json"))
    assert len(done) == 2 and all("raising" not in d for d in done)
    errors = list(out.rglob("error.txt"))
    assert len(errors) == 1 and "PluginError: perception backend" in errors[0].read_text()
    assert "infer raised RuntimeError" in (out / "summary.md").read_text()


@pytest.mark.parametrize("spec", ["examples.stereo_bm:build", "examples/stereo_bm.py:build"])
def test_python_m_simnav_from_the_repository_root_runs_the_example(tmp_path, spec):
    result = simnav(["trial", "--world", WORLD, "--out", str(tmp_path / "t"), *sets(f"perception.backend={spec}")],
                    ROOT)
    assert result.returncode == 0, result.stderr
    assert f"perception {spec}" in result.stdout


def test_tuning_searches_a_plugins_own_options(tmp_path):
    pytest.importorskip("optuna", reason="the tune extra is not installed")
    tune = {"name": "bm-tune", "set": [*TINY, f"perception.backend={ROOT / 'examples' / 'stereo_bm.py'}:build"],
            "params": {"perception.options.block_size": {"type": "categorical", "choices": [9, 21]}},
            "worlds": [WORLD], "seeds": [0], "trials": 2, "sampler": "random", "seed": 0}
    (tmp_path / "tune.yaml").write_text(yaml.safe_dump(tune))
    out = tmp_path / "study"
    result = simnav(["tune", str(tmp_path / "tune.yaml"), "--out", str(out), "--no-progress"], tmp_path)
    assert result.returncode == 0, result.stderr
    assert "2 trials run now, 2 in the study" in result.stdout
    sizes = {yaml.safe_load(p.read_text())["perception"]["options"]["block_size"] for p in out.rglob("config.yaml")}
    assert sizes <= {9, 21} and sizes
