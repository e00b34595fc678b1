"""The precomputed near-body field: agreement with the direct sum, conservation, coverage, cache."""

import numpy as np
import pytest
from numba import njit

from tmgym.bodies import FieldGridSpec, embedded_irregular
from tmgym.bodies import _polyhedron_arrays as pa
from tmgym.bodies import _polyhedron_direct as pd
from tmgym.bodies import _polyhedron_grid as pg
from tmgym.bodies import _polyhedron_node_data as pn
from tmgym.bodies.field_grid import (cache_dir, cache_key, exterior_field, load_or_build, measure_error, plan_levels,
                                     sample_flight_points)
from tmgym.bodies.kernel import PolyhedronModel, gravity_on, surface_function_many, surface_normal_many

import polyhedron_jets as jets  # tests/bodies/polyhedron_jets.py

# A coarse grid on a coarse mesh keeps the build to seconds for the structural tests; the accuracy is asserted on
# the shipped default field of the shipped body (the session fixture ``shipped_embedded_field``), at the figures
# the README and docs/benchmarks.md state.
COARSE = dict(spacing=26.5, near_radius=70.0, max_height=200.0, verify_points=1500, far_margin=0.5)  # two levels
SMOOTH = dict(COARSE, near_radius=0.0)  # the smooth field: no exact near terms

#: README, "Shape models": the default field's max relative error of g "at 20,000 random points where a marker
#: flies" (Castalia 7.2e-5, the embedded body 6.3e-5; docs/benchmarks.md, 2026-12-17 and issue #17 sections).
README_G_ERROR = 7e-5
#: docs/benchmarks.md, 2026-12-17: the same on the neighbouring cell a step's stages may use (Castalia 7.7e-5) ...
DOC_NEIGHBOUR_G_ERROR = 7.7e-5
#: ... and of the potential (Castalia 1.6e-6).
DOC_U_ERROR = 1.6e-6


@pytest.fixture(scope="module")
def body():
    return embedded_irregular(subdivisions=2)


@pytest.fixture(scope="module")
def cache_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("cache")
    mp = pytest.MonkeyPatch()
    mp.setenv("TMGYM_CACHE_DIR", str(root))
    yield root
    mp.undo()


@pytest.fixture(scope="module")
def grid(body, cache_root):
    return load_or_build(body, FieldGridSpec(**COARSE))


@pytest.fixture(scope="module")
def gridded(body, grid, cache_root):
    return body.with_field("grid", **COARSE)  # read back from the cache the grid fixture wrote


@pytest.fixture(scope="module")
def smooth(body, cache_root):
    return body.with_field("grid", **SMOOTH)


@pytest.fixture(scope="module")
def shipped(shipped_embedded_field):
    """(the shipped body on the direct sum, the same body on its shipped default field)."""
    return shipped_embedded_field.with_field("direct"), shipped_embedded_field


def test_the_shipped_default_field_has_the_documented_error(shipped):
    """The README's figure, at 20,000 independent random flight points (seed 777, as in docs/benchmarks.md),
    through the Body interface the simulator's callers use, against the direct sum; and the continuation below
    the surface, the neighbouring cell and the potential at their documented figures."""
    body, gridded = shipped
    grid = gridded.field_grid
    assert grid.spec == FieldGridSpec().resolved(body) and grid.spec.spacing == body.mean_radius / 64
    assert grid.errors["g_rel_max"] <= README_G_ERROR  # what the build measured (and reports) itself
    pts = sample_flight_points(body, 20_000, grid.spec.max_height, grid.spec.inner_depth, seed=777)
    outside = body.surface_function(pts) > 0.0
    _, g_direct = body.direct_field(pts[outside])
    g_grid = gridded.acceleration(pts[outside])
    err = np.linalg.norm(g_grid - g_direct, axis=1) / np.linalg.norm(g_direct, axis=1)
    assert outside.sum() > 15_000 and err.max() <= README_G_ERROR and np.median(err) < 1e-5
    fresh = measure_error(body, grid, 0, points=pts[::4])  # below the surface, the neighbouring cell, U
    assert fresh["covered_fraction"] > 0.99
    assert fresh["g_rel_max_inside"] <= README_G_ERROR
    assert fresh["g_rel_max_outside_neighbour"] <= DOC_NEIGHBOUR_G_ERROR
    assert fresh["u_rel_max"] <= DOC_U_ERROR


def test_the_reported_error_is_the_error(body, grid, gridded):
    """What a build reports in ``errors`` (and a user reads) is the direct sum's disagreement at its own sample."""
    spec = grid.spec
    pts = sample_flight_points(body, spec.verify_points, spec.max_height, spec.inner_depth)  # the build's sample
    assert measure_error(body, grid, 0, points=pts) == grid.errors
    attached = grid.attach(body.arrays)
    covered = np.array([pg.grid_cell(attached, *x)[0] >= 0 for x in pts])
    outside = covered & (body.surface_function(pts) > 0.0)
    _, g_direct = body.direct_field(pts[outside])
    err = np.linalg.norm(gridded.acceleration(pts[outside]) - g_direct, axis=1) / np.linalg.norm(g_direct, axis=1)
    assert err.max() == pytest.approx(grid.errors["g_rel_max_outside"], rel=1e-12)
    assert grid.errors["covered_fraction"] == pytest.approx(covered.mean(), abs=1e-12)


def test_a_piece_of_the_field_is_its_cell_within_a_margin(shipped):
    """grid_field_on(piece of x) is exactly grid_field at x; on a neighbouring cell within PIECE_MARGIN it is that
    cell's formula (a different value, as accurate: checked against the direct sum at the documented figure);
    beyond the margin it is the point's own cell again."""
    body, gridded = shipped
    p = gridded.kernel_model().poly
    h = float(p.grid_h[0])
    rng = np.random.default_rng(17)
    pts = sample_flight_points(body, 400, 30.0, 1.0, seed=23)
    bound = DOC_NEIGHBOUR_G_ERROR
    _, g_direct = body.direct_field(pts)
    shifted = 0
    for x, gd in zip(pts, g_direct):
        own = pg.grid_field(p, *x)
        assert pg.grid_field_on(p, pg.grid_piece(p, *x), *x) == own
        q = x + rng.uniform(-1.0, 1.0, 3) * pg.PIECE_MARGIN * h
        piece_q = pg.grid_piece(p, *q)
        on_q = pg.grid_field_on(p, piece_q, *x)
        if piece_q != pg.grid_piece(p, *x) and body.surface_function(x) > 0.0:
            shifted += 1
            assert on_q != own
            assert np.linalg.norm(np.array(on_q[2:]) - gd) < bound * np.linalg.norm(gd)
        far = pg.grid_piece(p, *(x + [3.0 * h, 0.0, 0.0]))
        assert pg.grid_field_on(p, far, *x) == own
    assert shifted > 20


def test_a_trial_stage_below_the_grid_continues_its_piece(body, gridded):
    """A step that crosses the surface can put a trial stage below the grid's inner band: it gets the formula of
    the step's piece continued (cheap), not the direct sum; a point beyond the grid outside the body still gets
    no grid value (the caller then takes the direct sum)."""
    p = gridded.kernel_model().poly
    h = float(p.grid_h[0])
    sites, normals = body.surface_point(np.array([0.0, 30.0, -40.0]), np.array([10.0, 120.0, -100.0]))
    checked = 0
    for s, n in zip(sites, normals):
        start = s + 0.5 * n
        piece = pg.grid_piece(p, *start)
        cell, lev, _, _, _ = pg.grid_cell(p, *start)
        assert piece >= 0 and lev == 0
        deep = s - 3.0 * h * n
        assert pg.grid_cell(p, *deep)[0] < 0 and body.surface_function(deep) < 0.0
        ok, u, gx, gy, gz = pg.grid_field_on(p, piece, *deep)
        # the cell's own formula (interpolant plus near terms) at local coordinates outside [0, 1]
        lo = p.grid_origin[0] + h * np.floor((start - p.grid_origin[0]) / h)
        uvw = (deep - lo) / h
        val, hx, hy, hz = pg.hermite_eval(p, cell, h, *uvw)
        has_near = p.cell_edge_ptr[cell + 1] > p.cell_edge_ptr[cell]
        nu, nx, ny, nz = pg.near_terms(p, cell, *deep) if has_near else (0.0, 0.0, 0.0, 0.0)
        k = p.g_rho
        assert ok
        np.testing.assert_allclose([u, gx, gy, gz], [k * (val + nu), k * (hx + nx), k * (hy + ny), k * (hz + nz)],
                                   rtol=1e-9)  # local coordinates computed another way: rounding
        assert not np.allclose([gx, gy, gz], body.direct_field(deep)[1], rtol=1e-6)  # not the direct sum
        checked += 1
    assert checked == 3
    top = pg.grid_piece(p, *(sites[0] + 150.0 * normals[0]))
    assert top >= 0 and not pg.grid_field_on(p, top, *(sites[0] + 400.0 * normals[0]))[0]


def test_grid_levels_cover_the_band_without_gaps(body):
    spec = FieldGridSpec(**COARSE).resolved(body)
    levels = plan_levels(body, spec)
    assert len(levels) >= 2
    assert levels[0].lo < 0.0 and all(lv.lo > 0.0 for lv in levels[1:])  # only level 0 reaches below the surface
    assert levels[-1].hi >= spec.max_height
    for a, b in zip(levels, levels[1:]):
        # a point just above level k's reach lies in a level k+1 cell clear of the surface
        assert a.hi >= b.lo + np.sqrt(3.0) * b.h - 1e-9


def _cells_holding(a, pts):
    """(n_points, n_levels) active-cell index of each level holding each point (-1: none)."""
    out = np.full((len(pts), len(a["grid_h"])), -1)
    for lev, (origin, h, dims) in enumerate(zip(a["grid_origin"], a["grid_h"], a["grid_dims"])):
        f = (pts - origin) / h
        i = np.floor(f).astype(np.int64)
        ok = np.all((i >= 0) & (i < dims), axis=1)
        flat = a["grid_cell_offset"][lev] + (i[ok, 2] * dims[1] + i[ok, 1]) * dims[0] + i[ok, 0]
        out[ok, lev] = a["grid_cell_slot"][flat]
    return out


def test_levels_nest_and_every_flight_point_has_one_cell(body, grid):
    """Each level's planes are level-0 planes, a cell inside an active coarser cell is left to it, so a point of
    the band lies in exactly one active cell, of the coarsest level that may serve it."""
    a = grid.arrays
    h0 = a["grid_h"][0]
    for origin, h in zip(a["grid_origin"][1:], a["grid_h"][1:]):
        shift = (a["grid_origin"][0] - origin) / h0
        np.testing.assert_allclose(shift, np.round(shift), atol=1e-9)
        assert h == pytest.approx(h0 * 2 ** round(np.log2(h / h0)), rel=1e-12)
    spec = grid.spec
    pts = sample_flight_points(body, 4000, 0.8 * spec.max_height, 0.0, seed=5)
    pts = pts[body.surface_function(pts) > 0.0]
    held = _cells_holding(a, pts)
    n_levels = (held >= 0).sum(axis=1)
    assert np.all(n_levels == 1), f"{np.count_nonzero(n_levels != 1)} points in {set(n_levels)} active cells"
    level = np.argmax(held >= 0, axis=1)
    clearance = body.surface_function(pts)
    levels = plan_levels(body, spec)
    for k in range(1, len(levels)):  # a coarser level serves down to its clearance, at most a cell lower
        assert clearance[level == k].min() >= levels[k].lo - 1e-9
        assert clearance[level == k - 1].max() <= levels[k].lo + np.sqrt(3.0) * levels[k].h + 1e-9
    assert np.count_nonzero(level > 0) > 100 and np.count_nonzero(level == 0) > 100


def test_near_terms_only_where_the_cell_reaches_within_near_clearance(body, grid):
    a = grid.arrays
    n_edges = np.diff(a["cell_edge_ptr"])
    n_faces = np.diff(a["cell_face_ptr"])
    dims = a["grid_dims"][0]
    flat = np.flatnonzero(a["grid_cell_slot"][:np.prod(dims)] >= 0)  # level 0's cells, in slot order
    level0 = np.arange(len(n_edges)) < len(flat)
    h0 = a["grid_h"][0]
    idx = np.stack([flat % dims[0], (flat // dims[0]) % dims[1], flat // (dims[0] * dims[1])], axis=1)
    centres = a["grid_origin"][0] + (idx + 0.5) * h0
    low = body.surface_function(centres) - np.sqrt(3.0) / 2.0 * h0  # lower bound of the cell's clearance
    near = n_edges[level0] > 0
    reaches = low < grid.spec.near_clearance
    assert np.array_equal(near, reaches & (n_faces[level0] > 0))
    assert near.any() and (~near & (n_faces[level0] > 0)).any()  # both kinds occur in this grid
    assert not np.any(n_edges[~level0])


def test_grid_field_is_conservative_within_a_cell(body, grid):
    p = grid.attach(body.arrays)
    rng = np.random.default_rng(1)
    pts = sample_flight_points(body, 200, 150.0, 2.0, seed=5)
    h = 1e-3
    checked = 0
    del rng
    for x in pts:
        cell, lev, u, v, w = pg.grid_cell(p, *x)
        if cell < 0 or min(u, v, w, 1 - u, 1 - v, 1 - w) * p.grid_h[lev] < 10 * h:
            continue
        ok, _, gx, gy, gz = pg.grid_field(p, *x)
        fd = [(pg.grid_field(p, *(x + h * e))[1] - pg.grid_field(p, *(x - h * e))[1]) / (2 * h) for e in np.eye(3)]
        assert np.linalg.norm(np.array(fd) - [gx, gy, gz]) < 1e-6 * np.linalg.norm([gx, gy, gz])
        checked += 1
    assert checked > 100


def test_points_outside_the_grid_use_the_direct_sum(body, gridded):
    deep = np.array([[0.0, 0.0, 0.0], [-150.0, 0.0, 0.0]])  # far below the surface: below level 0
    far = np.array([[5000.0, 0.0, 0.0], [0.0, -3000.0, 1000.0]])
    for pts in (deep, far):
        u, g = body.direct_field(pts)
        np.testing.assert_array_equal(gridded.acceleration(pts), g)
        np.testing.assert_array_equal(gridded.potential(pts), u)
    # and the direct formula stays available on a gridded body
    u, g = gridded.direct_field(np.array([300.0, 10.0, 20.0]))
    u0, g0 = body.direct_field(np.array([300.0, 10.0, 20.0]))
    assert u == u0 and np.array_equal(g, g0)


@pytest.mark.parametrize("which", ["gridded", "smooth"])
def test_surface_function_and_normal_with_the_grid(body, which, request):
    gridded = request.getfixturevalue(which)
    cap = float(gridded.field_grid.arrays["sd_cap"])
    assert cap > 20.0
    pts = sample_flight_points(body, 2000, 150.0, 5.0, seed=3)
    sd = body.surface_function(pts)  # exact BVH distance
    np.testing.assert_allclose(gridded.surface_function(pts), np.clip(sd, -cap, cap), rtol=0, atol=1e-12)
    near = np.abs(sd) < cap
    np.testing.assert_array_equal(gridded.normal(pts[near]), body.normal(pts[near]))
    on = body.surface_point(np.array([0.0, 40.0]), np.array([10.0, -120.0]))[0]
    assert np.all(np.abs(gridded.surface_function(on)) < 1e-9)


def test_cache_roundtrip_and_key(body, tmp_path, monkeypatch):
    monkeypatch.setenv("TMGYM_CACHE_DIR", str(tmp_path))
    spec = FieldGridSpec(spacing=60.0, max_height=150.0, verify_points=200)
    g1 = load_or_build(body, spec)
    files = list(cache_dir().glob("*.npz"))
    assert len(files) == 1 and files[0].stem == cache_key(body.mesh_hash, spec.resolved(body))
    g2 = load_or_build(body, spec)
    assert g2.errors == g1.errors
    for k, a in g1.arrays.items():
        np.testing.assert_array_equal(g2.arrays[k], a)
    # another resolution, or another mesh, has another key; the density does not enter it
    assert cache_key(body.mesh_hash, FieldGridSpec(spacing=50.0, max_height=150.0).resolved(body)) != files[0].stem
    other = embedded_irregular(subdivisions=2, mean_radius=200.0)
    assert other.mesh_hash != body.mesh_hash
    heavy = embedded_irregular(subdivisions=2, density=5000.0)
    assert heavy.mesh_hash == body.mesh_hash
    # a damaged file is rebuilt, not trusted
    files[0].write_bytes(b"not a zip")
    g3 = load_or_build(body, spec)
    np.testing.assert_array_equal(g3.arrays["node_data"], g1.arrays["node_data"])


def test_gridded_body_in_the_engine_model(body, gridded):
    m = gridded.kernel_model()
    assert isinstance(m, PolyhedronModel) and m.poly.grid_on == 1 and m.bounding_radius == body.bounding_radius
    pts = sample_flight_points(body, 100, 100.0, 1.0, seed=8)
    np.testing.assert_array_equal(surface_function_many(m, pts), gridded.surface_function(pts))
    np.testing.assert_array_equal(surface_normal_many(m, pts), gridded.normal(pts))


@pytest.mark.parametrize("kw, match", [({"spacing": -1.0}, "spacing"), ({"near_radius": 1.0}, "near_radius"),
                                       ({"near_radius": -1.0}, "near_radius"),
                                       ({"near_radius": 0.0, "distance_cap": 0.0}, "distance_cap"),
                                       ({"distance_cap": 20.0}, "distance_cap"),
                                       ({"far_margin": 0.4}, "far_margin"), ({"far_growth": 2.0}, "far_growth"),
                                       ({"near_clearance": -1.0}, "near_clearance"),
                                       ({"max_height": 0.0}, "max_height"), ({"verify_points": -5}, "verify_points"),
                                       ({"spacing": 1e4}, "spacing")])
def test_bad_grid_options(body, kw, match):
    with pytest.raises(ValueError, match=match):
        FieldGridSpec(**kw).resolved(body)


def test_default_options_keep_the_error_law_and_the_far_clearances_at_any_spacing(body):
    """The error of the exact-term field goes as h_0^3 / near_radius^2, and each coarser level is accurate from a
    clearance set by its own cell size: the defaults must keep both when only the spacing changes."""
    r = body.mean_radius
    default = FieldGridSpec().resolved(body)
    assert default.spacing == r / 64 and default.near_radius == 3.2 * default.spacing and default.far_margin == 0.7
    for divisor in (16, 32, 128):
        spec = FieldGridSpec(spacing=r / divisor).resolved(body)
        assert spec.spacing**3 / spec.near_radius**2 == pytest.approx(default.spacing**3 / default.near_radius**2)
        # a coarser level of a given cell size stands as far from the surface as the default's level of that size
        clearance = {round(lv.h, 6): lv.lo for lv in plan_levels(body, default)[1:]}
        far = [lv for lv in plan_levels(body, spec)[1:] if round(lv.h, 6) in clearance]
        assert far
        for lv in far:  # (at R/128 far_margin sits at its floor 0.5: the levels stand farther, never nearer)
            assert lv.lo == pytest.approx(clearance[round(lv.h, 6)]) if spec.far_margin > 0.5 \
                else lv.lo > clearance[round(lv.h, 6)]
    finest = FieldGridSpec(spacing=r / 1024).resolved(body)  # the floors: a cell half-diagonal, level 1 clear
    assert finest.near_radius == pytest.approx(0.5 * 3**0.5 * finest.spacing) and finest.far_margin == 0.5


SLOTS = [0, 1, 2, 3, 7, 8, 9, 19]  # U, Ux, Uy, Uz, Uxy, Uxz, Uyz, Uxyz in full_field's layout


def test_full_field_derivatives_against_finite_differences(body):
    p = body.arrays._replace(g_rho=1.0)
    out = np.empty(20)

    def full(x):
        jets.full_field(p, *x, out)
        return out.copy()

    h = 1e-3
    for x in (np.array([300.0, 40.0, 20.0]), np.array([-100.0, 50.0, -30.0]), np.array([900.0, -300.0, 200.0])):
        f0 = full(x)
        d = [(full(x + h * e) - full(x - h * e)) / (2 * h) for e in np.eye(3)]
        np.testing.assert_allclose([d[0][0], d[1][0], d[2][0]], f0[1:4], rtol=1e-7)  # grad U
        np.testing.assert_allclose([d[1][1], d[2][1], d[2][2]], f0[[7, 8, 9]], rtol=1e-6, atol=1e-9)  # mixed H
        assert abs(d[2][7] - f0[19]) < 1e-6 * np.abs(f0[10:]).max()  # U_xyz = d/dz U_xy
        inside = round(float(body.winding_number(x)))
        assert abs(f0[4] + f0[5] + f0[6] + 4.0 * np.pi * inside) < 1e-9  # trace of H: -4 pi inside, 0 outside
        pn.full_field8(p, *x, out[:8])
        np.testing.assert_allclose(out[:8], f0[SLOTS], rtol=1e-12, atol=1e-15)


@pytest.mark.slow
def test_term_jets_sum_to_the_full_field_and_match_finite_differences(body):
    p = body.arrays._replace(g_rho=1.0)
    s = jets.make_scratch()
    out = np.empty(20)
    ref = np.empty(20)
    faces = np.arange(len(body.faces))
    edges = np.arange(len(p.edges))
    x = body.surface_point(20.0, 30.0)[0] * 1.01
    jets.terms_jet(p, faces, edges, *x, out, s)
    jets.full_field(p, *x, ref)
    # term by term derivatives are not the Werner-Scheeres sums, but over the closed mesh they agree
    np.testing.assert_allclose(out, ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())
    sub_f = faces[:7]
    sub_e = np.unique(p.face_edges[sub_f])[::2]  # a cell's near edges: some of its near faces' edges

    def jet(y):
        jets.terms_jet(p, sub_f, sub_e, *y, out, s)
        return out.copy()

    j0 = jet(x)
    h = 1e-4
    d = [(jet(x + h * e) - jet(x - h * e)) / (2 * h) for e in np.eye(3)]
    np.testing.assert_allclose([d[0][0], d[1][0], d[2][0]], j0[1:4], rtol=1e-7)
    np.testing.assert_allclose([d[1][1], d[2][1], d[2][2]], j0[[7, 8, 9]], rtol=1e-6)
    assert abs(d[2][7] - j0[19]) < 1e-6 * abs(j0[19]) + 1e-12
    # the 8-slot jets used by the build give the same numbers
    o8 = np.zeros(8)
    for e in sub_e:
        pn.edge_jet8(p, e, *x, o8)
    for f in sub_f:
        pn.face_jet8(p, f, *x, o8)
    np.testing.assert_allclose(o8, j0[SLOTS], rtol=1e-11, atol=1e-14)
    # and near_terms (run time) the same potential and gradient
    face_ptr, edge_ptr = np.array([0, len(sub_f)]), np.array([0, len(sub_e)])
    owns = pg.face_edge_owners(face_ptr, sub_f.astype(np.int32), edge_ptr, sub_e.astype(np.int32), p.face_edges,
                               len(p.edges))
    owned = [p.face_edges[f, k] for f, bits in zip(sub_f, owns) for k in range(3) if bits >> k & 1]
    assert sorted(owned) == sorted(sub_e)  # each listed edge added once, and no other
    q = p._replace(cell_face_ptr=face_ptr, cell_faces=sub_f.astype(np.int32), cell_edge_ptr=edge_ptr,
                   cell_edges=sub_e.astype(np.int32), cell_face_owns=owns)
    np.testing.assert_allclose(pg.near_terms(q, 0, *x), j0[:4], rtol=1e-12)


def test_hermite_cell_reproduces_a_tricubic_exactly():
    h = 2.0
    o = np.array([1.0, -2.0, 0.5])

    def f(x, y, z):  # a tricubic and its Hermite data
        return (x**3 * y**2 * z - 2 * x * y**3 + z**3 * x + y**2 * z**3,
                3 * x**2 * y**2 * z - 2 * y**3 + z**3, 2 * x**3 * y * z - 6 * x * y**2 + 2 * y * z**3,
                x**3 * y**2 + 3 * z**2 * x + 3 * y**2 * z**2, 6 * x**2 * y * z - 6 * y**2, 3 * x**2 * y**2 + 3 * z**2,
                2 * x**3 * y + 6 * y * z**2, 6 * x**2 * y)

    data = [f(*(o + h * np.array([c & 1, (c >> 1) & 1, (c >> 2) & 1]))) for c in range(8)]
    p = pa.empty_polyhedron_arrays()._replace(cell_corners=np.arange(8, dtype=np.int32)[None, :],
                                              node_data=np.array(data, dtype=np.float32))
    rng = np.random.default_rng(0)
    for _ in range(5):
        u = rng.random(3)
        val = np.array(pg.hermite_eval(p, 0, h, *u))
        ex = np.array(f(*(o + h * u))[:4])
        # float32 node storage limits this to ~1e-7 relative
        np.testing.assert_allclose(val, ex, rtol=2e-6, atol=2e-6 * np.abs(ex).max())


def test_smooth_field_is_continuous_across_cells_and_within_its_error(body, smooth):
    grid = smooth.field_grid
    err = grid.errors
    assert grid.n_near_cells == 0 and err["covered_fraction"] > 0.97
    # coarse (h0 = 26.5 m) and smooth: the edge singularities are not followed (measured 2.7e-2 outside, median
    # 9e-4; Castalia at h0 = 8.3 m: 6e-3), and the error falls with the spacing
    assert err["g_rel_max_outside"] < 5e-2 and err["g_rel_median"] < 2e-3 and err["u_rel_max"] < 2e-3
    finer = load_or_build(body, FieldGridSpec(**dict(SMOOTH, spacing=13.25, verify_points=0)))
    pts_e = sample_flight_points(body, 1500, 200.0, grid.spec.inner_depth, seed=21)
    e_fine = measure_error(body, finer, 0, points=pts_e)
    e_coarse = measure_error(body, grid, 0, points=pts_e)
    assert e_fine["g_rel_median"] < 0.6 * e_coarse["g_rel_median"]
    # every cell interpolates the same node data, so g agrees on both sides of a cell face
    p = grid.attach(body.arrays)
    pts = sample_flight_points(body, 300, 150.0, 2.0, seed=11)
    checked = 0
    for x in pts:
        cell, lev, u, _, _ = pg.grid_cell(p, *x)
        h = p.grid_h[lev]
        xb = x - np.array([u * h, 0.0, 0.0])  # on the cell's lower x face
        lo = pg.grid_cell(p, *(xb - [1e-7 * h, 0, 0]))
        hi = pg.grid_cell(p, *(xb + [1e-7 * h, 0, 0]))
        if cell < 0 or lo[0] < 0 or lo[0] == hi[0] or lo[1] != hi[1]:
            continue
        ga = np.array(pg.grid_field(p, *(xb - [1e-7 * h, 0, 0]))[2:])
        gb = np.array(pg.grid_field(p, *(xb + [1e-7 * h, 0, 0]))[2:])
        assert np.linalg.norm(ga - gb) < 1e-5 * np.linalg.norm(ga)
        checked += 1
    assert checked > 100


def normal_derivative_jump(field, c, n, d):
    """d(g.n)/dn just outside minus just inside the facet plane through c (one-sided differences, step d)."""
    def one_sided(side):
        a, b = c + side * d * n, c + side * 2 * d * n
        return side * (field(b) @ n - field(a) @ n) / d
    return one_sided(1) - one_sided(-1)


def test_exterior_continuation_removes_the_jump_of_the_hessian(body):
    """Across a facet the true field's d(g.n)/dn jumps by 4 pi G rho; the continued exterior field does not."""
    f = 17
    n = body.arrays.face_normals[f]
    c = body.vertices[body.faces[f]].mean(axis=0)
    d = 0.02

    direct = lambda x: body.direct_field(x)[1]  # noqa: E731
    cont = lambda x: exterior_field(body, x[None])[1][0]  # noqa: E731
    k = 4 * np.pi * body.arrays.g_rho
    assert abs(normal_derivative_jump(direct, c, n, d) - k) < 0.02 * k
    assert abs(normal_derivative_jump(cont, c, n, d)) < 0.02 * k
    u_in, _, inside = exterior_field(body, (c - d * n)[None])
    assert inside[0] and u_in[0] > body.direct_field(c - d * n)[0]  # U_in + 2 pi G rho d^2


@njit(cache=True)  # cached in the folder keyed by the hash of tmgym's compiled sources (tmgym._numba_cache)
def _gravity_on_piece(model, piece, x, y, z):
    return gravity_on(model, piece, x, y, z)


@pytest.mark.slow
def test_direct_sum_on_a_piece_continues_the_exterior_field_below_a_facet(body):
    """The direct sum as the integrator takes it (on a piece) is the exterior field continued through the facet
    just above a point: no jump of d(g.n)/dn across the facet, and below it exterior_field(through="under").
    Outside, and as the body's acceleration (piece -1), it is the true field, inside the body too."""
    model = body.kernel_model()
    k = 4 * np.pi * body.arrays.g_rho
    on_piece = lambda x: np.array(_gravity_on_piece(model, 0, *x))  # noqa: E731
    true = lambda x: np.array(_gravity_on_piece(model, -1, *x))  # noqa: E731
    d = 0.02
    for f in range(0, len(body.faces), 97):
        n = body.arrays.face_normals[f]
        c = body.vertices[body.faces[f]].mean(axis=0)
        assert abs(normal_derivative_jump(true, c, n, d) - k) < 0.02 * k
        assert abs(normal_derivative_jump(on_piece, c, n, d)) < 0.02 * k
        below, above = c - 0.5 * n, c + 0.5 * n
        _, g_cont, continued = exterior_field(body, below[None], through="under")
        assert continued[0]
        np.testing.assert_allclose(on_piece(below), g_cont[0], rtol=1e-12, atol=1e-12 * np.linalg.norm(g_cont[0]))
        np.testing.assert_allclose(true(below), body.direct_field(below)[1], rtol=1e-12)
        np.testing.assert_allclose(on_piece(below) - true(below), -0.5 * k * n, rtol=1e-9)  # 4 pi G rho height n
        np.testing.assert_allclose(on_piece(above), body.direct_field(above)[1], rtol=1e-12)


def test_face_under_finds_the_facet_just_above_a_point_and_nothing_outside(body):
    """Just below a facet's centre the facet fills nearly a hemisphere (solid angle ~2 pi); just above it, or deep
    inside, no facet fills more than pi."""
    p = body.arrays
    hits = 0
    for f in range(0, len(body.faces), 97):
        n = p.face_normals[f]
        c = body.vertices[body.faces[f]].mean(axis=0)
        assert pd.face_under(p, *(c - 0.05 * n)) == f
        assert pd.face_under(p, *(c + 0.05 * n)) == -1
        hits += 1
    assert hits >= 3 and pd.face_under(p, 0.0, 0.0, 0.0) == -1


def test_near_edges_are_those_within_the_near_radius(body, grid):
    """A near cell sums exactly the edges of its near faces that pass within near_radius of its centre (at least
    one); the near faces' farther edges are as smooth in the cell as the far faces' and are interpolated."""
    a = grid.arrays
    fp, ep = a["cell_face_ptr"], a["cell_edge_ptr"]
    h0, origin, dims = a["grid_h"][0], a["grid_origin"][0], a["grid_dims"][0]
    level0 = np.flatnonzero(a["grid_cell_slot"][: np.prod(dims)] >= 0)
    dropped = 0
    for flat in level0[:: max(1, len(level0) // 300)]:
        c = a["grid_cell_slot"][flat]
        if ep[c + 1] == ep[c]:
            continue
        centre = origin + h0 * (np.array([flat % dims[0], flat // dims[0] % dims[1], flat // (dims[0] * dims[1])]) + 0.5)
        candidates = np.unique(body.arrays.face_edges[a["cell_faces"][fp[c]:fp[c + 1]]])
        listed = a["cell_edges"][ep[c]:ep[c + 1]]
        assert set(listed) <= set(candidates)
        v = body.vertices[body.arrays.edges[candidates]]
        seg = np.array([np.linalg.norm(q0 + np.clip((centre - q0) @ (q1 - q0) / ((q1 - q0) @ (q1 - q0)), 0, 1)
                                       * (q1 - q0) - centre) for q0, q1 in v])
        within = set(candidates[seg <= grid.spec.near_radius]) | {candidates[np.argmin(seg)]}
        assert set(listed) == within
        dropped += len(candidates) - len(listed)
    assert dropped > 0


def test_step_piece_ends_a_step_where_its_path_leaves_the_cell(body, gridded):
    """grid_step_piece: the predicted path x + v t + a t^2 / 2 of the step it returns stays within STEP_MARGIN of
    the returned cell and, when the step is cut, leaves it right at the end; the cell is at least as good a
    choice as the point's own one."""
    p = gridded.kernel_model().poly
    rng = np.random.default_rng(7)
    pts = sample_flight_points(body, 400, 60.0, 1.0, seed=11)
    cut = 0
    for x in pts:
        v = rng.normal(scale=0.2, size=3)
        a = rng.normal(scale=1e-4, size=3)
        h = 120.0
        piece, step = pg.grid_step_piece(p, -1, *x, *v, *a, h)
        own = pg.grid_piece(p, *x)
        if own < 0:
            assert piece == -1 and step == h
            continue
        assert 0.0 < step <= h
        assert step >= pg.piece_reach(p, own, *x, *v, *a, h) > 0.0
        lev, ix, iy, iz = pg.piece_cell(p, piece)
        hl = p.grid_h[lev]
        lo = p.grid_origin[lev] + hl * (np.array([ix, iy, iz]) - pg.STEP_MARGIN)
        hi = lo + hl * (1.0 + 2.0 * pg.STEP_MARGIN)
        t = np.linspace(0.0, step, 41)[:, None]
        path = x + v * t + 0.5 * a * t**2
        assert np.all(path >= lo - 1e-9) and np.all(path <= hi + 1e-9)
        if step < h:
            end = path[-1]
            assert np.min(np.abs(np.concatenate([end - lo, hi - end]))) < 1e-6 * hl
            cut += 1
    assert cut > 50


def test_exact_near_terms_continue_the_exterior_field_below_a_facet(shipped):
    """With exact near terms the grid stands for the exterior field continued through the facet just above a
    point (U_in + 2 pi G rho d^2): across a facet d(g.n)/dn jumps by 4 pi G rho in the true field and not in the
    grid, and below the surface the grid agrees with that continuation (exterior_field(through="under")) at the
    documented accuracy."""
    body, gridded = shipped
    p = gridded.kernel_model().poly
    k = 4 * np.pi * body.arrays.g_rho
    bound = README_G_ERROR
    d = 0.02
    checked = 0
    for f in range(0, len(body.faces), 61):
        n = body.arrays.face_normals[f]
        c = body.vertices[body.faces[f]].mean(axis=0)
        piece = pg.grid_piece(p, *c)
        if piece < 0 or p.cell_edge_ptr[p.grid_cell_slot[piece] + 1] == p.cell_edge_ptr[p.grid_cell_slot[piece]]:
            continue  # a cell without near terms
        grid = lambda x: np.array(pg.grid_field_on(p, piece, *x)[2:])  # noqa: E731 - one cell's formula
        direct = lambda x: body.direct_field(x)[1]  # noqa: E731

        assert abs(normal_derivative_jump(direct, c, n, d) - k) < 0.02 * k
        assert abs(normal_derivative_jump(grid, c, n, d)) < 0.02 * k
        below = c - 0.5 * n
        _, g_cont, continued = exterior_field(body, below[None], through="under")
        assert continued[0]
        assert np.linalg.norm(grid(below) - g_cont[0]) < bound * np.linalg.norm(g_cont[0])
        jump = -0.5 * k * n  # the continuation's gradient, 4 pi G rho (height above the plane) n
        assert np.linalg.norm(grid(below) - direct(below) - jump) < bound * np.linalg.norm(g_cont[0])
        checked += 1
    assert checked >= 5



def test_near_terms_sum_each_near_face_and_edge_once(body, gridded):
    """The near terms of a cell, summed face by face with each edge's term added by one face that has it, are
    the cell's faces' and edges' terms taken one by one (face_jet8 / edge_jet8), above the surface."""
    p = gridded.kernel_model().poly
    pts = sample_flight_points(body, 300, 20.0, 0.0, seed=5)
    checked = 0
    for x in pts:
        cell = pg.grid_cell(p, *x)[0]
        lo, hi = p.cell_edge_ptr[cell], p.cell_edge_ptr[cell + 1]
        if cell < 0 or lo == hi:
            continue
        faces = p.cell_faces[p.cell_face_ptr[cell]:p.cell_face_ptr[cell + 1]]
        owns = p.cell_face_owns[p.cell_face_ptr[cell]:p.cell_face_ptr[cell + 1]]
        owned = [p.face_edges[f, k] for f, o in zip(faces, owns) for k in range(3) if o >> k & 1]
        assert sorted(owned) == sorted(p.cell_edges[lo:hi])  # every near edge, once
        jets = np.zeros(8)
        for f in faces:
            pn.face_jet8(p, f, *x, jets)
        for e in p.cell_edges[lo:hi]:
            pn.edge_jet8(p, e, *x, jets)
        np.testing.assert_allclose(pg.near_terms(p, cell, *x), jets[:4], rtol=1e-10, atol=1e-12 * abs(jets[0]))
        checked += 1
    assert checked > 100
