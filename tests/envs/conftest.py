"""Shared fixtures of the environment tests: small, fast variants of the nominal environment."""

import pytest

from env_helpers import _assert_same


@pytest.fixture
def fixed_site():
    """Nominal body, one site at (lat 0, lon 45), no noise: deterministic releases."""
    return {"sites": {"kind": "fixed", "lat_deg": 0.0, "lon_deg": 45.0}, "noise": {"distribution": "none"}}


@pytest.fixture
def assert_same():
    return _assert_same
