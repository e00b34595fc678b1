#!/usr/bin/env python
"""Benchmark: the paper's Fig. 6 Monte Carlo (5,000 releases over the nominal ellipsoid, e = 0.1).

Times the one ``simulate_batch`` call the report makes, on all threads and on one thread, medians over
``--repeat`` runs; the baseline measured in the same run is ``tmgym.sim.reference.simulate_reference``
(plain scipy DOP853 with a surface event) on the first ``--ref-n`` of the same releases, extrapolated per
release to the whole set.

    .venv/bin/python scripts/bench_paper_fig6.py [--repeat 5] [--n 5000] [--ref-n 20]
"""

import argparse
import os
import platform
import statistics
import time

import numpy as np

from reproduction.common import releases
from tmgym.bodies import Ellipsoid, fibonacci_sites
from tmgym.sim import default_threads, simulate_batch
from tmgym.sim.reference import simulate_reference


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--n", type=int, default=5000)
    parser.add_argument("--ref-n", type=int, default=20)
    args = parser.parse_args()
    body = Ellipsoid.nominal()
    lat, lon = fibonacci_sites(body, args.n)
    pos, vel, _, _ = releases(body, lat, lon, 0.1, args.n, np.random.default_rng(60))
    simulate_batch(body, pos[:8], vel[:8], restitution=0.1)  # compile / load the cache outside the timing
    results = {}
    threads = default_threads()
    for label, n_threads in (("1 thread (baseline)", 1), (f"{threads} threads", threads)):
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            b = simulate_batch(body, pos, vel, restitution=0.1, n_threads=n_threads)
            times.append(time.perf_counter() - t0)
        results[label] = times
        print(f"{label}: median {statistics.median(times):.2f} s  (runs: {', '.join(f'{t:.2f}' for t in times)}); "
              f"settled {int((b.status_code == 0).sum())}/{args.n}")
    serial, par = (statistics.median(v) for v in results.values())
    per = []
    for i in range(args.ref_n):
        t0 = time.perf_counter()
        simulate_reference(body, pos[i], vel[i], restitution=0.1)
        per.append(time.perf_counter() - t0)
    ref = statistics.median(per) * args.n
    print(f"scipy reference: median {statistics.median(per) * 1e3:.0f} ms per release over {args.ref_n} -> "
          f"{ref:.0f} s for {args.n} (extrapolated)")
    print(f"{args.n / par:.0f} releases/s; threads speed-up {serial / par:.2f}x; vs scipy reference {ref / par:.0f}x; "
          f"load average {os.getloadavg()[0]:.1f}; machine: {platform.machine()}, {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
