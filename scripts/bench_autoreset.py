"""Releases per second of the native VectorEnv in each autoreset mode (one-step episodes), against SyncVectorEnv.

Every episode of ``tmgym/TMRelease-v0`` is one release, so the autoreset mode sets how many calls a release costs:
SAME_STEP one ``step``; NEXT_STEP (the default, Gymnasium's) a simulating ``step`` and a reset ``step``;
DISABLED a ``step`` and a ``reset()``. The script runs the same random actions through each mode and through
gymnasium's SyncVectorEnv over single envs (NEXT_STEP, make_vec(..., "sync")), interleaved block by block in one
process so that load changes hit all alike, and reports releases per wall second (medians over the blocks), the
ratio of each mode to SAME_STEP, and the time of a reset call alone.

    .venv/bin/python scripts/bench_autoreset.py                 # N = 64, 7 blocks of 8 releases per sub-env
    .venv/bin/python scripts/bench_autoreset.py --num-envs 256 --repeats 5
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from typing import Callable

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

import tmgym  # noqa: F401  (registers the env)
from tmgym.envs import ENV_ID, TMReleaseVectorEnv


def _cycle(venv, mode: AutoresetMode) -> Callable[[np.ndarray], float]:
    """One release per sub-env as the mode needs it; returns the seconds the reset call took (0 for SAME_STEP)."""
    def run(actions: np.ndarray) -> float:
        venv.step(actions)
        t0 = time.perf_counter()
        if mode is AutoresetMode.NEXT_STEP:
            venv.step(actions)  # the reset step: new episodes, reward 0
        elif mode is AutoresetMode.DISABLED:
            venv.reset()
        return time.perf_counter() - t0
    return run


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--releases", type=int, default=8, help="releases per sub-env per timed block")
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--config", default="nominal", help="environment variant or YAML path")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-sync", action="store_true", help="skip SyncVectorEnv (slow at large N)")
    args = p.parse_args(argv)
    n = args.num_envs

    faces: dict[str, tuple[object, AutoresetMode]] = {
        mode.name: (TMReleaseVectorEnv(num_envs=n, config=args.config, autoreset_mode=mode), mode)
        for mode in (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED)}
    if not args.no_sync:
        faces["SyncVectorEnv NEXT_STEP"] = (gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync",
                                                         config=args.config), AutoresetMode.NEXT_STEP)
    k = faces["SAME_STEP"][0].single_action_space.shape[0]
    rng = np.random.default_rng(args.seed)
    runs = {}
    for name, (venv, mode) in faces.items():
        venv.reset(seed=args.seed)
        runs[name] = _cycle(venv, mode)
        for a in rng.uniform(-1, 1, (2, n, k)):  # compile and warm caches
            runs[name](a)

    rates: dict[str, list[float]] = {name: [] for name in faces}
    reset_ms: dict[str, list[float]] = {name: [] for name in faces}
    for _ in range(args.repeats):
        actions = rng.uniform(-1, 1, (args.releases, n, k))
        for name, run in runs.items():
            t0 = time.perf_counter()
            t_reset = sum(run(a) for a in actions)
            rates[name].append(args.releases * n / (time.perf_counter() - t0))
            reset_ms[name].append(1e3 * t_reset / args.releases)

    cfg = faces["SAME_STEP"][0].config
    print(f"{ENV_ID} ({args.config}), N = {n}, {args.releases} releases per sub-env x {args.repeats} blocks, "
          f"random actions, max_time {cfg.max_time:g} s")
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.2f}, TMGYM_NUM_THREADS={os.environ.get('TMGYM_NUM_THREADS', 'all')}")
    same = statistics.median(rates["SAME_STEP"])
    print(f"{'':26s}{'releases/s':>12s}{'min':>9s}{'max':>9s}{'vs SAME_STEP':>14s}{'reset call ms':>15s}")
    for name, v in rates.items():
        med = statistics.median(v)
        print(f"{name:26s}{med:12.0f}{min(v):9.0f}{max(v):9.0f}{med / same:14.2f}"
              f"{statistics.median(reset_ms[name]):15.2f}")


if __name__ == "__main__":
    main()
