import json
import math
import os
import subprocess
import sys

import pytest

from simnav.errors import ConfigError
from simnav.io import check_replaceable, finite_json, remove_leftovers, replaced_output_dir


def test_non_finite_figures_are_written_as_null_in_strict_json():
    metrics = {"min_clearance_m": math.inf, "mean": 1.5, "per_level": [0.5, math.nan], "nested": {"x": -math.inf}}
    text = json.dumps(finite_json(metrics), allow_nan=False)  # raises on inf/nan
    assert json.loads(text) == {"min_clearance_m": None, "mean": 1.5, "per_level": [0.5, None],
                                "nested": {"x": None}}


def test_outputs_get_the_permissions_of_the_users_umask(tmp_path):
    import os

    from simnav.io import atomic_write_bytes, replaced_output_dir

    old = os.umask(0o022)
    try:
        atomic_write_bytes(tmp_path / "a.json", b"{}")
        with replaced_output_dir(tmp_path / "run") as staging:
            (staging / "x.txt").write_text("x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "run").stat().st_mode & 0o777 == 0o755


def test_a_replaced_folder_holds_one_run_and_a_failed_run_leaves_the_earlier_one(tmp_path):
    out = tmp_path / "run"
    with replaced_output_dir(out) as staging:
        (staging / "a.txt").write_text("first")
        (staging / "b.txt").write_text("first")
    with pytest.raises(RuntimeError), replaced_output_dir(out) as staging:
        (staging / "a.txt").write_text("second")
        raise RuntimeError("interrupted")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert (out / "a.txt").read_text() == "first"
    with replaced_output_dir(out) as staging:
        (staging / "a.txt").write_text("third")
    assert sorted(p.name for p in out.iterdir()) == ["a.txt"]  # nothing of the first run is left


def dead_pid() -> int:
    """The id of a process that has ended."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_leftovers_of_killed_runs_are_removed_and_a_run_killed_mid_swap_is_restored(tmp_path):
    dead = dead_pid()
    out = tmp_path / "run"
    (tmp_path / f".run.tmp-{dead}-abc").mkdir()                 # killed while writing
    parked = tmp_path / f".run.old-{dead}-def" / "run"          # killed between the two renames
    parked.mkdir(parents=True)
    (parked / "metrics.json").write_text("{}")
    live = tmp_path / f".run.tmp-{os.getpid()}-ghi"              # a run still going
    live.mkdir()
    other = tmp_path / f".run2.tmp-{dead}-jkl"                   # another folder's
    other.mkdir()
    remove_leftovers(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["run", live.name, other.name])
    assert (out / "metrics.json").read_text() == "{}"


def test_only_a_folder_of_the_same_kind_of_run_is_replaced(tmp_path):
    out = tmp_path / "results"
    out.mkdir()
    (out / "results.md").write_text("x")
    check_replaceable(out, ("results.md", "results.json"), "evaluation")
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="holds 'notes.txt', which an evaluation does not write"):
        check_replaceable(out, ("results.md", "results.json"), "evaluation")
