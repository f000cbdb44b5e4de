import json
import math

from simnav.io import finite_json


def test_non_finite_figures_are_written_as_null_in_strict_json():
    metrics = {"min_clearance_m": math.inf, "mean": 1.5, "per_level": [0.5, math.nan], "nested": {"x": -math.inf}}
    text = json.dumps(finite_json(metrics), allow_nan=False)  # raises on inf/nan
    assert json.loads(text) == {"min_clearance_m": None, "mean": 1.5, "per_level": [0.5, None],
                                "nested": {"x": None}}
