"""Fixtures shared by the whole suite."""

import os
from pathlib import Path

import pytest

SHAPES = Path(__file__).resolve().parents[1].parent / "shared" / "shapes"


@pytest.fixture(scope="session")
def shape_model():
    """``shape_model(name)``: the path of a real shape model in ../shared/shapes beside the checkout; a missing
    file skips the test, except under CI, where it fails it."""
    def find(name: str) -> Path:
        p = SHAPES / name
        if not p.is_file():
            if os.environ.get("CI"):
                pytest.fail(f"shape model {p} is missing (CI is set, so this test may not be skipped)")
            pytest.skip(f"shape model {p} not available")
        return p
    return find


@pytest.fixture(scope="session")
def shipped_embedded_field():
    """The shipped irregular body with the shipped precomputed field: ``embedded_irregular(field="grid")``, every
    FieldGridSpec option at its default (R/64), built once per session.

    It goes through the ordinary disk cache (``$TMGYM_CACHE_DIR``, else ``~/.cache/tmgym``), the same file
    ``configs/envs/embedded_irregular.yaml`` loads: a fresh machine builds it once (~1 minute on 2 cores), every
    later run and every test that asks for this fixture reads it back.
    """
    from tmgym.bodies import embedded_irregular

    return embedded_irregular(field="grid")
