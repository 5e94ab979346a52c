"""pytest configuration: fixtures only (shared helpers live in ``_helpers.py``)."""

import numpy as np
import pytest


@pytest.fixture
def rng():
    """The suite's fixed random generator."""
    return np.random.default_rng(20240611)
