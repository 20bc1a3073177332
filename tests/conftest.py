import numpy as np
import pytest

pytest_plugins = ["pytester"]  # the arch fixture is tested on a small suite of its own


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


# tests/data holds files for the tests (a fake installed plugin, among others), not tests:
# collecting it for doctests would put the fake plugin on sys.path for every later test
collect_ignore = ["data"]
