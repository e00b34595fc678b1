"""Shared by the body tests: real shape models from ../shared/shapes beside the checkout."""

import os
from pathlib import Path

import pytest

SHAPES = Path(__file__).resolve().parents[2].parent / "shared" / "shapes"


def shape(name: str) -> Path:
    """A real shape model: fail under CI, skip elsewhere, when it is missing."""
    p = SHAPES / name
    if not p.is_file():
        if os.environ.get("CI"):
            pytest.fail(f"shape model {p} is missing (CI is set, so this test may not be skipped)")
        pytest.skip(f"shape model {p} not available")
    return p
