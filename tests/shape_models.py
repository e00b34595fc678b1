"""Where the tests find real shape models: :func:`tmgym.paths.shapes_dir` (``$TMGYM_SHAPES_DIR``, else
../shared/shapes beside the checkout; never committed)."""

import os
from pathlib import Path

import pytest

from tmgym.paths import shapes_dir

SHAPES = shapes_dir()


def shape_model(name: str) -> Path:
    """The path of shape model ``name``; a missing file skips the test, except under CI, where it fails it."""
    p = SHAPES / name
    if not p.is_file():
        if os.environ.get("CI"):
            pytest.fail(f"shape model {p} is missing (CI is set, so this test may not be skipped)")
        pytest.skip(f"shape model {p} not available")
    return p
