import pytest
from trial_worlds import FAST

from simnav.config import load_config


@pytest.fixture
def fast_config():
    def make(*overrides):
        return load_config(overrides=FAST + list(overrides))
    return make
