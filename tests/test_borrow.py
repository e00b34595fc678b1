"""tmgym._borrow: the reference-count-free model views give the same numbers as the owned model."""

from collections import namedtuple

import numpy as np
from numba import njit

from tmgym._borrow import borrowed
from tmgym.bodies import Ellipsoid
from tmgym.bodies import kernel as K
from tmgym.bodies.embedded import embedded_irregular

Inner = namedtuple("Inner", "scale values")
Outer = namedtuple("Outer", "offset inner table")


@njit(cache=False)
def _sums(t):
    b = borrowed(t)
    return (b.offset + b.inner.scale * b.inner.values.sum() + b.table[1, 2],
            t.offset + t.inner.scale * t.inner.values.sum() + t.table[1, 2])


def test_nested_namedtuple_keeps_every_value():
    t = Outer(0.5, Inner(3.0, np.arange(5.0)), np.arange(12.0).reshape(3, 4))
    got, ref = _sums(t)
    assert got == ref == 0.5 + 3.0 * 10.0 + 6.0


@njit(cache=False)
def _gravity(model, pts, borrow):
    m = borrowed(model) if borrow else model
    out = np.empty((pts.shape[0], 3))
    for i in range(pts.shape[0]):
        gx, gy, gz = K.gravity(m, pts[i, 0], pts[i, 1], pts[i, 2])
        out[i, 0] = gx
        out[i, 1] = gy
        out[i, 2] = gz
    return out


def test_body_kernels_agree_bit_for_bit():
    rng = np.random.default_rng(3)
    for body in (Ellipsoid.nominal(), embedded_irregular()):
        pts = rng.normal(size=(50, 3)) * 2.0 * body.bounding_radius
        owned = _gravity(body.kernel_model(), pts, False)
        assert np.all(np.isfinite(owned))
        assert np.array_equal(_gravity(body.kernel_model(), pts, True), owned)
        assert np.array_equal(body.acceleration(pts), owned)  # the library's fill loop borrows too
