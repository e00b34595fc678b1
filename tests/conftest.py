"""Fixtures shared by the whole suite."""

import pytest
from shape_models import shape_model as find_shape_model


@pytest.fixture(scope="session")
def shape_model():
    """``shape_model(name)``: a real shape model's path (see tests/shape_models.py)."""
    return find_shape_model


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
