"""Sweeps of tiny trials on the local pool and on a real local Ray instance; resume and failure handling."""

import csv
import dataclasses
import json
import os
import signal
import sys
from pathlib import Path

import pytest
import yaml

from simnav import cli
from simnav.errors import ConfigError, ExecutorError
from simnav.experiments import executors
from simnav.experiments import jobs as jobs_module
from simnav.experiments import sweep as sweep_module
from simnav.experiments.jobs import sweep_jobs
from simnav.experiments.rows import TrialRow
from simnav.experiments.specs import load_sweep
from simnav.experiments.sweep import run_sweep
from simnav.resources import configs_dir

TINY = configs_dir() / "sweeps" / "tiny.yaml"
# Fields that measure the wall clock of this machine; everything else must match across executors.
WALL_CLOCK = {"perception_ms", "planner_ms", "mapping_ms", "render_ms", "physics_ms_per_tick", "wall_time_s",
              "real_time_factor"}


def trial_metrics(out: Path) -> dict[str, dict]:
    return {str(p.parent.relative_to(out)): json.loads(p.read_text()) for p in sorted(out.rglob("metrics.json"))}


def summary_rows(out: Path) -> list[dict]:
    with open(out / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_tiny_sweep_on_the_local_pool_and_on_ray_gives_identical_metrics(tmp_path):
    ray = pytest.importorskip("ray", reason="the ray extra is not installed")
    spec = load_sweep(TINY)
    local = run_sweep(spec, tmp_path / "local", workers=2, progress=False)
    on_ray = run_sweep(spec, tmp_path / "ray", workers=2, progress=False, executor="ray")
    assert local.ran == on_ray.ran == 4
    assert not ray.is_initialized()  # the instance the sweep started is shut down again
    a, b = trial_metrics(tmp_path / "local"), trial_metrics(tmp_path / "ray")
    assert sorted(a) == sorted(b) and len(a) == 4
    for key in a:
        assert a[key]["outcome"] != "error", a[key]["message"]
        assert {k: v for k, v in a[key].items() if k not in WALL_CLOCK} == \
               {k: v for k, v in b[key].items() if k not in WALL_CLOCK}, key
    assert any(m["path_length_m"] > 0.3 for m in a.values())  # the robot drives, so the comparison means something
    for out in (tmp_path / "local", tmp_path / "ray"):
        assert len(summary_rows(out)) == 4
        assert (out / "summary.md").is_file() and (out / "compute_vs_safety.png").is_file()


def test_a_failing_trial_is_reported_and_the_others_finish(tmp_path, monkeypatch):
    import simnav.trials.runner as runner

    spec = dataclasses.replace(load_sweep(TINY), seeds=(0,))
    real_run_trial = runner.run_trial

    def flaky(world, cfg, out_dir, **kwargs):
        if cfg.early_exit.policy == "hysteresis":
            raise RuntimeError("injected failure")
        return real_run_trial(world, cfg, out_dir, **kwargs)

    monkeypatch.setattr(runner, "run_trial", flaky)
    result = run_sweep(spec, tmp_path, workers=1, progress=False)
    by_config = {r.config_id: r for r in result.rows}
    assert by_config["policy-hysteresis"].outcome == "failed"
    assert "injected failure" in by_config["policy-hysteresis"].message
    assert by_config["policy-always-full"].outcome != "failed"
    assert "injected failure" in (tmp_path / "summary.md").read_text()
    assert "RuntimeError" in (tmp_path / "policy-hysteresis" / "random-cluttered-2" / "seed0" / "error.txt").read_text()

    monkeypatch.setattr(runner, "run_trial", real_run_trial)
    again = run_sweep(spec, tmp_path, workers=1, progress=False)
    assert again.ran == 1 and all(r.outcome != "failed" for r in again.rows)  # only the failed one reruns


def test_ray_executor_without_ray_says_which_extra_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    code = cli.run(["sweep", str(TINY), "--executor", "ray", "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "pip install 'simnav[ray]'" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("address", ["127.0.0.1:1", "auto"])
def test_an_unreachable_ray_cluster_is_a_clear_error_and_nothing_is_written(tmp_path, capsys, address):
    pytest.importorskip("ray", reason="the ray extra is not installed")
    if address == "auto" and (os.environ.get("RAY_ADDRESS") or Path("/tmp/ray/ray_current_cluster").exists()):
        pytest.skip("a Ray cluster runs on this machine")
    code = cli.run(["sweep", str(TINY), "--executor", "ray", "--address", address, "--out",
                    str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and f"cannot reach a Ray cluster at '{address}'" in err
    assert not (tmp_path / "out").exists()


def test_a_bad_grid_key_is_refused_before_any_trial_runs(tmp_path, monkeypatch):
    spec = dataclasses.replace(load_sweep(TINY), grid={"early_exit.no_such_key": (1, 2)})
    monkeypatch.setattr(sweep_module, "run_job", lambda job: pytest.fail("a trial ran"))
    with pytest.raises(ConfigError, match="no_such_key"):
        run_sweep(spec, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_trials_side_by_side_get_their_share_of_the_cores_unless_the_sweep_sets_it(tmp_path, monkeypatch):
    ran = []
    monkeypatch.setattr(executors, "available_cores", lambda: 8)
    monkeypatch.setattr(sweep_module, "run_job",
                        lambda job: ran.append(job) or TrialRow.failed(job.config_id, job.world, job.seed, "not run"))
    # The pool, run in this process: the stand-in run_job above does not pickle into a worker.
    monkeypatch.setattr(executors, "run_tasks", lambda fn, jobs, workers, **options: map(fn, jobs))
    monkeypatch.setattr("simnav.experiments.summary.write_summary", lambda rows, out, name: None)
    run_sweep(load_sweep(TINY), tmp_path / "pool", workers=4, progress=False)
    assert ran and all(job.config().perception.threads == 2 for job in ran)  # 8 cores / 4 workers
    spec = dataclasses.replace(load_sweep(TINY), set=(*load_sweep(TINY).set, "perception.threads=3"))
    ran.clear()
    run_sweep(spec, tmp_path / "explicit", workers=4, progress=False)
    assert ran and all(job.config().perception.threads == 3 for job in ran)


def killed_on_job_one(job: int) -> int:
    """A stand-in for run_job whose process dies on job 1, as one killed or crashed inside pybullet does."""
    if job == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return job


def test_a_trial_process_that_dies_stops_the_sweep_with_one_error_line():
    # multiprocessing.Pool.imap_unordered waited forever for the dead worker's result.
    with pytest.raises(ExecutorError, match=r"^worker simnav-sweep-\d died \(exit code -9\) while it ran a trial; the "
                                            r"trials finished so far are kept: rerun the same command to resume$"):
        list(executors.LocalExecutor(2).imap_unordered(killed_on_job_one, [0, 1, 2]))


def test_resuming_into_trials_made_with_another_configuration_is_refused(tmp_path):
    from simnav.config import save_config

    spec = load_sweep(TINY)
    job = sweep_jobs(spec, tmp_path)[0]
    folder = Path(job.out_dir)
    folder.mkdir(parents=True)
    # A finished trial of this sweep, run with 2 perception threads: a resume with another worker count is fine.
    save_config(dataclasses.replace(job, threads=2).config(), folder / "config.yaml")
    (folder / "metrics.json").write_text(json.dumps({"outcome": "timeout"}))
    jobs_module.check_finished_trials(spec, sweep_jobs(spec, tmp_path))
    # Nor is rendering the right eye in a second process: the same images, only faster.
    saved = yaml.safe_load((folder / "config.yaml").read_text())
    saved["camera"]["parallel_eyes"] = True
    (folder / "config.yaml").write_text(yaml.safe_dump(saved))
    jobs_module.check_finished_trials(spec, sweep_jobs(spec, tmp_path))
    # A setting simnav gained after the trial ran (absent from its config.yaml) is not a difference either.
    del saved["early_exit"]["max_skip_ticks"]
    (folder / "config.yaml").write_text(yaml.safe_dump(saved))
    jobs_module.check_finished_trials(spec, sweep_jobs(spec, tmp_path))
    # Saved by a simnav from before keys were renamed (and the footprint became the robot's outline): the same run.
    saved["dwa"]["max_vel_x"] = saved["dwa"].pop("max_v_mps")
    saved["dwa"]["acc_lim_x"] = saved["robot"].pop("max_acc_mps2")
    saved["costmap"]["footprint_length_m"] = 0.51
    (folder / "config.yaml").write_text(yaml.safe_dump(saved))
    jobs_module.check_finished_trials(spec, sweep_jobs(spec, tmp_path))
    # ... but an outline that is no longer expressible makes the trial another configuration.
    saved["costmap"]["footprint_length_m"] = 0.60
    (folder / "config.yaml").write_text(yaml.safe_dump(saved))
    with pytest.raises(ConfigError, match=r"footprint_length_m is no longer a setting \(0\.6 here\)"):
        jobs_module.check_finished_trials(spec, sweep_jobs(spec, tmp_path))
    saved["costmap"]["footprint_length_m"] = 0.51
    (folder / "config.yaml").write_text(yaml.safe_dump(saved))
    # The sweep file was edited since: the finished trial does not match any more.
    edited = dataclasses.replace(spec, set=(*spec.set, "trial.latency_fixed_s=0.1"))
    with pytest.raises(ConfigError, match=r"1 finished trial.*trial\.latency_fixed_s \(0\.05 there, 0\.1 now\)"):
        run_sweep(edited, tmp_path, progress=False)
    assert not (tmp_path / "sweep.json").exists()  # refused before anything was written


@pytest.mark.parametrize("name", ["a/b", "..", "a\\b"])  # ../../x through the CLI: test_bad_inputs.py
def test_a_sweep_name_that_is_a_path_is_refused(tmp_path, name):
    spec = yaml.safe_load(TINY.read_text())
    spec["name"] = name
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(spec))
    with pytest.raises(ConfigError, match="must be a plain folder name"):
        load_sweep(path)
