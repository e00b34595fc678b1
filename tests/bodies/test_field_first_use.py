"""A process that builds a precomputed field uses it (issue #17's fresh-cache runs; issue #16 point 1).

The build evaluates the body's direct field through its kernel model; before the fix that grid-less model stayed
cached on the body, so the building process ran the direct sum (bit-identical to field="direct") and only a later
process, loading the grid from the disk cache, used the grid. The oracle here is that later process's body: one
loaded from the cache the build has just written.
"""

import numpy as np

from tmgym.bodies import embedded_irregular
from tmgym.sim import simulate

#: a coarse field of the small embedded body (builds in seconds), as tests/sim/test_properties.py uses
COARSE = dict(far_margin=0.5, max_height=200.0, near_radius=70.0, spacing=26.5, verify_points=1500)


def test_a_process_that_builds_a_field_uses_it(tmp_path, monkeypatch):
    monkeypatch.setenv("TMGYM_CACHE_DIR", str(tmp_path))
    built = embedded_irregular(subdivisions=2, field="grid", grid=COARSE)
    assert list((tmp_path / "field").glob("*.npz")), "the build writes the cache"
    loaded = embedded_irregular(subdivisions=2, field="grid", grid=COARSE)
    direct = embedded_irregular(subdivisions=2)
    assert len(built.kernel_model().poly.grid_h) > 0
    rng = np.random.default_rng(5)
    u = rng.normal(size=(200, 3))
    pts = u / np.linalg.norm(u, axis=1, keepdims=True) * 1.2 * direct.bounding_radius
    np.testing.assert_array_equal(built.acceleration(pts), loaded.acceleration(pts))
    assert not np.array_equal(built.acceleration(pts), direct.acceleration(pts))  # the grid, not the direct sum
    start = pts[0]
    a, b = (simulate(body, start, -0.05 * start / np.linalg.norm(start), restitution=0.3) for body in (built, loaded))
    assert a.status == b.status and a.n_impacts == b.n_impacts
    np.testing.assert_array_equal(a.final_position, b.final_position)
    np.testing.assert_array_equal(a.settling_time, b.settling_time)
