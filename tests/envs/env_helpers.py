"""Helpers of the environment tests (a uniquely named module, importable from every test file here)."""

from pathlib import Path

import numpy as np
from shape_models import shape_model

REPO = Path(__file__).resolve().parents[2]


shape_file = shape_model  # a real shape model: fail under CI, skip elsewhere, when it is missing


def _assert_same(a, b, where="data"):
    """Exact recursive equality of env outputs, with NaN equal to NaN and dtypes and types compared."""
    assert type(a) is type(b), f"{where}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, dict):
        assert a.keys() == b.keys(), f"{where}: keys differ: {set(a) ^ set(b)}"
        for k in a:
            _assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), f"{where}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, f"{where}: {a.dtype}{a.shape} != {b.dtype}{b.shape}"
        if a.dtype == object:
            for i, (x, y) in enumerate(zip(a, b)):
                _assert_same(x, y, f"{where}[{i}]")
        else:
            np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, (float, np.floating)) and np.isnan(a):
        assert np.isnan(b), f"{where}: nan != {b}"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"
