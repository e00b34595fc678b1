"""Running campaigns: the same dataset from one process, a process pool, local Ray or a resumed kill;
failing chunks retried then reported; Ray optional; the numbers checked against direct simulation."""

from __future__ import annotations

import functools
import hashlib
import os
import re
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

from campaign_helpers import require, start_ray_head, stop_ray_head
from shape_models import shape_model

REPO = Path(__file__).resolve().parents[2]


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
def ray_head():
    """A real 2-CPU Ray cluster (``ray start --head``) in a private folder, stopped at the end of the module."""
    head = start_ray_head(num_cpus=2)
    try:
        yield head
    finally:
        stop_ray_head(head)


@pytest.fixture(scope="module")
def ray_2cpu(ray_head):
    """This process connected to :func:`ray_head` (one cluster start serves every Ray test here)."""
    ray = require("ray")
    if ray.is_initialized():
        ray.shutdown()
    ray.init(address=ray_head.address, log_to_driver=False)
    # the failure-injecting chunk functions below live in this test module; ship them by value
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield ray
    ray.shutdown()


def test_an_optional_package_is_required_under_ci(monkeypatch):
    """Without CI a missing optional package (ray, polyhedral_gravity) skips its tests; under CI it fails them."""
    import campaign_helpers

    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI is set"):
        campaign_helpers.require("no_such_package_tmgym")
    monkeypatch.delenv("CI")
    with pytest.raises(pytest.skip.Exception):
        campaign_helpers.require("no_such_package_tmgym")
    assert campaign_helpers.require("yaml") is yaml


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


@pytest.mark.slow
def test_local_ray_with_two_workers_gives_the_same_dataset(tmp_path, reference, ray_2cpu):
    s = run_campaign(tiny(tmp_path), executor="ray", progress=False)
    assert s.written == 24 and not s.failures
    assert s.ray["joined"] is True and s.ray["cpus"] == 2
    assert_same_dataset(reference, tmp_path / "tiny")


def timed_chunk(log_dir, ctx, chunk):
    """run_chunk, logging when it started and ended (one file per chunk, written by whichever worker ran it)."""
    t0 = time.time()
    table = run_chunk(ctx, chunk)
    (Path(log_dir) / chunk.key.replace("/", "_")).write_text(f"{t0!r} {time.time()!r}")
    return table


@pytest.mark.slow  # starts a 2-CPU Ray cluster and runs chunks on it: ~50 s on 2 cores
def test_workers_caps_the_chunks_running_at_once_on_a_cluster(tmp_path, ray_2cpu):
    """On a 2-CPU cluster, workers=1 runs one chunk at a time: no two chunks' run times overlap."""
    logs = tmp_path / "logs"
    logs.mkdir()
    spec = tiny(tmp_path, policies=["analytic"], restitution=[0.1])  # 6 chunks
    s = run_campaign(spec, executor="ray", workers=1, chunk_fn=functools.partial(timed_chunk, str(logs)),
                     progress=False)
    assert s.written == 6 and s.ray["max_in_flight"] == 1
    spans = sorted(tuple(map(float, f.read_text().split())) for f in logs.iterdir())
    assert len(spans) == 6
    assert all(end <= start for (_, end), (start, _) in zip(spans, spans[1:])), spans


@pytest.mark.slow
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


SUMMARY_LINE = re.compile(r"^(\d+) chunks written, 0 already there, 0 failed, (\d+) left; ", re.M)


def stop_mid_run(tmp_path: Path, name: str, args: list[str], env: dict | None = None, timeout_s: float = 300.0):
    """``tmgym-campaign run`` of the LONG spec in a subprocess, sent SIGTERM (as ``kill PID``) once its first
    chunk file is there: (exit status, stderr, the last run-log record, chunk files written)."""
    spec_path = tmp_path / f"{name}.yaml"
    spec_path.write_text(yaml.safe_dump(tiny(tmp_path, name=name, **LONG)))
    root, err_path = tmp_path / name, tmp_path / f"{name}.err"
    with open(err_path, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "agents.campaign.cli", "run", str(spec_path), "--no-progress",
                                 *args], cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=err,
                                start_new_session=True)
    try:
        deadline = time.monotonic() + timeout_s
        while not storage.chunk_files(root) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.002)
        assert proc.poll() is None, f"the run ended before the stop:\n{err_path.read_text()}"
        assert storage.chunk_files(root), f"no chunk written in {timeout_s:.0f} s:\n{err_path.read_text()}"
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:  # it did not stop: end it and everything it started, then fail below
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    text = err_path.read_text()
    assert (root / storage.RUN_LOG).is_file(), f"the driver died without its run log (exit {proc.returncode}):\n{text}"
    last = yaml.safe_load((root / storage.RUN_LOG).read_text().splitlines()[-1])
    assert not list(root.glob("policy=*/site=*/.tmp-*"))
    return proc.returncode, text, last, len(storage.chunk_files(root))


@pytest.mark.parametrize("backend", ["serial", pytest.param("process-pool", marks=pytest.mark.slow),
                                     pytest.param("ray-own-instance", marks=pytest.mark.slow),
                                     pytest.param("ray-address", marks=pytest.mark.slow)])
def test_sigterm_stops_cleanly_and_says_so(tmp_path, backend, request):
    """SIGTERM stops every backend cleanly: exit 130, the summary line, the resume hint, the run log, no traceback
    (issue #17: under --address Ray's own SIGTERM handler killed the driver with a trace and no summary). With a
    Ray cluster running on the machine, a run without --address starts its own instance with the --workers it
    was given (Ray refused num_cpus) and says that cluster is there and how to use it, instead of joining it."""
    head = request.getfixturevalue("ray_head") if backend.startswith("ray") else None
    args = {"serial": ["--serial"], "process-pool": ["--local", "--workers", "2"],
            "ray-own-instance": ["--workers", "1"], "ray-address": ["--address", head.address if head else ""]}[backend]
    code, err, last, written = stop_mid_run(tmp_path, "term", args, env=head.env if head else None)
    assert code == 130, err
    assert "interrupted: rerun the same command to resume" in err and "Traceback" not in err, err
    m = SUMMARY_LINE.search(err)
    assert m, err
    assert int(m.group(1)) == written == last["written"] and 1 <= written < LONG_CHUNKS
    assert int(m.group(2)) == LONG_CHUNKS - written
    assert last["interrupted"] is True and last["failed"] == 0
    if backend == "ray-address":
        assert f"joined the Ray cluster at {head.address} (from --address): 2 CPUs" in err, err
        assert last["ray"]["address"] == head.address and last["ray"]["joined"] is True
    elif backend == "ray-own-instance":
        assert f"a Ray cluster is running on this machine ({head.address})" in err, err
        assert f"pass --address {head.address}" in err and "started a local Ray instance with 1 CPU (" in err, err
        assert last["ray"]["joined"] is False and last["ray"]["cpus"] == 1
        assert last["ray"]["address"] != head.address
    else:
        assert "ray" not in last


@pytest.mark.parametrize("address, env_address, workers, init_kwargs, words", [
    (None, None, None, {"address": "local", "num_cpus": None}, "does not join it"),
    (None, None, 2, {"address": "local", "num_cpus": 2}, "own local Ray instance with 2 CPUs"),
    ("10.0.0.2:6379", None, 2, {"address": "10.0.0.2:6379"}, "at most 2 chunks at a time (--workers)"),
    (None, "10.0.0.3:6379", None, {"address": "10.0.0.3:6379"}, "joined the Ray cluster at 10.0.0.3:6379 (from "
                                                                 "RAY_ADDRESS)"),
])
def test_how_a_run_connects_to_ray(monkeypatch, capsys, address, env_address, workers, init_kwargs, words):
    """The connection decision on its own (ray.init replaced, a cluster reported running at 10.0.0.1:6379): without
    an address a run starts its own instance with the --workers CPUs, an address (--address, else RAY_ADDRESS) is
    joined with --workers as the cap on chunks at once, and each is said; a SIGTERM inside ray.init is a stop."""
    ray = require("ray")
    from agents.campaign import runner

    calls = []
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", lambda **kw: calls.append(kw))
    monkeypatch.setattr(runner, "_cpus", lambda ray: 7)
    monkeypatch.setattr(runner, "_gcs_address", lambda ray: "10.9.9.9:1")
    monkeypatch.setattr(runner, "running_ray_cluster", lambda: "10.0.0.1:6379")
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    if env_address:
        monkeypatch.setenv("RAY_ADDRESS", env_address)
    info = runner._connect_ray(workers, address, None)
    assert len(calls) == 1 and {k: calls[0].get(k) for k in init_kwargs} == init_kwargs
    if init_kwargs["address"] != "local":
        assert "num_cpus" not in calls[0]  # Ray refuses num_cpus when it joins a cluster
    err = capsys.readouterr().err
    assert words in err, err
    joined = init_kwargs["address"] != "local"
    assert info["joined"] is joined and info["max_in_flight"] == (workers if joined else None)
    if not joined:
        assert "pass --address 10.0.0.1:6379" in err and "started a local Ray instance with 7 CPUs" in err

    def sigterm_while_connecting(**kw):
        sys.exit(signal.SIGTERM)  # what Ray's own handler, installed by ray.init, does

    monkeypatch.setattr(ray, "init", sigterm_while_connecting)
    with pytest.raises(KeyboardInterrupt):
        runner._connect_ray(workers, address, None)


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


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow  # ~2.5 min on a fresh machine: compiles the direct-sum engine and runs a 4,092-face direct sum
def test_castalia_chunk_end_to_end(tmp_path):
    """One release on the real shape model (direct gravity: no field cache needed) through the whole path."""
    castalia = shape_model("castalia.obj")
    body = {"kind": "polyhedron", "path": str(castalia), "unit": "km", "mean_radius": 265.0, "density": 3000.0,
            "rotation_period": 68400.0, "field": "direct"}
    spec = tiny(tmp_path, name="cas", body=body, sites={"kind": "list", "sites": [[0, 90]]}, policies=["analytic"],
                restitution=[0.1], releases_per_site=1, chunk_size=1)
    s = run_campaign(spec, executor="serial", progress=False)
    assert s.written == 1
    root = tmp_path / "cas"
    assert storage.read_manifest(root)["body"]["sha256"] == hashlib.sha256(castalia.read_bytes()).hexdigest()
    row = read_dataset(root).iloc[0]
    site = storage.read_sites(root).iloc[0]
    assert row["status"] == "settled" and np.isfinite(row["settling_time"]) and row["miss_distance"] < 200.0
    assert 200.0 < site["radius_m"] < 600.0  # a point of the scaled 265 m body
