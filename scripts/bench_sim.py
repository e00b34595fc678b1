"""Benchmark of the simulator core (issue #2): single call, batch throughput, scipy baseline.

Nominal body, e = 0.1, release 100 m above (lat 0, lon 45) straight down at eq. (11)'s speed
with the local effective gravity; the batch adds the paper's dispersions (10 m, 1 cm/s per
axis). The baseline is a plain scipy.integrate.solve_ivp (DOP853, rtol 1e-10, terminal surface
event) implementation of the same physics, timed in the same run.

    .venv/bin/python scripts/bench_sim.py [--batch 1000] [--repeats 7] [--scipy 30]
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time

import numpy as np

from tmgym import analytic
from tmgym.bodies import Ellipsoid
from tmgym.sim import simulate, simulate_batch
from tmgym.sim.reference import simulate_reference


def release(body, rng=None, n=1):
    p, nrm = body.surface_point(0.0, 45.0)
    g = -nrm @ body.effective_gravity(p)
    v = analytic.optimal_release_speed(100.0, g, 0.1)
    pos = np.repeat((p + 100.0 * nrm)[None], n, 0)
    vel = np.repeat((-v * nrm)[None], n, 0)
    if rng is not None:
        pos += rng.normal(0.0, 10.0, pos.shape)
        vel += rng.normal(0.0, 0.01, vel.shape)
    return pos, vel


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--singles", type=int, default=1000)
    ap.add_argument("--scipy", type=int, default=30, help="releases timed with the scipy baseline")
    args = ap.parse_args()

    body = Ellipsoid.nominal()
    pos, vel = release(body)
    simulate(body, pos[0], vel[0], 0.1)  # compile / load from cache
    times = []
    for _ in range(args.singles):
        t = time.perf_counter()
        simulate(body, pos[0], vel[0], 0.1)
        times.append(time.perf_counter() - t)
    single_us = np.median(times) * 1e6

    rng = np.random.default_rng(0)
    bpos, bvel = release(body, rng, args.batch)
    simulate_batch(body, bpos, bvel, 0.1)
    rates = []
    for _ in range(args.repeats):
        t = time.perf_counter()
        res = simulate_batch(body, bpos, bvel, 0.1)
        rates.append(args.batch / (time.perf_counter() - t))
    batch_rate = float(np.median(rates))

    spos, svel = bpos[: args.scipy], bvel[: args.scipy]
    t = time.perf_counter()
    for i in range(args.scipy):
        simulate_reference(body, spos[i], svel[i], 0.1)
    scipy_rate = args.scipy / (time.perf_counter() - t)

    # a fresh process loads the compiled engine from the on-disk cache
    code = ("import time; t=time.perf_counter(); import numpy as np; from tmgym.bodies import Ellipsoid; "
            "from tmgym.sim import simulate; b=Ellipsoid.nominal(); "
            "simulate(b, np.array([400., 400., 0.]), np.zeros(3), 0.1); print(time.perf_counter()-t)")
    fresh = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"python {platform.python_version()}")
    print(f"statuses in batch: {dict(zip(*np.unique(res.status, return_counts=True)))}")
    print()
    print("| measure | value |")
    print("| --- | --- |")
    print(f"| one `simulate` call, median of {args.singles} | {single_us:.0f} us |")
    print(f"| `simulate_batch`, {args.batch} dispersed releases, median of {args.repeats} | "
          f"{batch_rate:,.0f} trajectories/s |")
    print(f"| scipy DOP853 baseline, {args.scipy} of the same releases | {scipy_rate:,.1f} trajectories/s |")
    print(f"| batch / scipy | {batch_rate / scipy_rate:,.0f}x |")
    print(f"| fresh process: import + first call (engine loaded from cache) | {fresh:.2f} s |")


if __name__ == "__main__":
    main()
