"""Shared by the body tests: real shape models (tests/shape_models.py: ``$TMGYM_SHAPES_DIR``, else ../shared/shapes
beside the checkout), optional oracles."""

import importlib
import os

import pytest
from shape_models import SHAPES, shape_model  # noqa: F401  (SHAPES: for the tests that import it from here)


shape = shape_model  # a real shape model: fail under CI, skip elsewhere, when it is missing


def oracle(module: str):
    """An optional oracle package (the test extra): required under CI (a missing one fails), skipped elsewhere."""
    if os.environ.get("CI"):
        try:
            return importlib.import_module(module)
        except ImportError as exc:
            pytest.fail(f"oracle package {module!r} is missing ({exc}); CI is set, so this test may not be skipped: "
                        "install the test extra (pip install -e '.[test]')")
    return pytest.importorskip(module)
