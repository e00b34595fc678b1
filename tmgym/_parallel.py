"""Run a compiled, GIL-free kernel over index chunks on a thread pool.

numba's ``prange`` cannot capture the nested NamedTuples that describe a body, so batched
kernels are written as ``kernel(..., lo, hi)`` over a slice with ``nogil=True`` and spread
here over threads. Chunks are handed out dynamically, which balances trajectories of very
different lengths better than a static split.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

_POOL: ThreadPoolExecutor | None = None


def default_threads() -> int:
    """Threads to use: ``TMGYM_NUM_THREADS`` if set, else the CPUs this process may run on."""
    env = os.environ.get("TMGYM_NUM_THREADS")
    if env:
        n = int(env)
        if n < 1:
            raise ValueError(f"TMGYM_NUM_THREADS must be >= 1, got {env!r}")
        return n
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


def _pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max_workers=default_threads(), thread_name_prefix="tmgym")
    return _POOL


def run_chunked(kernel: Callable[[int, int], None], n: int, chunk: int | None = None,
                n_threads: int | None = None) -> None:
    """Call ``kernel(lo, hi)`` over [0, n) in chunks, in parallel when it pays."""
    threads = default_threads() if n_threads is None else n_threads
    if threads <= 1 or n <= 1:
        kernel(0, n)
        return
    if chunk is None:
        chunk = max(1, min(64, n // (4 * threads) or 1))
    if n <= chunk:  # one chunk: a thread hop would only add latency
        kernel(0, n)
        return
    bounds = [(lo, min(n, lo + chunk)) for lo in range(0, n, chunk)]
    futures = [_pool().submit(kernel, lo, hi) for lo, hi in bounds]
    for f in futures:
        f.result()
