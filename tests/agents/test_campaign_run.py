"""Running campaigns: the same dataset from one process, a process pool, local Ray or a resumed kill;
failing chunks retried then reported; Ray optional; the numbers checked against direct simulation."""

from __future__ import annotations

import functools
import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from agents.campaign import load_spec, make_chunks, read_dataset, run_campaign
from agents.campaign import storage
from agents.campaign.cli import main as cli_main
from agents.campaign.worker import run_chunk

REPO = Path(__file__).resolve().parents[2]
CASTALIA = REPO.parent / "shared" / "shapes" / "castalia.obj"


def tiny(tmp_path: Path, name: str = "tiny", **kw) -> dict:
    """3 sites x 2 policies x 2 restitutions x 2 blocks of 3 releases = 24 chunks, 72 trajectories."""
    spec = {"name": name, "sites": {"kind": "list", "sites": [[0, 0], [20, 90], [-45, -120]]},
            "policies": ["analytic", "nominal"], "restitution": [0.1, 0.3], "releases_per_site": 6,
            "chunk_size": 3, "seed": 11, "retries": 1, "output_dir": str(tmp_path / name)}
    spec.update(kw)
    return spec


LONG = {"policies": ["analytic"], "releases_per_site": 150, "chunk_size": 3}  # the runs that get stopped
LONG_CHUNKS = 300  # 3 sites x 2 restitutions x 50 blocks: some seconds uninterrupted, so a stop lands mid-run


def file_digests(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in storage.chunk_files(root)}


def assert_same_dataset(a: Path, b: Path) -> None:
    da, db = file_digests(a), file_digests(b)
    assert da.keys() == db.keys()
    assert da == db, "chunk files differ byte for byte"
    for rel in da:  # and the same contents, read back
        assert pq.read_table(a / rel).equals(pq.read_table(b / rel))


@pytest.fixture(scope="module")
def ray_2cpu():
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    # the failure-injecting chunk functions below live in this test module; ship them by value
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The tiny campaign run serially in this process: the dataset everything else must reproduce."""
    tmp = tmp_path_factory.mktemp("reference")
    summary = run_campaign(tiny(tmp), executor="serial", progress=False)
    assert summary.complete and summary.written == 24 and not summary.failures
    return tmp / "tiny"


def test_dataset_layout_and_rows(reference):
    spec = load_spec(tiny(reference.parent))
    df = read_dataset(reference)
    assert len(df) == spec.n_trajectories == 72
    assert sorted(storage.written_keys(reference)) == sorted(c.key for c in make_chunks(spec))
    seeds = {c.key: c.seed for c in make_chunks(spec)}
    for (pol, site, e), g in df.groupby(["policy", "site", "restitution"]):
        assert sorted(g["release"]) == list(range(6))  # every release of the site once
        assert g["lat"].nunique() == 1 and g["status"].isin(["settled", "escaped", "timeout"]).all()
    for path in storage.chunk_files(reference):  # each file's rows come from its own chunk seed
        t = pq.read_table(path)
        meta = yaml.safe_load(t.schema.metadata[b"tmgym.chunk"])
        key = str(path.relative_to(reference).with_suffix(""))
        assert meta["seed"] == seeds[key]
        assert t.column("seed").to_pylist() == [seeds[key] + i for i in range(t.num_rows)]
    # common random numbers: both policies saw the same release noise, release by release
    a = df[df.policy == "analytic"].sort_values(["site", "restitution", "release"])
    n = df[df.policy == "nominal"].sort_values(["site", "restitution", "release"])
    np.testing.assert_array_equal(a["release_offset_east_m"].to_numpy(), n["release_offset_east_m"].to_numpy())
    # standard readers see the same episodes (the side files start with "_", which they skip)
    import pandas as pd
    import pyarrow.dataset as pads

    cols = ["policy", "site", "restitution", "release", "cost"]
    by_pandas = pd.read_parquet(reference)[cols].astype({"policy": str, "site": int})
    by_arrow = pads.dataset(str(reference), format="parquet", partitioning="hive").to_table().to_pandas()[cols]
    for other in (by_pandas, by_arrow.astype({"policy": str})):
        pd.testing.assert_frame_equal(other.sort_values(cols[:4]).reset_index(drop=True),
                                      df[cols].sort_values(cols[:4]).reset_index(drop=True), check_dtype=False)
    # beside the data: the spec, its hash, the code version, the site table
    manifest = storage.read_manifest(reference)
    assert manifest["spec_hash"] == spec.result_hash and manifest["code_version"]["tmgym"]
    assert load_spec(reference / storage.SPEC_COPY).result_hash == spec.result_hash
    assert len(storage.read_sites(reference)) == 3


def test_numbers_match_direct_simulation(tmp_path):
    """Without dispersion, each analytic release is eq. (11) straight down from 100 m (to the float32 precision of
    the observation the policy sees), and its outcome is that release simulated directly."""
    from tmgym import analytic
    from tmgym.bodies import Ellipsoid, site_properties
    from tmgym.sim import simulate

    spec = tiny(tmp_path, policies=["analytic"], env={"noise": "none"}, releases_per_site=2, chunk_size=2)
    run_campaign(spec, executor="serial", progress=False)
    df = read_dataset(tmp_path / "tiny")
    body = Ellipsoid.nominal()
    for (site, e), g in df.groupby(["site", "restitution"]):
        lat, lon = spec["sites"]["sites"][site]
        sp = site_properties(body, lat, lon)
        np.testing.assert_allclose(g["speed_down_mps"], analytic.optimal_release_speed(100.0, sp.normal_gravity[0], e),
                                   rtol=1e-6)
        assert g["speed_down_mps"].nunique() == 1 and (g[["offset_east_m", "velocity_north_mps"]] == 0).all(axis=None)
        v = float(g["speed_down_mps"].iloc[0])
        r = simulate(body, sp.point[0] + 100.0 * sp.normal[0], -v * sp.normal[0], restitution=e)
        assert r.status == "settled"
        np.testing.assert_allclose(g["settling_time"], r.settling_time, rtol=1e-9)
        assert (g["n_impacts"] == r.n_impacts).all()


def test_oracle_and_ppo_policies_run_as_configured(tmp_path, tiny_run):
    """The oracle gets the spec's search budget and a PPO model path its own model: each chunk's commanded releases
    are what that policy, made directly, commands for the same batch of observations (a network's float32 output
    depends on the batch's size at the 1e-7 level, so the batch is the chunk's)."""
    from agents.policies import OracleSettings, make_policy
    from tmgym.envs import TMReleaseVectorEnv
    from tmgym.envs.release import release_for_action

    run_dir, _ = tiny_run
    budget = {"samples": 8, "population": 4, "iterations": 2}
    spec = tiny(tmp_path, sites={"kind": "list", "sites": [[10, 40]]}, restitution=[0.2], releases_per_site=3,
                chunk_size=3, policies=["oracle", {"name": "ppo_tiny", "spec": str(run_dir / "model.zip")}],
                oracle=budget)
    assert run_campaign(spec, executor="serial", progress=False).written == 2
    df = read_dataset(tmp_path / "tiny")
    cfg = load_spec(spec).env_config_for("nominal", 10, 40, 0.2)
    env = TMReleaseVectorEnv(3, config=cfg)
    obs, _ = env.reset(seed=0)
    cols = ["offset_east_m", "offset_north_m", "speed_down_mps", "velocity_east_mps", "velocity_north_mps"]
    for name, policy in (("oracle", make_policy("oracle", cfg, oracle_settings=OracleSettings(**budget))),
                         ("ppo_tiny", make_policy(str(run_dir / "model.zip"), cfg))):
        want = release_for_action(policy.act(obs), cfg)
        got = df[df.policy == name].sort_values("release")
        assert len(got) == 3
        for c in cols:
            np.testing.assert_allclose(got[c], getattr(want, c), rtol=1e-12, atol=1e-15, err_msg=f"{name} {c}")
    sol = make_policy("oracle", cfg, oracle_settings=OracleSettings(**budget)).solve(10, 40, 0.2)
    assert sol.generations == 2 and sol.generations < OracleSettings().iterations  # the spec's budget, not the default


def test_process_pool_gives_the_same_dataset(tmp_path, reference):
    s = run_campaign(tiny(tmp_path), executor="local", workers=2, progress=False)
    assert s.written == 24 and not s.failures
    assert_same_dataset(reference, tmp_path / "tiny")


def test_local_ray_with_two_workers_gives_the_same_dataset(tmp_path, reference, ray_2cpu):
    s = run_campaign(tiny(tmp_path), executor="ray", progress=False)
    assert s.written == 24 and not s.failures
    assert_same_dataset(reference, tmp_path / "tiny")


def test_resume_after_a_kill_gives_the_same_dataset(tmp_path):
    """A run killed with SIGKILL mid-way and rerun gives the dataset of an uninterrupted run, byte for byte."""
    spec = tiny(tmp_path, name="long", **LONG)
    ref = run_campaign({**spec, "output_dir": str(tmp_path / "ref")}, executor="serial", progress=False)
    assert ref.written == LONG_CHUNKS
    spec_path = tmp_path / "long.yaml"
    spec_path.write_text(yaml.safe_dump(spec))
    root = tmp_path / "long"
    proc = subprocess.Popen([sys.executable, "-m", "agents.campaign.cli", "run", str(spec_path), "--serial",
                             "--no-progress"], cwd=REPO, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while len(storage.chunk_files(root)) < 3 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    os.killpg(proc.pid, signal.SIGKILL)  # no chance to clean up
    proc.wait()
    written = len(storage.chunk_files(root))
    assert 3 <= written < LONG_CHUNKS, f"the kill should land mid-run (found {written} of {LONG_CHUNKS} chunk files)"
    s = run_campaign(spec_path, executor="serial", progress=False)
    assert s.skipped == written and s.written == LONG_CHUNKS - written
    assert not list(root.glob("policy=*/site=*/.tmp-*"))  # a write cut short leaves nothing behind
    assert_same_dataset(tmp_path / "ref", root)
    log = [yaml.safe_load(line) for line in (root / storage.RUN_LOG).read_text().splitlines()]
    assert log[-1]["skipped"] == written and log[-1]["written"] == LONG_CHUNKS - written


def test_sigterm_stops_cleanly_and_says_so(tmp_path):
    spec = tiny(tmp_path, name="term", **LONG)
    spec_path = tmp_path / "term.yaml"
    spec_path.write_text(yaml.safe_dump(spec))
    root = tmp_path / "term"
    proc = subprocess.Popen([sys.executable, "-m", "agents.campaign.cli", "run", str(spec_path), "--serial",
                             "--no-progress"], cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not storage.chunk_files(root) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    proc.terminate()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted: rerun the same command to resume" in err
    last = yaml.safe_load((root / storage.RUN_LOG).read_text().splitlines()[-1])
    assert last["interrupted"] is True and last["written"] == len(storage.chunk_files(root)) < LONG_CHUNKS
    assert not list(root.glob("policy=*/site=*/.tmp-*"))


@pytest.mark.parametrize("library", ["swallows", "wraps"])
def test_a_stop_is_not_lost_when_a_library_swallows_or_wraps_the_interrupt(tmp_path, reference, library):
    """SIGTERM's KeyboardInterrupt can land in any library's code, which may swallow it or wrap it in its own
    error (a chunk that raises is retried): the run still stops at that chunk and says it was interrupted."""
    spec = tiny(tmp_path)
    at = [c.key for c in make_chunks(load_spec(spec))].index(FLAKY_KEY)
    sent = []

    def chunk_fn(ctx, chunk):
        if chunk.key == FLAKY_KEY and not sent:
            sent.append(chunk.key)
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(5.0)  # the handler's KeyboardInterrupt lands in here
            except BaseException as exc:
                if library == "wraps":
                    raise RuntimeError("a library's own error") from exc
        return run_chunk(ctx, chunk)

    s = run_campaign(spec, executor="serial", progress=False, chunk_fn=chunk_fn)
    assert sent == [FLAKY_KEY] and s.interrupted and not s.failures
    assert s.written == (at + 1 if library == "swallows" else at)  # a wrapped stop is not charged to the chunk
    root = tmp_path / "tiny"
    assert storage.read_failures(root) == []
    s2 = run_campaign(spec, executor="serial", progress=False)
    assert s2.skipped == s.written and s2.written == 24 - s.written and not s2.interrupted
    assert_same_dataset(reference, root)


# --- failures -----------------------------------------------------------------------------------
BAD_KEY = "policy=nominal/site=1/e0.300000-b00001"
FLAKY_KEY = "policy=analytic/site=2/e0.100000-b00000"


def failing_chunk(log_dir, ctx, chunk):
    """Chunk BAD_KEY always raises; FLAKY_KEY raises on its first attempt only (attempts logged in log_dir)."""
    log_dir = Path(log_dir)
    if chunk.key in (BAD_KEY, FLAKY_KEY):
        log = log_dir / chunk.key.replace("/", "_")
        with open(log, "a") as fh:
            fh.write("attempt\n")
        n = len(log.read_text().splitlines())
        if chunk.key == BAD_KEY or n == 1:
            raise RuntimeError(f"injected failure of {chunk.key}, attempt {n}")
    return run_chunk(ctx, chunk)


@pytest.mark.parametrize("executor", ["serial", "local", "ray"])
def test_a_failing_chunk_is_retried_then_reported_while_the_rest_goes_on(tmp_path, reference, executor, request):
    if executor == "ray":
        request.getfixturevalue("ray_2cpu")
    logs = tmp_path / "logs"
    logs.mkdir()
    spec = tiny(tmp_path, retries=2)
    s = run_campaign(spec, executor=executor, workers=2, chunk_fn=functools.partial(failing_chunk, str(logs)),
                     progress=False)
    assert s.written == 23 and len(s.failures) == 1
    f = s.failures[0]
    assert f["chunk"] == BAD_KEY and f["attempts"] == 3 and "injected failure" in f["error"]
    assert len((logs / BAD_KEY.replace("/", "_")).read_text().splitlines()) == 3  # 1 try + 2 retries
    assert len((logs / FLAKY_KEY.replace("/", "_")).read_text().splitlines()) == 2  # failed once, then written
    root = tmp_path / "tiny"
    assert [x["chunk"] for x in storage.read_failures(root)] == [BAD_KEY]
    assert BAD_KEY not in storage.written_keys(root) and FLAKY_KEY in storage.written_keys(root)
    # a rerun (the bug fixed) writes only the missing chunk, clears the report, and matches the reference
    s2 = run_campaign(spec, executor="serial", progress=False)
    assert (s2.skipped, s2.written, s2.failures) == (23, 1, [])
    assert storage.read_failures(root) == []
    assert_same_dataset(reference, root)


def crashing_chunk(ctx, chunk):
    """Chunk BAD_KEY kills its worker process outright (as a segfault or the OOM killer would)."""
    if chunk.key == BAD_KEY:
        os._exit(3)
    return run_chunk(ctx, chunk)


def test_a_chunk_that_kills_its_worker_is_found_and_reported_alone(tmp_path, reference):
    s = run_campaign(tiny(tmp_path, retries=1), executor="local", workers=2, chunk_fn=crashing_chunk, progress=False)
    assert s.written == 23 and [f["chunk"] for f in s.failures] == [BAD_KEY]  # no chunk in flight with it blamed
    assert s.failures[0]["attempts"] == 2 and "BrokenProcessPool" in s.failures[0]["error"]
    for key in storage.written_keys(tmp_path / "tiny"):
        assert file_digests(tmp_path / "tiny")[f"{key}.parquet"] == file_digests(reference)[f"{key}.parquet"]


# --- refusals and Ray as an option -------------------------------------------------------------
def test_another_spec_cannot_write_into_a_dataset(tmp_path, reference, capsys):
    path = tmp_path / "other.yaml"
    path.write_text(yaml.safe_dump(tiny(reference.parent, seed=12)))
    assert cli_main(["run", str(path), "--serial", "--no-progress"]) == 2
    assert "written by another spec" in capsys.readouterr().err


def test_without_ray_local_runs_and_says_how_to_get_ray(tmp_path, reference, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(tiny(tmp_path)))
    assert cli_main(["run", str(path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "Ray is not installed" in err and "tmgym[cluster]" in err and "--local" in err
    assert not (tmp_path / "tiny").exists()
    assert cli_main(["run", str(path), "--local", "--workers", "2", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "process pool" in err and "pip install 'tmgym[cluster]'" in err
    assert_same_dataset(reference, tmp_path / "tiny")
    assert cli_main(["status", str(path)]) == 0


def test_castalia_chunk_end_to_end(tmp_path):
    """One release on the real shape model (direct gravity: no field cache needed) through the whole path."""
    if not CASTALIA.exists():
        if os.environ.get("CI"):
            pytest.fail(f"shape model {CASTALIA} is missing (CI is set, so this cannot be skipped)")
        pytest.skip(f"shape model {CASTALIA} not available")
    body = {"kind": "polyhedron", "path": str(CASTALIA), "unit": "km", "mean_radius": 265.0, "density": 3000.0,
            "rotation_period": 68400.0, "field": "direct"}
    spec = tiny(tmp_path, name="cas", body=body, sites={"kind": "list", "sites": [[0, 90]]}, policies=["analytic"],
                restitution=[0.1], releases_per_site=1, chunk_size=1)
    s = run_campaign(spec, executor="serial", progress=False)
    assert s.written == 1
    root = tmp_path / "cas"
    assert storage.read_manifest(root)["body"]["sha256"] == hashlib.sha256(CASTALIA.read_bytes()).hexdigest()
    row = read_dataset(root).iloc[0]
    site = storage.read_sites(root).iloc[0]
    assert row["status"] == "settled" and np.isfinite(row["settling_time"]) and row["miss_distance"] < 200.0
    assert 200.0 < site["radius_m"] < 600.0  # a point of the scaled 265 m body
