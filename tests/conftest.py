"""Fixtures shared across test packages."""

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """configs/data/tiny.yaml generated once per session (8 samples, one worker); copy it before changing it."""
    from simnav.config import SimnavConfig, load_config
    from simnav.data import generate_dataset
    from simnav.resources import configs_dir

    root = tmp_path_factory.mktemp("tiny-dataset") / "ds"
    report = generate_dataset(load_config(SimnavConfig, [configs_dir() / "data" / "tiny.yaml"]), root, workers=1)
    assert report.generated == 8 and report.num_samples == 8
    return root
