"""Broken and suspicious shape files (issue #17): each error names the file and line, each doubt warns.

Small crafted OBJ, table, PLY and OFF files in tmp_path; the reference for every file that is read is the
mesh it was written from.
"""

import warnings

import numpy as np
import pytest
import trimesh

from tmgym.bodies import MeshError, Polyhedron
from tmgym.bodies.mesh_io import MeshScaleWarning, ZeroBasedObjWarning, read_mesh, validate_mesh
from body_helpers import shape


def _ico(radius=300.0, subdivisions=1, centre=(0.0, 0.0, 0.0)):
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(m.vertices) + np.asarray(centre), np.asarray(m.faces)


def _obj(path, v, f, base=1, header="# test mesh\n", extra=""):
    path.write_text(header + "".join(f"v {float(a)!r} {float(b)!r} {float(c)!r}\n" for a, b, c in v)
                    + "".join(f"f {i + base} {j + base} {k + base}\n" for i, j, k in f) + extra)
    return path


def _line_of(path, text):
    return 1 + path.read_text().splitlines().index(text)


def test_a_zero_based_obj_is_read_as_such_with_a_warning(tmp_path):
    """Issue #17: a 0-based OBJ was reported as 'wound inward' (trimesh shifted every index by one)."""
    v, f = _ico()
    one = _obj(tmp_path / "one.obj", v, f, base=1)
    zero = _obj(tmp_path / "zero.obj", v, f, base=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v1, f1 = read_mesh(one)  # the standard file: no warning
    first = 2 + len(v) + int(np.flatnonzero((f == 0).any(axis=1))[0])  # the first face line with an index 0
    with pytest.warns(ZeroBasedObjWarning, match=rf"zero\.obj: face indices run from 0 \(line {first}\) to 41 for 42"):
        v0, f0 = read_mesh(zero)
    np.testing.assert_array_equal(f0, f)
    np.testing.assert_array_equal(f1, f)
    np.testing.assert_array_equal(v0, v)  # repr() round-trips every coordinate
    with pytest.warns(ZeroBasedObjWarning):
        body = Polyhedron.from_file(zero, unit="m")
    assert body.volume == pytest.approx(Polyhedron(v, f).volume, rel=1e-12)


def test_indices_0_and_v_in_one_obj_fit_no_base(tmp_path):
    v, f = _ico()
    p = _obj(tmp_path / "mixed.obj", v, f, base=1, extra="f 0 1 42\n")  # 0 and 42 (= V): neither base fits
    with pytest.raises(MeshError, match=rf"mixed\.obj:{_line_of(p, 'f 0 1 42')}: face index 0 here and 42 at line "
                                        r"\d+: for 42 vertices the indices are neither 0-based"):
        read_mesh(p)


def test_an_out_of_range_face_index_names_file_and_line(tmp_path):
    """Issue #17: surfaced as trimesh's IndexError without file or line."""
    v, f = _ico()
    p = _obj(tmp_path / "bigidx.obj", v, f, extra="f 1 2 99\n")
    with pytest.raises(MeshError, match=rf"bigidx\.obj:{_line_of(p, 'f 1 2 99')}: face index 99 is out of range: "
                                        r"the file has 42 vertices, indices 1\.\.42"):
        Polyhedron.from_file(p, unit="m")


@pytest.mark.parametrize("bad, match", [("v 1.0 abc 2.0", "'abc' is not a number"),
                                        ("v 1.0 2.0", "a vertex needs three coordinates"),
                                        ("v 1.0 nan 2.0", "vertex coordinate 'nan' is not finite")])
def test_a_malformed_vertex_line_names_file_and_line(tmp_path, bad, match):
    """Issue #17: a malformed ``v`` line surfaced as a raw numpy/trimesh error."""
    v, f = _ico()
    text = _obj(tmp_path / "ok.obj", v, f).read_text().splitlines()
    text[7] = bad  # line 8: a vertex record
    p = tmp_path / "badv.obj"
    p.write_text("\n".join(text) + "\n")
    with pytest.raises(MeshError, match=rf"badv\.obj:8: {match}"):
        read_mesh(p)


def test_obj_records_polygons_and_relative_indices(tmp_path):
    """A cube written with quads, relative indices, normals, texture coordinates and groups reads as the same
    solid as trimesh's box; unsupported records are refused with their line."""
    box = trimesh.creation.box(extents=(300.0, 300.0, 300.0))
    v = np.asarray(box.vertices)
    # the six faces of trimesh's box as quads, outward: pair its triangles back up by their normals
    tri_n = np.asarray(box.face_normals)
    quads = []
    for axis_n in np.vstack([np.eye(3), -np.eye(3)]):
        t = np.flatnonzero(np.all(np.isclose(tri_n, axis_n), axis=1))
        a, b = box.faces[t[0]], box.faces[t[1]]
        shared = [x for x in a if x in b]
        lone_a = [x for x in a if x not in b][0]
        lone_b = [x for x in b if x not in a][0]
        i = list(a).index(lone_a)  # a = (lone_a, s1, s2) in winding order; the quad is lone_a s1 lone_b s2
        s1, s2 = a[(i + 1) % 3], a[(i + 2) % 3]
        assert {s1, s2} == set(shared)
        quads.append([lone_a, s1, lone_b, s2])
    lines = ["mtllib box.mtl", "o box", "g side"] + [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in v]
    lines += ["vn 0 0 1", "vt 0.5 0.5", "s off", "usemtl stone"]
    n = len(v)
    for q in quads:  # relative indices for half of them, v/vt/vn forms for the rest
        if len(lines) % 2:
            lines.append("f " + " ".join(str(k - n) for k in q))
        else:
            lines.append("f " + " ".join(f"{k + 1}/1/1" for k in q))
    p = tmp_path / "box.obj"
    p.write_text("\n".join(lines) + "\n")
    body = Polyhedron.from_file(p, unit="m", principal_axes=False, center=False)
    assert len(body.faces) == 12
    assert body.volume == pytest.approx(300.0**3, rel=1e-12)
    (tmp_path / "curve.obj").write_text("\n".join(lines) + "\ncurv 0 1 1 2\n")
    with pytest.raises(MeshError, match=rf"curve\.obj:{len(lines) + 1}: unsupported OBJ record 'curv'"):
        read_mesh(tmp_path / "curve.obj")
    (tmp_path / "early.obj").write_text("v 0 0 0\nf -1 -2 -3\n")
    with pytest.raises(MeshError, match=r"early\.obj:2: relative face index '-2' points before the first vertex"):
        read_mesh(tmp_path / "early.obj")


def test_tables_name_file_and_line(tmp_path):
    p = tmp_path / "bad.tab"
    p.write_text("4 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 2 3\n1 2 9\n1 3 4\n2 3 4\n")
    with pytest.raises(MeshError, match=r"bad\.tab:7: face index 9 is out of range: the file has 4 vertices"):
        read_mesh(p)
    p.write_text("4 4\n0 0 0\n1 0 0\n0 1 0\n")
    with pytest.raises(MeshError, match=r"bad\.tab:1: header says 4 vertices and 4 facets but 3 rows follow"):
        read_mesh(p)
    p.write_text("/* a PDS comment */\n4 4\n0 0 0\n1 0 x\n0 1 0\n0 0 1\n1 2 3\n1 2 4\n1 3 4\n2 3 4\n")
    with pytest.raises(MeshError, match=r"bad\.tab:4: 'x' is not a number"):
        read_mesh(p)
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 3 4\n")
    with pytest.raises(MeshError, match=r"bad\.tab:6: facet rows must have three vertex indices"):
        read_mesh(p)
    p.write_text("v 0 0 0\n1 0 0\n")
    with pytest.raises(MeshError, match=r"bad\.tab:2: mixes v/f records with untagged rows"):
        read_mesh(p)


def test_broken_ply_and_off_files_name_the_file(tmp_path):
    v, f = _ico()
    good = tmp_path / "good.off"
    trimesh.Trimesh(v, f, process=False).export(good)
    text = good.read_text().splitlines()
    last = text[-1].split()
    text[-1] = " ".join(last[:-1] + ["99"])  # a face index beyond the 42 vertices
    bad = tmp_path / "bad.off"
    bad.write_text("\n".join(text) + "\n")
    with pytest.raises(MeshError, match=r"bad\.off: trimesh could not read this OFF file"):
        read_mesh(bad)
    junk = tmp_path / "junk.ply"
    junk.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 5\n\xff\xfe")
    with pytest.raises(MeshError, match=r"junk\.ply"):
        read_mesh(junk)


def test_two_disjoint_parts_are_refused_at_load():
    """Issue #17: two separate parts were accepted and failed later in surface_point."""
    va, fa = _ico(300.0, centre=(-500.0, 0.0, 0.0))
    vb, fb = _ico(200.0, subdivisions=2, centre=(500.0, 0.0, 0.0))
    v = np.vstack([va, vb])
    f = np.vstack([fa, fb + len(va)])
    with pytest.raises(MeshError, match=r"2 disconnected parts \(faces per part: 320, 80\)"):
        Polyhedron(v, f)
    with pytest.raises(MeshError, match="2 disconnected parts"):
        validate_mesh(v, f)
    # two tetrahedra joined at a single vertex are two surfaces too (no edge joins them)
    t = np.array([[0, 0, 0], [100, 0, 0], [0, 100, 0], [0, 0, 100]], float)
    tf = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    v2 = np.vstack([t, -t[1:]])
    f2 = np.vstack([tf, np.where(tf == 0, 0, tf + 3)[:, ::-1]])
    with pytest.raises(MeshError, match=r"2 disconnected parts \(faces per part: 4, 4\)"):
        validate_mesh(v2, f2, check_scale_range=False)


def test_metres_declared_as_kilometres_warn(tmp_path):
    """Issue #17: Castalia saved in metres and declared km became a 542 km body without a word."""
    v, f = read_mesh(shape("castalia.obj"))
    p = tmp_path / "castalia_m.obj"
    _obj(p, v * 1000.0, f)
    with pytest.warns(MeshScaleWarning, match=r"castalia_m\.obj: mesh volume-equivalent radius is 542\.2\d* km .* "
                                              r"if the numbers are metres, declare that unit"):
        body = Polyhedron.from_file(p, unit="km", check_self_intersection=False)
    assert body.mean_radius == pytest.approx(542.24e3, rel=1e-4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        right = Polyhedron.from_file(p, unit="m", check_self_intersection=False)  # declared right: silent
        Polyhedron.from_file(p, unit="km", mean_radius=265.0, check_self_intersection=False)  # size set: silent
    assert right.mean_radius == pytest.approx(542.24, rel=1e-4)


def test_kilometres_declared_as_metres_warn_or_fail_by_size():
    v, f = _ico(15.0)  # an Ida-sized body (15 km) in km, declared as metres: 15 m
    with pytest.warns(MeshScaleWarning, match=r"radius is 1\d\.\d+ m = .* if the numbers are kilometres, declare"):
        Polyhedron(v, f, unit="m", check_self_intersection=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Polyhedron(v, f, unit="km", check_self_intersection=False)
        Polyhedron(v, f, unit="m", check_scale=False, check_self_intersection=False)
        Polyhedron(v * 5.0, f, unit="m", check_self_intersection=False)  # Dimorphos-sized: typical
    with pytest.raises(MeshError, match="look like kilometres"):
        Polyhedron(v / 3.0, f, unit="m")  # 5 m: below any small body
