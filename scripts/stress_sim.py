"""Stress the simulator with random releases (issue #17): slowest releases, statuses, rule violations.

For each body kind - ``ellipsoid`` (a new random ellipsoid per release: semi-axes 10 m - 5 km,
500-8000 kg/m^3, spin from 1000 h to 1.2 x breakup), ``embedded`` (the embedded contact binary with its
default precomputed field, spun at 1000 h, 19 h and 0.95 x breakup) and ``castalia`` (../shared/shapes/
castalia.obj with its default precomputed field, 2100 kg/m^3, spun at 1000 h, 4.07 h and 7200 s; skipped
when the file is absent) - it draws releases and options as tests/sim/test_properties.py does
(tests/sim/release_fuzz.py holds both the draws and the rules), runs each release in its own
``simulate`` call with the engine's default budgets, and times that call: wall clock and the CPU time of
the thread that runs it (simulate runs one release in the calling thread), which other processes on a busy
machine do not inflate. Each release is then checked against every documented rule.

Work is cut into chunks (``--chunk`` releases of one kind) run by ``--workers`` worker processes; each
finished chunk is written to ``OUT/chunks/`` at once, so an interrupted run keeps its finished chunks and
a rerun with the same ``--seed`` skips them. A release that runs past ``--release-limit`` seconds is
killed with its worker (reported as ``killed``, with its reproducer) and the chunk goes on in a fresh one.
At the end the ``--retime`` slowest releases per kind are run once more, one at a time, and
``OUT/summary.json`` and ``OUT/summary.md`` report status counts, wall-time percentiles, the slowest
releases and every rule broken, each with a line of Python that repeats the release.

    PYTHONPATH=$PWD .venv/bin/python scripts/stress_sim.py --n 100000 --kinds ellipsoid,embedded,castalia \\
        --seed 0 --workers 2 --out results/stress
    PYTHONPATH=$PWD .venv/bin/python scripts/stress_sim.py --seed 0 --replay ellipsoid:1234   # one release

Release i of a kind is drawn from ``numpy.random.default_rng([seed, kind, i])``: it does not depend on
chunking, workers or the order of work.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import platform
import subprocess
import sys
import time
from collections import Counter
from functools import lru_cache
from multiprocessing.connection import wait
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "sim"))

import release_fuzz as fz  # noqa: E402
from tmgym.constants import SECONDS_PER_HOUR  # noqa: E402

KINDS = ("ellipsoid", "embedded", "castalia")
MODES = ("down", "grazing", "any", "rest")
MODE_WEIGHTS = (0.35, 0.2, 0.35, 0.1)
RECORD_IMPACTS = 4096  # impacts stored per release for the rules (a release may have more; those go unchecked)
PERCENTILES = (50, 90, 99, 99.9, 100)


# --- drawing releases ------------------------------------------------------------------------------------


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


@lru_cache(maxsize=None)
def polyhedron_specs(kind: str) -> tuple[fz.BodySpec, ...]:
    """The spun variants of a polyhedral kind (default precomputed field)."""
    if kind == "embedded":
        at_rest = fz.BodySpec("embedded", 3000.0, None, grid=None).build()
        fast = fz.spin_period(1.0, fz.breakup_spin_rate(at_rest), 0.95)
        return tuple(fz.BodySpec("embedded", 3000.0, p) for p in (fz.SLOWEST_PERIOD, 19.0 * SECONDS_PER_HOUR, fast))
    if kind == "castalia":
        return tuple(fz.BodySpec("castalia", 2100.0, p) for p in (fz.SLOWEST_PERIOD, 4.07 * SECONDS_PER_HOUR, 7200.0))
    raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")


def draw_options(rng: np.random.Generator) -> fz.Options:
    """Restitution, friction, scale height and time limit, mixing the defaults, broad ranges and the extremes."""
    e = (0.0, rng.uniform(0.0, 1.0), 1.0 - _log_uniform(rng, 1e-6, 0.5), rng.uniform(0.0, 1.0))[rng.integers(4)]
    mu = (0.0, 0.0, rng.uniform(0.0, 1.0), _log_uniform(rng, 1e-6, 1e-2))[rng.integers(4)]
    h = 0.02 if rng.random() < 0.25 else _log_uniform(rng, 1e-3, 100.0)
    t = 86_400.0 if rng.random() < 0.25 else _log_uniform(rng, 10.0, 2e5)
    return fz.Options(float(min(e, np.nextafter(1.0, 0.0))), float(mu), h, t, record=RECORD_IMPACTS)


def draw_release(body, rng: np.random.Generator) -> tuple[fz.Release, np.ndarray, np.ndarray]:
    """A release above a uniformly random surface point (redrawn until it starts outside the body)."""
    for _ in range(1000):
        lat = math.degrees(math.asin(rng.uniform(-1.0, 1.0)))
        lon = rng.uniform(-180.0, 180.0)
        altitude = _log_uniform(rng, 1e-3, 2.0 * body.bounding_radius)
        mode = MODES[rng.choice(len(MODES), p=MODE_WEIGHTS)]
        speed = _log_uniform(rng, 1e-4, 3.0) * fz.circular_speed(body, lat, lon)
        rel = fz.Release(lat, lon, altitude, fz.velocity_enu(mode, speed, rng.uniform(0, 360), rng.uniform(-90, 90)))
        pos, vel = rel.state(body)
        if body.surface_function(pos) > 0.0:
            return rel, pos, vel
    raise RuntimeError("no release outside the body in 1000 draws")


def draw_case(kind: str, seed: int, index: int):
    """(spec, body, release, position, velocity, options) of release ``index`` of ``kind``."""
    rng = np.random.default_rng([seed, KINDS.index(kind), index])
    if kind == "ellipsoid":
        spec = fz.ellipsoid_spec(np.exp(rng.uniform(math.log(10.0), math.log(5000.0), 3)), rng.uniform(500.0, 8000.0),
                                 rng.uniform(), max_fraction=1.2)
    else:
        variants = polyhedron_specs(kind)
        spec = variants[rng.integers(len(variants))]
    body = spec.build()
    rel, pos, vel = draw_release(body, rng)
    return spec, body, rel, pos, vel, draw_options(rng)


# --- one release ------------------------------------------------------------------------------------------


def run_one(kind: str, seed: int, index: int) -> dict:
    """Draw, run (timed) and check release ``index``; a compact record of it."""
    spec, body, rel, pos, vel, opts = draw_case(kind, seed, index)
    rec: dict = {"i": index}
    wall, cpu = time.perf_counter(), time.thread_time()
    try:
        r = fz.run_release(body, pos, vel, opts)
    except Exception as exc:  # noqa: BLE001 - every failure is a finding to report
        rec.update(wall=time.perf_counter() - wall, cpu=time.thread_time() - cpu, status="error",
                   error=f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
        return rec
    rec.update(wall=time.perf_counter() - wall, cpu=time.thread_time() - cpu, status=r.status, n_steps=r.n_steps,
               n_impacts=r.n_impacts, final_time=r.final_time)
    bad = fz.violations(body, fz.surface_oracle(body), opts, r)
    if bad:
        rec["violations"] = bad
    return rec


def reproducer(kind: str, seed: int, index: int) -> str:
    spec, _, _, pos, vel, opts = draw_case(kind, seed, index)
    return fz.reproducer(spec, pos, vel, opts)


def warm_up(kind: str, seed: int) -> None:
    """Load compiled code and every body variant of ``kind`` before anything is timed."""
    specs = polyhedron_specs(kind) if kind != "ellipsoid" else (None,)
    for spec in specs:
        body = spec.build() if spec else fz.ellipsoid_spec((500.0, 400.0, 300.0), 2000.0, 0.5, 0.9).build()
        rel, pos, vel = draw_release(body, np.random.default_rng([seed, 99]))
        fz.run_release(body, pos, vel, fz.Options(0.5, max_time=100.0))


# --- workers ----------------------------------------------------------------------------------------------


def worker_main(conn, seed: int) -> None:
    """Run tasks (kind, chunk, lo, hi, start) from ``conn``: releases start..hi-1, each announced by ("start", i)
    and reported by ("done", record); ("chunk", None) when the task is complete."""
    warmed: set[str] = set()
    while True:
        task = conn.recv()
        if task is None:
            return
        kind, _chunk, _lo, hi, start = task
        if kind not in warmed:
            warm_up(kind, seed)
            warmed.add(kind)
        for i in range(start, hi):
            conn.send(("start", i))
            conn.send(("done", run_one(kind, seed, i)))
        conn.send(("chunk", None))


class Slot:
    """One worker process, the chunk it works on and the records of that chunk so far."""

    def __init__(self, ctx, seed: int):
        self.ctx, self.seed = ctx, seed
        self.task: tuple | None = None
        self.records: list[dict] = []
        self._spawn()

    def _spawn(self) -> None:
        self.conn, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=worker_main, args=(child, self.seed), daemon=True)
        self.proc.start()
        child.close()
        self.current: int | None = None  # the release running, and since when
        self.since = time.monotonic()

    def give(self, task: tuple, records: list[dict] | None = None) -> None:
        self.task, self.records = task, [] if records is None else records
        self.current, self.since = None, time.monotonic()
        self.conn.send(task)

    def restart_after(self, index: int, why: str) -> bool:
        """Kill the worker (a release ran past the limit, or the worker died), record release ``index`` as ``why``
        and go on after it in a fresh worker. True when that was the chunk's last release."""
        self.proc.kill()
        self.proc.join()
        self.records.append({"i": index, "status": why, "wall": time.monotonic() - self.since, "cpu": math.nan})
        kind, chunk, lo, hi, _ = self.task
        self._spawn()
        if index + 1 >= hi:
            return True
        self.give((kind, chunk, lo, hi, index + 1), self.records)
        return False

    def stop(self) -> None:
        try:
            self.conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self.proc.join(timeout=10)
        if self.proc.is_alive():
            self.proc.kill()


def chunk_path(out: Path, kind: str, seed: int, chunk: int) -> Path:
    return out / "chunks" / f"{kind}-seed{seed}-{chunk:05d}.json"


def write_chunk(out: Path, kind: str, seed: int, chunk: int, lo: int, hi: int, records: list[dict]) -> None:
    path = chunk_path(out, kind, seed, chunk)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"kind": kind, "seed": seed, "chunk": chunk, "lo": lo, "hi": hi,
                               "records": sorted(records, key=lambda r: r["i"])}))
    os.replace(tmp, path)


def read_chunk(out: Path, kind: str, seed: int, chunk: int, lo: int, hi: int) -> list[dict] | None:
    path = chunk_path(out, kind, seed, chunk)
    if not path.is_file():
        return None
    data = json.loads(path.read_text())
    return data["records"] if (data["lo"], data["hi"]) == (lo, hi) and len(data["records"]) == hi - lo else None


def run_all(kinds: list[str], n: int, seed: int, chunk: int, workers: int, limit: float, out: Path) -> None:
    """Run every chunk not already on disk; each chunk file is written as soon as it is complete."""
    from tqdm import tqdm

    tasks = []
    done = 0
    for kind in kinds:
        for c, lo in enumerate(range(0, n, chunk)):
            hi = min(lo + chunk, n)
            if read_chunk(out, kind, seed, c, lo, hi) is None:
                tasks.append((kind, c, lo, hi, lo))
            else:
                done += hi - lo
    bar = tqdm(total=n * len(kinds), initial=done, unit="release", smoothing=0.05)
    if not tasks:
        bar.close()
        return
    for kind in dict.fromkeys(t[0] for t in tasks):  # build (and cache) every field and compile before workers start
        warm_up(kind, seed)
    ctx = mp.get_context("spawn")
    slots = [Slot(ctx, seed) for _ in range(min(workers, len(tasks)))]
    for s in slots:
        s.give(tasks.pop(0))

    def finish(s: Slot) -> None:
        kind, c, lo, hi, _ = s.task
        write_chunk(out, kind, seed, c, lo, hi, s.records)
        if tasks:
            s.give(tasks.pop(0))
        else:
            s.task = None

    try:
        while any(s.task is not None for s in slots):
            for conn in wait([s.conn for s in slots if s.task is not None], timeout=1.0):
                s = next(s for s in slots if s.conn is conn)
                while s.task is not None and s.conn.poll():
                    try:
                        what, payload = s.conn.recv()
                    except (EOFError, OSError):  # the worker died inside a release
                        bar.update(1)
                        if s.restart_after(s.current if s.current is not None else s.task[4], "crashed"):
                            finish(s)
                        break
                    if what == "start":
                        s.current, s.since = payload, time.monotonic()
                    elif what == "done":
                        s.records.append(payload)
                        s.current = None
                        bar.update(1)
                    else:
                        finish(s)
            now = time.monotonic()
            for s in slots:
                if s.task is not None and s.current is not None and now - s.since > limit:
                    bar.update(1)
                    if s.restart_after(s.current, "killed"):
                        finish(s)
    finally:
        for s in slots:
            s.stop()
        bar.close()


# --- the report -------------------------------------------------------------------------------------------


def machine() -> dict:
    model = ""
    try:
        model = next(line.split(":", 1)[1].strip() for line in subprocess.run(
            ["lscpu"], capture_output=True, text=True).stdout.splitlines() if line.startswith("Model name"))
    except (OSError, StopIteration):
        model = platform.processor()
    return {"cpu": model, "cores": os.cpu_count(), "load_average": os.getloadavg(), "python": platform.python_version()}


def summarize(kinds: list[str], n: int, seed: int, chunk: int, workers: int, top: int, retime: int,
              out: Path, elapsed: float) -> dict:
    summary: dict = {"n_per_kind": n, "seed": seed, "workers": workers, "machine": machine(),
                     "engine": {"statuses": sorted(fz.DOCUMENTED_STATUSES),
                                "budget_keywords": sorted(k for k in ("max_steps", "max_impacts", "max_slide_steps")
                                                          if k in fz.SIMULATE_KEYWORDS)},
                     "elapsed_s": elapsed, "kinds": {}}
    for kind in kinds:
        recs = []
        for c, lo in enumerate(range(0, n, chunk)):
            recs += read_chunk(out, kind, seed, c, lo, min(lo + chunk, n)) or []
        if recs:
            summary["kinds"][kind] = summarize_kind(kind, seed, recs, top, retime, workers)
    return summary


def summarize_kind(kind: str, seed: int, recs: list[dict], top: int, retime: int, workers: int) -> dict:
    wall = np.array([r["wall"] for r in recs])
    cpu = np.array([r["cpu"] for r in recs])
    finite_cpu = cpu[np.isfinite(cpu)]
    rules: dict[str, dict] = {}
    for r in recs:
        for rule in sorted({fz.rule_of(v) for v in r.get("violations", [])}):
            entry = rules.setdefault(rule, {"releases": 0, "first": r["i"]})
            entry["releases"] += 1
    for rule, entry in rules.items():
        first = next(r for r in recs if r["i"] == entry["first"])
        entry["message"] = next(v for v in first["violations"] if fz.rule_of(v) == rule)
        entry["reproducer"] = reproducer(kind, seed, entry["first"])
    errors: dict[str, dict] = {}
    for r in recs:
        if "error" in r:
            entry = errors.setdefault(r["error"], {"releases": 0, "first": r["i"]})
            entry["releases"] += 1
    for msg, entry in errors.items():
        entry["reproducer"] = reproducer(kind, seed, entry["first"])
    order = sorted(recs, key=lambda r: -(r["cpu"] if math.isfinite(r["cpu"]) else math.inf))
    if retime > 0:
        warm_up(kind, seed)
    slowest = []
    for k, r in enumerate(order[:top]):
        item = {key: r.get(key) for key in ("i", "status", "wall", "cpu", "n_steps", "n_impacts", "final_time")}
        item["reproducer"] = reproducer(kind, seed, r["i"])
        if k < retime and math.isfinite(r["cpu"]):
            again = run_one(kind, seed, r["i"])
            item["retimed_wall"], item["retimed_cpu"] = again["wall"], again["cpu"]
        slowest.append(item)
    return {
        "releases": len(recs),
        "statuses": dict(Counter(r["status"] for r in recs).most_common()),
        "wall_s": {f"p{p:g}": float(np.percentile(wall, p)) for p in PERCENTILES},
        "cpu_s": {f"p{p:g}": float(np.percentile(finite_cpu, p)) for p in PERCENTILES} if len(finite_cpu) else {},
        "wall_total_s": float(wall.sum()),
        "releases_with_violations": sum(1 for r in recs if r.get("violations")),
        "rules_broken": dict(sorted(rules.items(), key=lambda kv: -kv[1]["releases"])),
        "errors": errors,
        "slowest": slowest,
        "estimated_s_per_100k": float(wall.mean() * 100_000 / max(workers, 1)),
        "estimated_cpu_s_per_100k": float(finite_cpu.mean() * 100_000) if len(finite_cpu) else math.nan,
    }


def markdown(summary: dict) -> str:
    m = summary["machine"]
    lines = [f"# Stress run: {summary['n_per_kind']:,} releases per kind, seed {summary['seed']}", "",
             f"Machine: {m['cpu']}, {m['cores']} cores (load average {m['load_average'][0]:.1f} at the end); "
             f"{summary['workers']} worker(s); {summary['elapsed_s']:.0f} s. Engine statuses "
             f"{', '.join(summary['engine']['statuses'])}; budgets {', '.join(summary['engine']['budget_keywords'])}.",
             ""]
    for kind, k in summary["kinds"].items():
        lines += [f"## {kind}: {k['releases']:,} releases", "",
                  "Statuses: " + ", ".join(f"{s} {c:,}" for s, c in k["statuses"].items()) + ".", "",
                  "| time per release (s) | " + " | ".join(k["wall_s"]) + " |",
                  "| --- |" + " ---: |" * len(k["wall_s"]),
                  "| wall | " + " | ".join(f"{v:.3g}" for v in k["wall_s"].values()) + " |",
                  "| CPU | " + " | ".join(f"{v:.3g}" for v in k["cpu_s"].values()) + " |", "",
                  f"Estimated time for 100,000 releases of this kind: {k['estimated_s_per_100k'] / 3600:.1f} h wall "
                  f"with {summary['workers']} worker(s) at this run's load, {k['estimated_cpu_s_per_100k'] / 3600:.1f} "
                  f"CPU-hours (simulate calls only).", "",
                  f"Releases breaking a rule: {k['releases_with_violations']:,}.", ""]
        if k["rules_broken"]:
            lines += ["| rule | releases | first message |", "| --- | ---: | --- |"]
            lines += [f"| {rule} | {e['releases']:,} | {e['message'][:160]} |" for rule, e in k["rules_broken"].items()]
            lines.append("")
            lines += [f"- `{rule}` (release {e['first']}): `{e['reproducer']}`"
                      for rule, e in k["rules_broken"].items()]
            lines.append("")
        if k["errors"]:
            lines += ["| error | releases |", "| --- | ---: |"]
            lines += [f"| {msg[:160]} | {e['releases']:,} |" for msg, e in k["errors"].items()]
            lines.append("")
            lines += [f"- release {e['first']}: `{e['reproducer']}`" for e in k["errors"].values()]
            lines.append("")
        lines += ["Slowest releases (CPU s; retimed alone where given):", "",
                  "| release | status | steps | impacts | wall | CPU | retimed wall | retimed CPU |",
                  "| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for s in k["slowest"]:
            again = f"{s.get('retimed_wall', math.nan):.3g} | {s.get('retimed_cpu', math.nan):.3g}"
            lines.append(f"| {s['i']} | {s['status']} | {s['n_steps']} | {s['n_impacts']} | {s['wall']:.3g} | "
                         f"{s['cpu']:.3g} | {again} |")
        lines.append("")
        lines += [f"- {s['i']}: `{s['reproducer']}`" for s in k["slowest"][:5]]
        lines.append("")
    return "\n".join(lines)


# --- command line -----------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000, help="releases per body kind (default 100,000)")
    ap.add_argument("--kinds", default="ellipsoid,embedded,castalia", help="comma-separated: " + ", ".join(KINDS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("results/stress"), help="folder for chunks and the summary")
    ap.add_argument("--chunk", type=int, default=500, help="releases per chunk file")
    ap.add_argument("--workers", type=int, default=1, help="worker processes (each times one release at a time)")
    ap.add_argument("--release-limit", type=float, default=600.0, help="kill a release after this many seconds")
    ap.add_argument("--top", type=int, default=20, help="slowest releases reported per kind")
    ap.add_argument("--retime", type=int, default=5, help="of those, rerun this many alone to confirm their time")
    ap.add_argument("--replay", metavar="KIND:INDEX", help="run one release, print it and its findings, and stop")
    args = ap.parse_args(argv)
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    for k in kinds:
        if k not in KINDS:
            ap.error(f"--kinds: {k!r} is not one of {', '.join(KINDS)}")
    for name in ("n", "chunk", "workers"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} must be at least 1, got {getattr(args, name)}")
    if not args.release_limit > 0:
        ap.error(f"--release-limit must be > 0 s, got {args.release_limit}")
    if args.replay:
        kind, _, index = args.replay.partition(":")
        if kind not in KINDS or not index.isdigit():
            ap.error(f"--replay must be KIND:INDEX with KIND one of {', '.join(KINDS)}, got {args.replay!r}")
        warm_up(kind, args.seed)
        print(reproducer(kind, args.seed, int(index)))
        print(json.dumps(run_one(kind, args.seed, int(index)), indent=1))
        return
    if "castalia" in kinds and not fz.CASTALIA.is_file():
        print(f"skipping castalia: {fz.CASTALIA} not found", file=sys.stderr)
        kinds.remove("castalia")
    out = args.out.resolve()
    started = time.monotonic()
    run_all(kinds, args.n, args.seed, args.chunk, args.workers, args.release_limit, out)
    summary = summarize(kinds, args.n, args.seed, args.chunk, args.workers, args.top, args.retime, out,
                        time.monotonic() - started)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    (out / "summary.md").write_text(markdown(summary))
    print(markdown(summary))
    print(f"wrote {out / 'summary.json'} and {out / 'summary.md'}")


if __name__ == "__main__":
    main()
