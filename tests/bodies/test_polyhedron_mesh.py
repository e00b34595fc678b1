"""Loading shape models in every supported format, and the clear errors for broken ones."""

from pathlib import Path

import numpy as np
import pytest
import trimesh

from tmgym.bodies import MeshError, Polyhedron, embedded_irregular, load_body
from tmgym.bodies.mesh_io import mesh_problems, read_mesh, validate_mesh
from body_helpers import SHAPES, shape

REPO = Path(__file__).resolve().parents[2]



@pytest.fixture(scope="module")
def castalia_km():
    return read_mesh(shape("castalia.obj"))


def test_obj_matches_the_readme(castalia_km):
    v, f = castalia_km
    assert v.shape == (2048, 3) and f.shape == (4092, 3) and f.min() == 0
    vol = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0
    assert abs(vol - 0.6678168) < 1e-6  # km^3, shared/shapes/README.md


@pytest.mark.parametrize("fmt", ["ply", "stl", "off"])
def test_trimesh_formats_load_the_same_body(tmp_path, castalia_km, fmt):
    v, f = castalia_km
    path = tmp_path / f"castalia.{fmt}"
    trimesh.Trimesh(v, f, process=False).export(path)
    ref = Polyhedron(v, f, unit="km", mean_radius=265.0)
    body = Polyhedron.from_file(path, unit="km", mean_radius=265.0)
    # PLY and STL as trimesh writes them store float32 coordinates (STL also unshared vertices, merged on load)
    tol = 1e-6 if fmt in ("ply", "stl") else 1e-12
    assert abs(body.volume / ref.volume - 1.0) < tol
    x = np.array([400.0, 100.0, 50.0])
    assert np.linalg.norm(body.acceleration(x) - ref.acceleration(x)) < 10 * tol * np.linalg.norm(ref.acceleration(x))


def test_pds_tables(tmp_path, castalia_km):
    v, f = castalia_km
    # (1) v/f records in a .tab file; (2) a count line, index columns, 1-based; (3) no count line, 0-based
    p1 = tmp_path / "a.tab"
    p1.write_text("".join(f"v {a:.6E} {b:.6E} {c:.6E}\n" for a, b, c in v) + "".join(f"f {i+1} {j+1} {k+1}\n" for i, j, k in f))
    p2 = tmp_path / "b.tab"
    p2.write_text(f"{len(v)} {len(f)}\n" + "".join(f"{n+1} {a:.10f} {b:.10f} {c:.10f}\n" for n, (a, b, c) in enumerate(v))
                  + "".join(f"{n+1} {i+1} {j+1} {k+1}\n" for n, (i, j, k) in enumerate(f)))
    p3 = tmp_path / "c.txt"
    p3.write_text("# comment\n" + "".join(f"{a:.10f} {b:.10f} {c:.10f}\n" for a, b, c in v)
                  + "".join(f"{i} {j} {k}\n" for i, j, k in f))
    for p in (p1, p2, p3):
        v2, f2 = read_mesh(p)
        np.testing.assert_array_equal(f2, f)
        np.testing.assert_allclose(v2, v, atol=1e-6)


def test_bad_table(tmp_path):
    p = tmp_path / "bad.tab"
    p.write_text("4 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 2 3\n1 2 9\n1 3 4\n2 3 4\n")
    with pytest.raises(MeshError, match=r"bad\.tab:7: face index 9 is out of range"):
        read_mesh(p)
    with pytest.raises(FileNotFoundError):
        read_mesh(tmp_path / "nope.obj")


def _mesh_m():
    m = trimesh.creation.icosphere(subdivisions=2, radius=300.0)
    return np.asarray(m.vertices), np.asarray(m.faces)


def test_a_hole_is_reported():
    v, f = _mesh_m()
    with pytest.raises(MeshError, match="not watertight: 3 edge"):
        Polyhedron(v, f[1:])


def test_flipped_faces_are_reported_and_repaired_on_request():
    v, f = _mesh_m()
    bad = f.copy()
    bad[:5] = bad[:5, ::-1]
    with pytest.raises(MeshError, match="inconsistent winding"):
        Polyhedron(v, bad)
    ok = Polyhedron(v, bad, repair=True)
    assert abs(ok.volume - Polyhedron(v, f).volume) < 1e-6 * ok.volume


def test_inward_winding_is_reported():
    v, f = _mesh_m()
    with pytest.raises(MeshError, match="wound inward"):
        Polyhedron(v, f[:, ::-1])


def test_kilometres_declared_as_metres(castalia_km):
    v, f = castalia_km
    with pytest.raises(MeshError, match="look like kilometres"):
        Polyhedron(v, f, unit="m")
    with pytest.raises(MeshError, match="look like kilometres"):
        Polyhedron.from_file(shape("castalia.obj"), unit="m", mean_radius=265.0)


def test_degenerate_duplicate_and_unused():
    v, f = _mesh_m()
    with pytest.raises(MeshError, match="degenerate"):
        Polyhedron(v, np.vstack([f, [[0, 0, 1]]]))
    with pytest.raises(MeshError, match="duplicate"):
        Polyhedron(v, np.vstack([f, f[:1]]))
    with pytest.raises(MeshError, match="unused vertex"):
        Polyhedron(np.vstack([v, [[1e3, 0, 0]]]), f)
    with pytest.raises(MeshError, match="indices must lie"):
        validate_mesh(v, f + len(v))


def test_self_intersection_is_reported():
    # one closed surface whose facets cross: an icosphere with one vertex pushed through the far side. It is
    # watertight, consistently wound, in one piece and of positive volume, so only the crossing test sees it.
    v, f = _mesh_m()
    v = v.copy()
    v[0] *= -1.5
    assert not mesh_problems(v, f)
    with pytest.raises(MeshError, match="self-intersecting"):
        Polyhedron(v, f, principal_axes=False)


def test_embedded_body_is_valid_and_irregular():
    body = embedded_irregular()
    assert abs(body.mean_radius - 265.0) < 1e-9
    assert body.density == 3000.0 and abs(body.rotation_period - 19 * 3600.0) < 1e-9
    inertia = body.inertia_tensor
    assert inertia[0, 0] < inertia[1, 1] < inertia[2, 2]
    # a contact binary: the waist is much thinner than the lobes (a non-convex body)
    hull = body.to_trimesh().convex_hull
    assert hull.volume > 1.05 * body.volume
    finer = embedded_irregular(subdivisions=4)
    assert len(finer.faces) == 4 * len(body.faces) and abs(finer.mean_radius - 265.0) < 1e-9
    with pytest.raises(ValueError, match="subdivisions"):
        embedded_irregular(subdivisions=9)


def test_load_body_kinds_and_configs():
    nominal = load_body("nominal")
    assert type(nominal).__name__ == "Ellipsoid" and abs(nominal.mean_radius - 265.0) < 1e-9
    assert load_body(REPO / "configs/bodies/nominal.yaml").semi_axes == nominal.semi_axes
    e = load_body({"kind": "ellipsoid", "semi_axes": [300, 200, 100], "rotation_period_hours": 10.0})
    assert abs(e.rotation_period - 36000.0) < 1e-9
    rest = load_body({"kind": "ellipsoid", "shape_ratio": [1, 1, 1], "mean_radius": 100.0, "rotation_period": None})
    assert rest.omega == 0.0
    emb = load_body({"kind": "embedded_irregular", "density": 2000.0})
    assert emb.density == 2000.0 and emb.field == "direct"
    with pytest.raises(ValueError, match="exactly one of"):
        load_body({"kind": "ellipsoid"})
    with pytest.raises(ValueError, match="Extra inputs"):
        load_body({"kind": "embedded_irregular", "colour": "grey"})
    with pytest.raises(ValueError, match="not both"):
        load_body({"kind": "ellipsoid", "nominal": True, "rotation_period": 3600.0, "rotation_period_hours": 1.0})
    with pytest.raises(ValueError, match="density"):
        load_body({"kind": "embedded_irregular", "density": -1})
    with pytest.raises(ValueError, match="kind"):
        load_body({"semi_axes": [1, 1, 1]})
    with pytest.raises(FileNotFoundError, match="shape file"):
        load_body({"kind": "polyhedron", "path": "no/such/file.obj"})


def test_load_castalia_config():
    shape("castalia.obj")
    body = load_body({**_yaml(REPO / "configs/bodies/castalia.yaml"), "field": "direct"})
    assert abs(body.mean_radius - 265.0) < 1e-9 and abs(body.rotation_period - 19 * 3600.0) < 1e-6
    assert len(body.faces) == 4092


def _yaml(path):
    import yaml

    spec = yaml.safe_load(path.read_text())
    spec["path"] = str(SHAPES / "castalia.obj")
    return spec
