"""The driver: skip written chunks, hand the rest to an executor, write results as they come back.

Executors (all over the same :func:`agents.campaign.worker.run_chunk`):

* ``"ray"`` (default) — Ray tasks, one CPU each. Without ``address`` (and without ``RAY_ADDRESS``
  in the environment) the run starts its own local Ray instance with ``workers`` CPUs (default: all
  cores), even when a cluster started by ``ray start`` runs on this machine: it never joins one
  silently, and says so when one is there. With ``address`` (or ``RAY_ADDRESS``) it joins that
  cluster and says so; ``workers`` then caps the chunks running at once. Ray retries a chunk
  that raises (``max_retries`` = spec.retries, ``retry_exceptions``) and reschedules work lost
  with a node; the number of tasks in flight is bounded with ``ray.wait``.
* ``"local"`` — a ``concurrent.futures.ProcessPoolExecutor`` (spawned processes, no Ray); a
  chunk that raises is resubmitted up to spec.retries times.
* ``"serial"`` — a plain loop in this process (the benchmark's baseline; debugging).

Results travel back to the driver, which alone writes the dataset (atomic renames), so a cluster
needs no shared file system and a kill loses only the chunks in flight. A chunk that still fails
after its retries is reported with its error while the others go on.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import pyarrow as pa
from tqdm.auto import tqdm

from . import storage
from .chunks import Chunk, make_chunks, site_coordinates
from .spec import CampaignSpec, load_spec
from .worker import (CampaignContext, build_body, cached_context, make_policy_for, run_chunk, set_threads,
                     site_table)

EXECUTORS = ("ray", "local", "serial")
RAY_MISSING = ("Ray is not installed. Install the cluster extra (pip install 'tmgym[cluster]', or "
               "`make venv`, which installs it), or run without Ray: tmgym-campaign run SPEC --local")
ChunkFn = Callable[[CampaignContext, Chunk], pa.Table]


@dataclass
class Outcome:
    """What came back for one chunk: its encoded Parquet file, or the error of its last attempt."""

    chunk: Chunk
    data: bytes | None
    error: str | None = None
    detail: str | None = None
    attempts: int = 1


@dataclass
class RunSummary:
    """The result of one ``run``."""

    name: str
    output_dir: Path
    executor: str
    n_chunks: int
    skipped: int = 0
    written: int = 0
    failures: list[dict[str, Any]] = field(default_factory=list)
    trajectories: int = 0
    wall_s: float = 0.0
    interrupted: bool = False
    ray: dict[str, Any] | None = None  # where a Ray run ran: address, joined (an existing cluster) or not, CPUs

    @property
    def complete(self) -> bool:
        return self.skipped + self.written == self.n_chunks

    @property
    def trajectories_per_s(self) -> float:
        return self.trajectories / self.wall_s if self.wall_s > 0 else 0.0


def ray_available() -> bool:
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def _error_text(exc: BaseException) -> tuple[str, str]:
    cause = getattr(exc, "cause", None)  # ray.exceptions.RayTaskError wraps the chunk's own exception
    base = cause if isinstance(cause, BaseException) else exc
    return f"{type(base).__name__}: {base}", "".join(traceback.format_exception(exc))[-4000:]


# --- executors ----------------------------------------------------------------------------------
def _work(fn: ChunkFn, ctx: CampaignContext, chunk: Chunk) -> bytes:
    """A chunk's work as a worker does it: run it, encode its file (so the driver only writes bytes)."""
    return storage.encode_chunk(chunk, fn(ctx, chunk))


def _serial(ctx: CampaignContext, chunks: list[Chunk], retries: int, fn: ChunkFn,
            stop: threading.Event | None = None, **_: Any) -> Iterator[Outcome]:
    for chunk in chunks:
        for attempt in range(1, retries + 2):
            try:
                yield Outcome(chunk, _work(fn, ctx, chunk), attempts=attempt)
                break
            except Exception as exc:  # noqa: BLE001 - reported, the others go on
                if stop is not None and stop.is_set():  # most likely the stop itself, wrapped by a library
                    raise KeyboardInterrupt("stop requested") from exc
                if attempt > retries:
                    yield Outcome(chunk, None, *_error_text(exc), attempts=attempt)


_WORKER_CTX: CampaignContext | None = None


def _pool_init(ctx: CampaignContext) -> None:
    global _WORKER_CTX
    set_threads(ctx.threads_per_worker)
    _WORKER_CTX = cached_context(ctx.key, lambda: ctx)


def _pool_task(fn: ChunkFn, chunk: Chunk) -> bytes:
    assert _WORKER_CTX is not None, "worker not initialised"
    return _work(fn, _WORKER_CTX, chunk)


def _local(ctx: CampaignContext, chunks: list[Chunk], retries: int, fn: ChunkFn, workers: int | None = None,
           **_: Any) -> Iterator[Outcome]:
    """A process pool; a chunk that raises is resubmitted. A worker that dies breaks the pool and every chunk
    in flight: those are then rerun one at a time on a new pool, so only the chunk that kills its worker is
    charged an attempt."""
    n = workers or len(os.sched_getaffinity(0))
    todo = list(reversed(chunks))
    suspects: list[Chunk] = []  # in flight when a worker died: rerun alone to find the one that did it
    attempts: dict[str, int] = {c.key: 0 for c in chunks}

    def new_pool() -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                                      initializer=_pool_init, initargs=(ctx,))

    def failed(c: Chunk, exc: BaseException) -> Iterator[Outcome]:
        attempts[c.key] += 1
        if attempts[c.key] <= retries:
            todo.append(c)
        else:
            yield Outcome(c, None, *_error_text(exc), attempts=attempts[c.key])

    pool = new_pool()
    pending: dict[cf.Future, Chunk] = {}

    def submit(c: Chunk) -> bool:
        try:
            pending[pool.submit(_pool_task, fn, c)] = c
            return True
        except cf.process.BrokenProcessPool:  # the pool broke since the last wait
            return False

    finished = False
    try:
        while todo or pending or suspects:
            ok = True
            if suspects and not pending:
                c = suspects.pop()
                if not (ok := submit(c)):
                    suspects.append(c)
            while ok and not suspects and todo and len(pending) < 2 * n:
                c = todo.pop()
                if not (ok := submit(c)):
                    todo.append(c)
            broken = not ok
            if pending:
                done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                alone = len(pending) == 1
                for fut in done:
                    c = pending.pop(fut)
                    try:
                        data = fut.result()
                    except cf.process.BrokenProcessPool as exc:
                        broken = True
                        if alone:  # it ran by itself: this chunk killed its worker
                            yield from failed(c, exc)
                        else:
                            suspects.append(c)
                    except Exception as exc:  # noqa: BLE001 - the chunk raised: retried, then reported
                        yield from failed(c, exc)
                    else:
                        yield Outcome(c, data, attempts=attempts[c.key] + 1)
            if broken:  # a worker died: the chunks still pending on this pool are lost with it
                suspects.extend(pending.values())
                pending.clear()
                pool.shutdown(wait=False, cancel_futures=True)
                pool = new_pool()
        finished = True
    finally:  # interrupted: drop what is queued, do not wait for the chunks in flight
        pool.shutdown(wait=finished, cancel_futures=True)


def _ray_task(key: str, ctx_holder: list, fn: ChunkFn, chunk: Chunk) -> bytes:
    import ray

    ctx = cached_context(key, lambda: ray.get(ctx_holder[0]))  # fetched once per worker process
    set_threads(ctx.threads_per_worker)
    return _work(fn, ctx, chunk)


def say(message: str) -> None:
    """A notice for the person running the campaign (stderr; stdout stays for data)."""
    print(f"tmgym-campaign: {message}", file=sys.stderr, flush=True)


def running_ray_cluster() -> str | None:
    """The address of the cluster a plain ``ray.init()`` would join on this machine (the last ``ray start``,
    if its GCS still runs), else None. Uses Ray's own lookup, which is private API: None if it moved."""
    try:
        from ray._private import services

        found = services.find_bootstrap_address(None)
        if found and found in services.find_gcs_addresses():
            return found
    except Exception:  # noqa: BLE001 - a notice only; Ray's internals may change
        return None
    return None


def _gcs_address(ray) -> str | None:
    try:
        return str(ray.get_runtime_context().gcs_address)
    except Exception:  # noqa: BLE001 - e.g. a Ray client connection (ray://) has none to show
        return None


def _n_cpus(n: int) -> str:
    return f"{n} CPU" if n == 1 else f"{n} CPUs"


def _cpus(ray) -> int:
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def _ray_address(address: str | None) -> tuple[str | None, str]:
    """The cluster to join and where its address came from: ``address``, else ``RAY_ADDRESS``, else none."""
    if address:
        return address, "--address"
    if os.environ.get("RAY_ADDRESS"):
        return os.environ["RAY_ADDRESS"], "RAY_ADDRESS"
    return None, ""


def _ray_init(address: str | None, workers: int | None) -> None:
    """Join the cluster at ``address``, or start a local instance of ``workers`` CPUs that joins nothing.

    ``ray.init`` installs Ray's own SIGTERM handler (``sys.exit``), so a SIGTERM while it connects
    arrives as SystemExit: it becomes the stop it was meant to be."""
    import ray

    try:
        if address:
            ray.init(address=address, log_to_driver=False)
            return
        other = running_ray_cluster()
        if other:
            say(f"a Ray cluster is running on this machine ({other}); this run does not join it but starts its "
                f"own local Ray instance{f' with {_n_cpus(workers)}' if workers else ''}. To run on that cluster "
                f"instead, pass --address {other}")
        ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False)
    except SystemExit as exc:
        if ray.is_initialized():
            ray.shutdown()
        if exc.code == signal.SIGTERM:
            raise KeyboardInterrupt(f"signal {signal.SIGTERM}") from None
        raise


def _connect_ray(workers: int | None, address: str | None, stopper: "_StopOnSignal | None") -> dict[str, Any]:
    """Connect this process to Ray as the module docstring says, and say how; returns what it did (for the
    run log). The run's own SIGTERM handler, which ``ray.init`` replaces, is put back."""
    import ray

    if ray.is_initialized():
        info = {"address": _gcs_address(ray), "joined": True, "started": False, "cpus": _cpus(ray),
                "max_in_flight": workers}
        if address and address != info["address"]:
            raise ValueError(f"address {address!r}: this process is already connected to Ray at {info['address']}; "
                             "leave address out to use that, or call ray.shutdown() first")
        say(f"using the Ray instance this process is already connected to ({info['address']}, "
            f"{_n_cpus(info['cpus'])}{f'; at most {workers} chunks at a time' if workers else ''})")
        return info
    address, source = _ray_address(address)
    try:
        _ray_init(address, workers)
    finally:
        if stopper is not None:
            stopper.install()
    info = {"address": _gcs_address(ray), "joined": bool(address), "started": not address, "cpus": _cpus(ray),
            "max_in_flight": workers if address else None}
    if address:
        say(f"joined the Ray cluster at {address} (from {source}): {_n_cpus(info['cpus'])}"
            + (f"; at most {workers} chunks at a time (--workers)" if workers else ""))
    else:
        say(f"started a local Ray instance with {_n_cpus(info['cpus'])} ({info['address']}); it stops with the run")
    return info


def _ray(ctx: CampaignContext, chunks: list[Chunk], retries: int, fn: ChunkFn, workers: int | None = None,
         address: str | None = None, stopper: "_StopOnSignal | None" = None, notes: dict | None = None,
         **_: Any) -> Iterator[Outcome]:
    import ray

    started_here = not ray.is_initialized()
    try:
        info = _connect_ray(workers, address, stopper)
        if notes is not None:
            notes["ray"] = info
        cap = info["max_in_flight"]  # below the cluster's CPUs it bounds the chunks running, so none queue
        in_flight = cap if cap is not None and cap < info["cpus"] else 2 * info["cpus"]
        remote = ray.remote(_ray_task).options(num_cpus=ctx.threads_per_worker, max_retries=retries,
                                               retry_exceptions=True)
        holder = [ray.put(ctx)]
        todo = list(reversed(chunks))
        pending: dict[Any, Chunk] = {}
        try:
            while todo or pending:
                while todo and len(pending) < in_flight:
                    c = todo.pop()
                    pending[remote.remote(ctx.key, holder, fn, c)] = c
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    c = pending.pop(ref)
                    try:
                        yield Outcome(c, ray.get(ref), attempts=1)
                    except Exception as exc:  # noqa: BLE001 - RayTaskError after Ray's own retries
                        yield Outcome(c, None, *_error_text(exc), attempts=retries + 1)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    finally:
        if started_here:
            ray.shutdown()  # disconnects from a joined cluster; stops an instance started here


_RUN = {"serial": _serial, "local": _local, "ray": _ray}


class _StopOnSignal:
    """SIGTERM and Ctrl-C stop a run: the handler records the stop, then raises KeyboardInterrupt.

    The exception can land inside any library's code, which may swallow it or wrap it in another
    error (a chunk that raises is retried), so the driver also checks the record between chunks:
    a stop is never lost, at worst it waits for the chunk at hand. Only the main thread can set
    handlers; elsewhere this does nothing and Ctrl-C behaves as Python's default.
    """

    SIGNALS = (signal.SIGTERM, signal.SIGINT)

    def __init__(self) -> None:
        self.event = threading.Event()
        self._old: dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        self.event.set()
        raise KeyboardInterrupt(f"signal {signum}")

    def check(self) -> None:
        """Raise KeyboardInterrupt if a stop was requested (and its exception went astray)."""
        if self.event.is_set():
            raise KeyboardInterrupt("stop requested")

    def install(self) -> None:
        """Put this handler (back) in place, e.g. after a library replaced it (``ray.init`` does)."""
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                old = signal.signal(sig, self._handle)
                self._old.setdefault(sig, old)

    def __enter__(self) -> "_StopOnSignal":
        self.install()
        return self

    def __exit__(self, *exc: Any) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


def _record(root: Path, out: Outcome, summary: RunSummary, bar: Any, t_start: float, stopper: _StopOnSignal) -> None:
    """Write one outcome (or report its failure) and update the summary and the progress bar.

    A failure that comes back after a stop was requested is not reported: it is most likely the
    stop itself, and the chunk, not written, runs again on resume."""
    if out.data is not None:
        storage.write_encoded(root, out.chunk, out.data)
        summary.written += 1
        summary.trajectories += out.chunk.n_releases
    else:
        stopper.check()
        summary.failures.append({"chunk": out.chunk.key, "error": out.error, "attempts": out.attempts,
                                 "traceback": out.detail, **out.chunk.as_dict()})
        bar.write(f"chunk {out.chunk.key} failed after {out.attempts} attempts: {out.error}")
    bar.update(1)
    rate = summary.trajectories / max(time.perf_counter() - t_start, 1e-9)
    bar.set_postfix_str(f"{rate:,.0f} traj/s" + (f", {len(summary.failures)} failed" if summary.failures else ""),
                        refresh=False)
    stopper.check()


# --- the driver ---------------------------------------------------------------------------------
def build_context(spec: CampaignSpec, threads_per_worker: int = 1) -> CampaignContext:
    """Build the body once and make every policy once (a bad model fails here, before any chunk runs)."""
    body = build_body(spec)
    lat, lon = site_coordinates(spec)
    env_config = spec.env_config_for(body, lat[0], lon[0], spec.restitution[0])
    for p in spec.policies:
        make_policy_for(spec, p.name, env_config)
    return CampaignContext(spec=spec, body=body, threads_per_worker=threads_per_worker)


def run_campaign(spec: "CampaignSpec | str | Path", *, executor: str = "ray", address: str | None = None,
                 workers: int | None = None, threads_per_worker: int = 1, progress: bool = True,
                 chunk_fn: ChunkFn = run_chunk, output_dir: "str | Path | None" = None,
                 max_chunks: int | None = None, context: CampaignContext | None = None) -> RunSummary:
    """Run (or resume) a campaign; see the module docstring.

    ``workers``: processes (``local``), CPUs of the Ray instance a run starts (default: all cores), or on a
    cluster it joins (``address``, ``RAY_ADDRESS``, a Ray connection this process already has) the most chunks
    running at once.
    ``threads_per_worker``: simulator threads per chunk (and CPUs per Ray task). ``chunk_fn``: the
    work of one chunk (tests inject failures with it). ``max_chunks``: stop after this many new
    chunks (a partial run; rerun to go on). ``context``: a :func:`build_context` of the same spec to
    reuse (skips building the body again, e.g. between benchmark repeats).
    """
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {list(EXECUTORS)}, got {executor!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if not isinstance(threads_per_worker, int) or threads_per_worker < 1:
        raise ValueError(f"threads_per_worker must be an integer >= 1, got {threads_per_worker!r}")
    if executor == "ray" and not ray_available():
        raise RuntimeError(RAY_MISSING)
    spec = load_spec(spec, output_dir=str(output_dir) if output_dir is not None else None)
    root = spec.output_path
    storage.prepare(root, spec)
    storage.remove_stale_temporaries(root)
    chunks = make_chunks(spec)
    done = storage.written_keys(root)
    todo = [c for c in chunks if c.key not in done]
    if max_chunks is not None:
        todo = todo[:max_chunks]
    summary = RunSummary(name=spec.name, output_dir=root, executor=executor, n_chunks=len(chunks),
                         skipped=len(chunks) - len([c for c in chunks if c.key not in done]))
    record: dict[str, Any] = {"started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "executor": executor,
                              "address": address, "code_version": storage.code_version(), "skipped": summary.skipped}
    t0 = time.perf_counter()
    if todo:
        if context is not None and context.key != spec.result_hash:
            raise ValueError("context: built for another spec (its result hash differs)")
        ctx = context if context is not None else build_context(spec, threads_per_worker)
        if not (root / storage.SITES).exists():
            lat, lon = site_coordinates(spec)
            storage.write_sites(root, site_table(ctx.body, lat, lon))
        bar = tqdm(total=len(chunks), initial=summary.skipped, unit="chunk", desc=spec.name, disable=not progress,
                   dynamic_ncols=True, smoothing=0.05)
        t_start = time.perf_counter()
        stopper = _StopOnSignal()
        notes: dict[str, Any] = {}
        try:
            with stopper:
                for out in _RUN[executor](ctx, todo, spec.retries, chunk_fn, workers=workers, address=address,
                                          stop=stopper.event, stopper=stopper, notes=notes):
                    _record(root, out, summary, bar, t_start, stopper)
        except KeyboardInterrupt:
            summary.interrupted = True
        finally:
            bar.close()
            summary.ray = notes.get("ray")
    summary.wall_s = time.perf_counter() - t0
    storage.write_failures(root, summary.failures)
    record.update(finished=time.strftime("%Y-%m-%dT%H:%M:%S%z"), written=summary.written,
                  failed=len(summary.failures), trajectories=summary.trajectories, wall_s=round(summary.wall_s, 3),
                  interrupted=summary.interrupted, **({"ray": summary.ray} if summary.ray else {}))
    storage.append_run_log(root, record)
    return summary
