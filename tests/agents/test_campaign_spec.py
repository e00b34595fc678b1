"""Campaign specs are validated before anything runs, and chunks get seeds derived from what they are."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agents.campaign import SpecError, chunk_seed, load_spec, make_chunks, site_coordinates
from agents.campaign.cli import main as cli_main
from agents.campaign.spec import restitution_key
from tmgym.bodies import Ellipsoid, fibonacci_sites

from shape_models import shape_model

REPO = Path(__file__).resolve().parents[2]


def base(tmp_path: Path, **kw) -> dict:
    spec = {"name": "t", "sites": {"kind": "list", "sites": [[0, 0], [10, 20], [-30, 100]]},
            "policies": ["analytic", "nominal"], "restitution": [0.1, 0.3], "releases_per_site": 10,
            "chunk_size": 4, "seed": 3, "output_dir": str(tmp_path / "out")}
    spec.update(kw)
    return spec


def test_shipped_configs_load():
    small = load_spec(REPO / "configs/campaigns/nominal_small.yaml")
    assert small.n_chunks == small.n_sites * len(small.policies) * len(small.restitution) * small.blocks_per_site
    castalia = shape_model("castalia.obj")
    cas = load_spec(REPO / "configs/campaigns/castalia.yaml")
    assert cas.body_kind == "polyhedron" and cas.shape_file.read_bytes() == castalia.read_bytes()


def test_a_shipped_spec_loads_by_name_as_by_path():
    assert load_spec("nominal_small") == load_spec(REPO / "configs/campaigns/nominal_small.yaml")
    with pytest.raises(SpecError, match=r"no campaign spec named 'nominal_smal'.*known: \['castalia', 'nom"):
        load_spec("nominal_smal")


def test_list_sites_are_the_environments_site_list_model(tmp_path):
    """One site-list model: a campaign's ``kind: list`` sites validate into tmgym's SiteList, whose list the
    environment config takes as it is (the environment adds only its train/held-out split)."""
    from tmgym.envs.config import SiteList, load_config

    spec = load_spec(base(tmp_path))
    assert type(spec.sites) is SiteList
    env = load_config(None, sites=spec.sites.model_dump())
    assert isinstance(env.sites, SiteList) and env.sites.sites == spec.sites.sites == [(0, 0), (10, 20), (-30, 100)]
    with pytest.raises(SpecError, match="holdout_fraction"):  # a campaign runs every site: no split to set
        load_spec(base(tmp_path, sites={"kind": "list", "sites": [[0, 0]], "holdout_fraction": 0.5}))


@pytest.mark.parametrize("change, key, words", [
    ({"policies": ["analytic", "greedy"]}, "policies", "unknown policy 'greedy'"),
    ({"policies": ["analytic", "runs/none/model.zip"]}, "policies", "does not exist"),
    ({"releases_per_site": -5}, "releases_per_site", "greater than or equal to 1"),
    ({"chunk_size": 0}, "chunk_size", "greater than or equal to 1"),
    ({"seed": -1}, "seed", "greater than or equal to 0"),
    ({"retries": -1}, "retries", "greater than or equal to 0"),
    ({"sites": {"kind": "lattice", "n_sites": -3}}, "sites", "greater than or equal to 1"),
    ({"sites": {"kind": "list", "sites": [[95, 0]]}}, "sites", "latitude must lie in [-90, 90]"),
    ({"restitution": [0.1, 1.0]}, "restitution", "must lie in (0, 1)"),
    ({"restitution": [0.1, 0.1]}, "restitution", "distinct"),
    ({"policies": ["analytic", "analytic"]}, "policies", "unique"),
    ({"policies": []}, "policies", "at least 1"),
    ({"env": {"noize": {}}}, "env", "noize"),
    ({"env": {"sites": {"kind": "fixed", "lat_deg": 0, "lon_deg": 0}}}, "env", "set by the campaign"),
    ({"oracle": {"sample": 3}}, "oracle", "sample"),
    ({"body": {"kind": "polyhedron", "path": "../shared/shapes/no_such_body.obj"}}, "body", "shape file"),
    ({"body": "no_such_body"}, "body", "is not a body"),
    ({"body": {"kind": "ellipsoid", "semi_axes": [1, 2]}}, "body", "semi_axes"),
    ({"colour": "red"}, "colour", "Extra inputs are not permitted"),
    ({"seed": True}, "seed", "bool"),
    ({"releases_per_site": True}, "releases_per_site", "bool"),
    ({"chunk_size": 2.5}, "chunk_size", "2.5"),
    ({"restitution": [0.1, True]}, "restitution", "bool"),
    ({"sites": {"kind": "list", "sites": [[True, 0]]}}, "sites", "bool"),
])
def test_bad_specs_are_refused_naming_the_key(tmp_path, change, key, words):
    with pytest.raises(SpecError) as info:
        load_spec(base(tmp_path, **change))
    text = str(info.value)
    assert key in text and words in text, text


def test_cli_refuses_a_bad_spec_before_anything_runs(tmp_path, capsys):
    import yaml

    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(base(tmp_path, policies=["analytic", "greedy"])))
    assert cli_main(["run", str(path), "--serial", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "unknown policy 'greedy'" in err and "analytic" in err
    assert not (tmp_path / "out").exists()  # nothing was created, nothing ran
    path.write_text(yaml.safe_dump(base(tmp_path)))
    assert cli_main(["run", str(path), "--serial", "--workers", "0"]) == 2
    assert "--workers must be an integer >= 1" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_chunks_cover_every_release_once(tmp_path):
    spec = load_spec(base(tmp_path))
    chunks = make_chunks(spec)
    assert len(chunks) == spec.n_chunks == 3 * 2 * 2 * 3
    assert len({c.key for c in chunks}) == len(chunks)
    for pol in ("analytic", "nominal"):
        for site in range(3):
            for e in (0.1, 0.3):
                mine = sorted((c for c in chunks if (c.policy, c.site_id, c.restitution) == (pol, site, e)),
                              key=lambda c: c.first_release)
                covered = np.concatenate([np.arange(c.first_release, c.first_release + c.n_releases) for c in mine])
                assert covered.tolist() == list(range(10))  # 4 + 4 + 2, no gap, no overlap
    assert sum(c.n_releases for c in chunks) == spec.n_trajectories


def test_chunk_seeds_are_derived_not_scheduled(tmp_path):
    spec = load_spec(base(tmp_path))
    chunks = make_chunks(spec)
    # the seed is SeedSequence(seed, spawn_key=(site, e in millionths, block)) -> 63 bits, computed here by hand
    one = next(c for c in chunks if (c.site_id, c.restitution, c.block) == (2, 0.3, 1))
    state = np.random.SeedSequence(3, spawn_key=(2, 300000, 1)).generate_state(2, np.uint32)
    assert one.seed == ((int(state[0]) << 32) | int(state[1])) & (2**63 - 1)
    # common random numbers: every policy gets the same seed for the same site, e and block
    by_cell = {}
    for c in chunks:
        by_cell.setdefault((c.site_id, c.restitution, c.block), set()).add(c.seed)
    assert all(len(s) == 1 for s in by_cell.values())
    seeds = [next(iter(s)) for s in by_cell.values()]
    assert len(set(seeds)) == len(seeds)  # distinct cells never share a seed
    # adding a policy or a restitution value, or changing the chunk order, leaves every seed as it was
    more = {c.key: c.seed for c in make_chunks(load_spec(base(tmp_path, policies=["analytic", "nominal", "oracle"],
                                                                 restitution=[0.05, 0.1, 0.3])))}
    assert all(more[c.key] == c.seed for c in chunks)
    assert chunk_seed(3, 2, 0.3, 1) == one.seed and chunk_seed(4, 2, 0.3, 1) != one.seed
    assert restitution_key(0.1) == 100000


def test_site_sets(tmp_path):
    lat, lon = site_coordinates(load_spec(base(tmp_path, sites={"kind": "lattice", "n_sites": 40})))
    ref_lat, ref_lon = fibonacci_sites(Ellipsoid.nominal(), 40)
    np.testing.assert_array_equal(lat, ref_lat)
    np.testing.assert_array_equal(lon, ref_lon)
    lat, lon = site_coordinates(load_spec(base(tmp_path, sites={"kind": "grid", "n_lat": 3, "n_lon": 4})))
    assert lat.tolist() == [-60.0] * 4 + [0.0] * 4 + [60.0] * 4
    assert lon.tolist() == [-135.0, -45.0, 45.0, 135.0] * 3


def test_result_hash_tracks_what_decides_results(tmp_path):
    h = load_spec(base(tmp_path)).result_hash
    assert load_spec(base(tmp_path, retries=7, output_dir=str(tmp_path / "elsewhere"))).result_hash == h
    assert load_spec(base(tmp_path, seed=4)).result_hash != h
    assert load_spec(base(tmp_path, env={"noise": "none"})).result_hash != h


def test_relative_output_paths_resolve_against_the_working_directory(tmp_path, monkeypatch):
    """Issue #17: relative output_dir / report_dir (and their defaults) went to the package's install folder."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    rel = load_spec(base(tmp_path, output_dir="data/ds", report_dir="rep"))
    assert rel.output_path == work / "data" / "ds" and rel.report_path == work / "rep"
    default = load_spec(base(tmp_path, output_dir=None))
    assert default.output_path == work / "results" / "campaigns" / "t"
    assert default.report_path == work / "reports" / "campaigns" / "t"
    absolute = load_spec(base(tmp_path, output_dir=str(tmp_path / "abs"), report_dir=str(tmp_path / "r")))
    assert absolute.output_path == tmp_path / "abs" and absolute.report_path == tmp_path / "r"
    # the shipped spec names relative folders: from elsewhere they land there, not in the checkout
    shipped = load_spec(REPO / "configs/campaigns/nominal_small.yaml")
    assert shipped.output_path == work / "results" / "campaigns" / "nominal_small"
    assert shipped.report_path == work / "reports" / "campaigns" / "nominal_small"
    monkeypatch.chdir(tmp_path)  # resolved when used, from the working directory of that moment
    assert rel.output_path == tmp_path / "data" / "ds"
