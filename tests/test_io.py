import json
import math

from simnav.io import finite_json


def test_non_finite_figures_are_written_as_null_in_strict_json():
    metrics = {"min_clearance_m": math.inf, "mean": 1.5, "per_level": [0.5, math.nan], "nested": {"x": -math.inf}}
    text = json.dumps(finite_json(metrics), allow_nan=False)  # raises on inf/nan
    assert json.loads(text) == {"min_clearance_m": None, "mean": 1.5, "per_level": [0.5, None],
                                "nested": {"x": None}}


def test_outputs_get_the_permissions_of_the_users_umask(tmp_path):
    import os

    from simnav.io import atomic_output_dir, atomic_write_bytes

    old = os.umask(0o022)
    try:
        atomic_write_bytes(tmp_path / "a.json", b"{}")
        with atomic_output_dir(tmp_path / "run") as staging:
            (staging / "x.txt").write_text("x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "run").stat().st_mode & 0o777 == 0o755
