"""tmgym._borrow: the reference-count-free model views give the same numbers as the owned model."""

from collections import namedtuple

import numpy as np
import pytest
from numba import njit, typeof

from tmgym._borrow import StackRef, _borrowed_type, borrowed
from tmgym.bodies import Ellipsoid
from tmgym.bodies import kernel as K
from tmgym.bodies.embedded import embedded_irregular

Inner = namedtuple("Inner", "scale values")
Outer = namedtuple("Outer", "offset inner table")
Pair = namedtuple("Pair", "left right")  # members of one type: numba's NamedUniTuple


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
def _inner_sum(inner):  # not inlined: the caller passes what it has, a table by value or a StackRef
    return inner.scale * inner.values.sum() + inner.values[-1]


@njit(cache=False)
def _pair_sum(pair):
    return pair.left.sum() - pair.right[0]


@njit(cache=False)
def _passed(t, u):
    b = borrowed(t)
    c = borrowed(u)
    return _inner_sum(b.inner), _inner_sum(t.inner), _pair_sum(c.table), _pair_sum(u.table)


def test_inner_tables_become_stack_references_with_the_same_values():
    t = Outer(0.5, Inner(3.0, np.arange(5.0)), np.arange(12.0).reshape(3, 4))
    u = Outer(1.0, 2.0, Pair(np.arange(4.0), np.arange(2.0, 6.0)))
    for value, inner in ((t, 1), (u, 2)):
        ty = _borrowed_type(typeof(value), True)
        assert type(ty) is type(typeof(value)) and ty.instance_class is Outer  # the argument stays a tuple
        assert isinstance(ty.types[inner], StackRef)  # its inner table is one pointer
    by_ref, by_value, pair_ref, pair_value = _passed(t, u)
    assert by_ref == by_value == 3.0 * 10.0 + 4.0
    assert pair_ref == pair_value == 6.0 - 2.0


@njit(cache=False)
def _gravity(m, pts):
    out = np.empty((pts.shape[0], 3))
    for i in range(pts.shape[0]):
        gx, gy, gz = K.gravity(m, pts[i, 0], pts[i, 1], pts[i, 2])
        out[i, 0] = gx
        out[i, 1] = gy
        out[i, 2] = gz
    return out


@pytest.mark.slow  # compiles both bodies' gravity kernels a second time, unborrowed (~70 s on 2 cores)
def test_body_kernels_agree_bit_for_bit():
    rng = np.random.default_rng(3)
    for body in (Ellipsoid.nominal(), embedded_irregular()):
        pts = rng.normal(size=(50, 3)) * 2.0 * body.bounding_radius
        owned = _gravity(body.kernel_model(), pts)
        assert np.all(np.isfinite(owned))
        assert np.array_equal(body.acceleration(pts), owned)  # the library's fill loop borrows (tables by pointer)
