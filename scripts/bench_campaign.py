"""Benchmark of campaigns (issue #7): local Ray against a plain single-process loop over the same chunks.

For each body (the nominal ellipsoid; Castalia scaled to 265 m when its shape file is there) one fixed
campaign — a Fibonacci lattice of sites, the analytic and nominal policies, e = 0.1, the paper's 10 m /
1 cm/s dispersion — is run, in the same invocation and interleaved, ``--repeats`` times each by:

* ``serial-1t``: ``run_campaign(executor="serial")`` with the simulator on one thread — the plain
  single-process loop over the chunks, i.e. one core: the baseline;
* ``ray``: ``run_campaign(executor="ray")`` on a local Ray instance with ``--workers`` CPUs (started once,
  before the timings; its start-up is reported apart);
* ``serial-2t`` (context): the same loop with the simulator's own 2 threads per batch.

The body is built once per body (``setup_s``: for a polyhedron, reading its precomputed field from the disk
cache, or building it the first time) and reused by every timed run; a Ray run still ships it to its
workers through the object store, inside the timing.

Every run writes a fresh dataset and all of them must be byte-identical (checked). Throughput is
trajectories per second of wall time including the driver's writes; the 2-core ideal is twice the
baseline. On a machine shared with other jobs the wall-clock ratio measures the cores left free as much
as Ray, so the CPU time of the whole process tree (driver, Ray's GCS and raylet, workers) is measured too:
CPU(Ray) / CPU(loop) is Ray's overhead, and workers / that ratio the speed-up 2 free cores would give. From the baseline's cost per trajectory (core-seconds) the script also estimates the
paper-on-scale survey: 10,000 sites x 4 policies x 1,000 releases on Castalia, plus the oracle's
per-site search (default agents.policies.OracleSettings), and the cluster size that finishes it in an hour.

    .venv/bin/python scripts/bench_campaign.py [--repeats 3] [--workers 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from tmgym.paths import shapes_dir

CASTALIA = shapes_dir() / "castalia.obj"
PAPER_SITES, PAPER_POLICIES, PAPER_RELEASES = 10_000, 4, 1_000


def bench_spec(body, n_sites: int, releases: int, chunk: int, out: Path) -> dict:
    return {"name": "bench", "body": body, "sites": {"kind": "lattice", "n_sites": n_sites},
            "policies": ["analytic", "nominal"], "restitution": [0.1], "releases_per_site": releases,
            "chunk_size": chunk, "seed": 0, "output_dir": str(out)}


def digest(root: Path) -> str:
    from agents.campaign import storage

    h = hashlib.sha256()
    for p in storage.chunk_files(root):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def cpu_seconds() -> float:
    """CPU time (user + system, s) of this process and every live process under it (Ray's GCS, raylet and
    workers), read from /proc (Linux)."""
    tick = os.sysconf("SC_CLK_TCK")
    parent, cpu = {}, {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parent[int(d.name)] = int(fields[1])  # ppid; utime and stime are fields 14 and 15 of stat
        cpu[int(d.name)] = (int(fields[11]) + int(fields[12])) / tick
    mine, me = set(), os.getpid()
    for pid in cpu:
        p = pid
        while p > 1 and p != me:
            p = parent.get(p, 0)
        if p == me:
            mine.add(pid)
    return sum(cpu[p] for p in mine)


def timed_run(spec: dict, executor: str, threads: int, workers: int, ctx=None) -> tuple[float, float, int, str]:
    """(wall s, CPU s of the whole process tree, trajectories, dataset digest) of one fresh run."""
    from agents.campaign import run_campaign

    os.environ["TMGYM_NUM_THREADS"] = str(threads)  # the driver's own simulator threads (serial runs)
    root = Path(spec["output_dir"])
    shutil.rmtree(root, ignore_errors=True)
    c = cpu_seconds()
    t = time.perf_counter()
    s = run_campaign(spec, executor=executor, workers=workers, progress=False, context=ctx)
    wall = time.perf_counter() - t
    cpu = cpu_seconds() - c
    assert s.complete and not s.failures, s
    d = digest(root)
    shutil.rmtree(root, ignore_errors=True)
    return wall, cpu, s.trajectories, d


def bench_body(label: str, body, n_sites: int, releases: int, chunk: int, repeats: int, workers: int,
               tmp: Path) -> dict:
    spec = bench_spec(body, n_sites, releases, chunk, tmp / label)
    from agents.campaign import load_spec
    from agents.campaign.runner import build_context

    n_traj = load_spec(spec).n_trajectories
    t = time.perf_counter()
    ctx = build_context(load_spec(spec))  # the body (and a polyhedron's field, from its cache): once, not timed
    setup_s = time.perf_counter() - t
    # warm-up: compiled code loaded, the body built (a polyhedron's field read from its cache), Ray workers up
    warm = {**spec, "sites": {"kind": "lattice", "n_sites": 4}, "releases_per_site": min(releases, 20),
            "chunk_size": min(chunk, 20), "output_dir": str(tmp / f"{label}-warm")}
    for ex in ("serial", "ray"):
        timed_run(warm, ex, 1, workers)
    runs: dict[str, list[float]] = {"serial-1t": [], "ray": [], "serial-2t": []}
    cpus: dict[str, list[float]] = {k: [] for k in runs}
    digests = set()
    for _ in range(repeats):  # interleaved, so the machine's load falls on all alike
        for name, ex, th in (("serial-1t", "serial", 1), ("ray", "ray", 1), ("serial-2t", "serial", 2)):
            wall, cpu, n, d = timed_run(spec, ex, th, workers, ctx)
            assert n == n_traj
            runs[name].append(wall)
            cpus[name].append(cpu)
            digests.add(d)
    assert len(digests) == 1, "executors disagree: the datasets differ"
    med = {k: statistics.median(v) for k, v in runs.items()}
    return {"body": label, "sites": n_sites, "policies": 2, "releases_per_site": releases, "chunk_size": chunk,
            "chunks": n_sites * 2 * -(-releases // chunk), "trajectories": n_traj, "setup_s": setup_s, "walls_s": runs,
            "median_s": med, "traj_per_s": {k: n_traj / v for k, v in med.items()},
            "ray_over_serial": med["serial-1t"] / med["ray"],
            "ray_ratios_per_repeat": [s / r for s, r in zip(runs["serial-1t"], runs["ray"])],
            "core_s_per_trajectory": med["serial-1t"] / n_traj, "datasets_identical": True,
            "cpu_s": cpus, "median_cpu_s": {k: statistics.median(v) for k, v in cpus.items()},
            # CPU the Ray run spends (all its processes) per CPU the plain loop spends: Ray's overhead, which
            # other jobs on the machine do not inflate; 2 free cores would give about workers / this speed-up
            "ray_cpu_over_serial_cpu": statistics.median(cpus["ray"]) / statistics.median(cpus["serial-1t"])}


def oracle_search_cost(body, repeats: int) -> dict:
    """Cost per simulation (1 thread) of the oracle's CMA-ES search at one site, e = 0.1, measured with a small
    budget; the default budget's count of simulations per site (an upper bound: no early stop) scales it."""
    from agents.campaign.spec import load_spec
    from agents.campaign.worker import build_body
    from agents.policies import OracleSettings
    from agents.policies.oracle import OraclePolicy

    os.environ["TMGYM_NUM_THREADS"] = "1"
    spec = load_spec(bench_spec(body, 1, 1, 1, Path(tempfile.gettempdir()) / "unused"))
    b = build_body(spec)
    small = OracleSettings(samples=32, population=8, iterations=2)
    walls, sims = [], []
    for i in range(repeats):
        lon = 30.0 + 40.0 * i
        cfg = spec.env_config_for(b, 20.0, lon, 0.1)
        o = OraclePolicy(cfg, settings=small, progress=False)
        t = time.perf_counter()
        sol = o.solve(20.0, lon, 0.1)
        walls.append(time.perf_counter() - t)
        sims.append(sol.simulated)
    d = OracleSettings()
    per_site = d.iterations * d.population * d.samples + d.samples
    return {"measured_settings": {"samples": 32, "population": 8, "iterations": 2}, "measured_simulations": sims,
            "walls_s": walls, "core_s_per_simulation": statistics.median(w / n for w, n in zip(walls, sims)),
            "simulations_per_site": per_site, "default_settings": {"samples": d.samples, "population": d.population,
                                                                   "iterations": d.iterations}}


def paper_estimate(c_traj: float, oracle_sims: int, c_oracle: float, efficiency: float) -> dict:
    evals = PAPER_SITES * PAPER_POLICIES * PAPER_RELEASES
    eval_core_h = evals * c_traj / 3600
    oracle_core_h = PAPER_SITES * oracle_sims * c_oracle / 3600
    return {"evaluation_trajectories": evals, "evaluation_core_hours": eval_core_h,
            "oracle_simulations": PAPER_SITES * oracle_sims, "oracle_core_hours": oracle_core_h,
            "cores_for_1h_evaluation_only": eval_core_h / efficiency,
            "cores_for_1h_with_oracle": (eval_core_h + oracle_core_h) / efficiency, "assumed_efficiency": efficiency}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2, help="CPUs of the local Ray instance")
    ap.add_argument("--nominal-sites", type=int, default=40)
    ap.add_argument("--nominal-releases", type=int, default=1000, help="also the chunk size")
    ap.add_argument("--castalia-sites", type=int, default=16)
    ap.add_argument("--castalia-releases", type=int, default=100, help="also the chunk size")
    ap.add_argument("--oracle-repeats", type=int, default=2)
    ap.add_argument("--json", type=Path, help="also write the results here")
    args = ap.parse_args()
    for name in ("repeats", "workers", "nominal_sites", "nominal_releases", "castalia_sites", "castalia_releases"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be >= 1")

    import ray

    load0 = os.getloadavg()
    t = time.perf_counter()
    ray.init(address="local", num_cpus=args.workers, include_dashboard=False, log_to_driver=False)
    ray_start = time.perf_counter() - t
    results = {"machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
               "ray_version": ray.__version__, "ray_start_s": ray_start, "workers": args.workers, "bodies": []}
    castalia = {"kind": "polyhedron", "path": str(CASTALIA), "unit": "km", "mean_radius": 265.0, "density": 3000.0,
                "rotation_period_hours": 19.0, "field": "grid"}
    with tempfile.TemporaryDirectory(prefix="bench_campaign_") as tmp:
        results["bodies"].append(bench_body("nominal", "nominal", args.nominal_sites, args.nominal_releases,
                                            args.nominal_releases, args.repeats, args.workers, Path(tmp)))
        if CASTALIA.exists():
            results["bodies"].append(bench_body("castalia", castalia, args.castalia_sites, args.castalia_releases,
                                                args.castalia_releases, args.repeats, args.workers, Path(tmp)))
    ray.shutdown()
    if CASTALIA.exists() and args.oracle_repeats > 0:
        results["oracle_castalia"] = oracle_search_cost(castalia, args.oracle_repeats)
    results["load_average"] = {"before": load0, "after": os.getloadavg()}
    cas = next((b for b in results["bodies"] if b["body"] == "castalia"), None)
    if cas and "oracle_castalia" in results:
        eff = min(1.0, 1.0 / cas["ray_cpu_over_serial_cpu"])  # CPU efficiency: what other jobs do not distort
        o = results["oracle_castalia"]
        results["paper_scale"] = paper_estimate(cas["core_s_per_trajectory"], o["simulations_per_site"],
                                                o["core_s_per_simulation"], eff)

    print(f"# {results['machine']}; Ray {results['ray_version']} started in {ray_start:.1f} s "
          f"({args.workers} CPUs); load average {load0[0]:.1f} -> {results['load_average']['after'][0]:.1f}")
    print("| body | chunks x releases | trajectories | serial 1 thread (traj/s) | local Ray, "
          f"{args.workers} workers (traj/s) | serial, 2 threads (traj/s) | Ray / serial (ideal {args.workers}) | "
          "per repeat | core-ms per trajectory | body set-up (s) | CPU: Ray / serial |")
    print("|---|---|---:|---:|---:|---:|---:|---|---:|---:|---:|")
    for b in results["bodies"]:
        tp = b["traj_per_s"]
        print(f"| {b['body']} | {b['chunks']} x {b['chunk_size']} | {b['trajectories']:,} | {tp['serial-1t']:,.0f} | "
              f"{tp['ray']:,.0f} | {tp['serial-2t']:,.0f} | {b['ray_over_serial']:.2f} | "
              f"{', '.join(f'{r:.2f}' for r in b['ray_ratios_per_repeat'])} | {1e3 * b['core_s_per_trajectory']:.2f} | "
              f"{b['setup_s']:.1f} | {b['ray_cpu_over_serial_cpu']:.3f} |")
    if "oracle_castalia" in results:
        o = results["oracle_castalia"]
        print(f"oracle search on Castalia: {1e3 * o['core_s_per_simulation']:.2f} core-ms per simulation (measured "
              f"with {o['measured_settings']}); the default budget {o['default_settings']} is "
              f"{o['simulations_per_site']:,} simulations per site and e = "
              f"{o['simulations_per_site'] * o['core_s_per_simulation'] / 60:.1f} core-minutes")
    if "paper_scale" in results:
        p = results["paper_scale"]
        print(f"paper scale ({PAPER_SITES:,} sites x {PAPER_POLICIES} policies x {PAPER_RELEASES:,} releases, "
              f"Castalia, e = 0.1): {p['evaluation_core_hours']:,.0f} core-hours of evaluation "
              f"-> {p['cores_for_1h_evaluation_only']:,.0f} cores for 1 h at the measured CPU efficiency "
              f"{p['assumed_efficiency']:.2f}; with the oracle's search ({p['oracle_simulations']:.3g} simulations, "
              f"{p['oracle_core_hours']:,.0f} core-hours): {p['cores_for_1h_with_oracle']:,.0f} cores")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
