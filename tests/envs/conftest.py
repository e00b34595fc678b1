"""Shared fixtures of the environment tests: small, fast variants of the nominal environment."""

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHAPES = REPO.parent / "shared" / "shapes"


def shape_file(name: str) -> Path:
    """A real shape model from ../shared/shapes: skip when absent, but fail under CI."""
    path = SHAPES / name
    if not path.exists():
        if os.environ.get("CI"):
            pytest.fail(f"shape model {path} is missing (CI is set, so this cannot be skipped)")
        pytest.skip(f"shape model {path} not available")
    return path


@pytest.fixture
def fixed_site():
    """Nominal body, one site at (lat 0, lon 45), no noise: deterministic releases."""
    return {"sites": {"kind": "fixed", "lat_deg": 0.0, "lon_deg": 45.0}, "noise": {"distribution": "none"}}
