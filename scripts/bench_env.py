"""Environment steps per second: the native batched VectorEnv against gymnasium's SyncVectorEnv.

Both run the same environment (``tmgym/TMRelease-v0``, default: the nominal variant with random
sites, the paper's dispersions and e = 0.1) with the same random actions and SAME_STEP autoreset,
in the same process, interleaved block by block so that changes of load hit both alike (a steady
competing job still costs the native batch, which wants every core, more than SyncVectorEnv, which
runs on one). Also timed: the SB3 VecEnv adapter, and the bare ``simulate_batch`` call on every
release of the native block (the floor the env overhead sits on). Reports medians over the repeats
and the median of the per-repeat ratios.

    .venv/bin/python scripts/bench_env.py                # N = 64, 7 repeats
    .venv/bin/python scripts/bench_env.py --num-envs 256 --repeats 5 --config embedded_irregular
    .venv/bin/python scripts/bench_env.py --max-time 86400   # the old 24 h default time limit
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
import warnings

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

import tmgym  # noqa: F401  (registers the env)
from tmgym.analytic import optimal_release_speed
from tmgym.envs import TMReleaseSB3VecEnv, TMReleaseVectorEnv
from tmgym.envs.config import RewardCliffWarning
from tmgym.envs.observation import decode
from tmgym.envs.release import action_for_release
from tmgym.sim import simulate_batch


def _time_steps(step, actions: np.ndarray) -> float:
    t0 = time.perf_counter()
    for a in actions:
        step(a)
    return time.perf_counter() - t0


def _machine_busy_s() -> float | None:
    """CPU seconds all processes of the machine have been busy so far (Linux /proc/stat), else None."""
    try:
        with open("/proc/stat") as fh:
            ticks = [int(x) for x in fh.readline().split()[1:9]]
    except (OSError, ValueError):
        return None
    return (sum(ticks) - ticks[3] - ticks[4]) / os.sysconf("SC_CLK_TCK")  # less idle and iowait


class _OtherLoad:
    """Mean number of cores that other processes kept busy between start() and stop()."""

    def start(self) -> None:
        self._busy, self._own, self._wall = _machine_busy_s(), time.process_time(), time.perf_counter()

    def stop(self) -> float:
        if self._busy is None:
            return float("nan")
        busy, own = _machine_busy_s() - self._busy, time.process_time() - self._own
        return max(0.0, busy - own) / (time.perf_counter() - self._wall)


def _analytic_actions(obs: np.ndarray, config) -> np.ndarray:
    """Straight down at eq. (11)'s speed with each site's normal gravity (the paper's optimum)."""
    o = decode(obs)
    h = config.release.altitude_m[0]
    v = optimal_release_speed(h, o["normal_gravity_mps2"], o["restitution"])
    return action_for_release(v, config=config, clip=True)


def _time_policy(step, obs: np.ndarray, config, steps: int, dtype=np.float64) -> tuple[float, np.ndarray]:
    """Seconds for ``steps`` calls of ``step`` (any face; the observation comes first) with eq. (11)'s actions."""
    t0 = time.perf_counter()
    for _ in range(steps):
        out = step(_analytic_actions(obs, config).astype(dtype))
        obs = out[0]
    return time.perf_counter() - t0, obs


def _recording(venv: TMReleaseVectorEnv, log: list):
    """``venv.step`` that also keeps each step's info (its releases feed the bare-simulator floor)."""
    def step(actions):
        out = venv.step(actions)
        log.append(venv.last_outcome[1].info)
        return out
    return step


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=8, help="vector steps per timed block")
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--config", default="nominal", help="environment variant or YAML path")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--policy", choices=["random", "analytic"], default="random",
                   help="random actions in [-1, 1] (early training) or eq. (11)'s optimum per site")
    p.add_argument("--max-time", type=float, default=None,
                   help="the config key max_time (s) for every env (default: the config's, 12000 s nominal)")
    p.add_argument("--quiet-cores", type=float, default=0.15,
                   help="a block counts as quiet when other processes kept fewer cores than this busy")
    args = p.parse_args(argv)
    n = args.num_envs
    overrides = {} if args.max_time is None else {"max_time": args.max_time}
    if args.max_time is not None:  # a longer limit is asked for on purpose here; its reward warning is known
        warnings.filterwarnings("ignore", category=RewardCliffWarning)

    native = TMReleaseVectorEnv(num_envs=n, config=args.config, autoreset_mode=AutoresetMode.SAME_STEP, **overrides)
    sync = gym.make_vec("tmgym/TMRelease-v0", num_envs=n, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP}, config=args.config, **overrides)
    sb3 = TMReleaseSB3VecEnv(num_envs=n, config=args.config, **overrides)
    k = native.single_action_space.shape[0]
    rng = np.random.default_rng(args.seed)
    for env in (native, sync):
        env.reset(seed=args.seed)
    sb3.seed(args.seed)
    sb3.reset()
    warm = rng.uniform(-1, 1, (2, n, k))
    _time_steps(native.step, warm)  # compile and warm caches
    _time_steps(sync.step, warm)
    _time_steps(sb3.step, warm.astype(np.float32))

    rates: dict[str, list[float]] = {"native": [], "sync": [], "sb3": [], "simulate_batch": []}
    ratios, other = [], []
    cfg = native.config
    load = _OtherLoad()
    for r in range(args.repeats):
        load.start()
        seed = args.seed + 1000 * (r + 1)
        releases: list[dict] = []  # every release of the native block, replayed by the bare simulator
        if args.policy == "random":
            actions = rng.uniform(-1, 1, (args.steps, n, k))
            t_native = _time_steps(_recording(native, releases), actions)
            t_sync = _time_steps(sync.step, actions)
            t_sb3 = _time_steps(sb3.step, actions.astype(np.float32))
        else:  # the same episodes in all three: reset each with the same seed
            t_native, _ = _time_policy(_recording(native, releases), native.reset(seed=seed)[0], cfg, args.steps)
            t_sync, _ = _time_policy(sync.step, sync.reset(seed=seed)[0], cfg, args.steps)
            sb3.seed(seed)
            t_sb3, _ = _time_policy(sb3.step, sb3.reset(), cfg, args.steps, np.float32)
        other.append(load.stop())  # over the native, SyncVectorEnv and SB3 runs of this block
        t0 = time.perf_counter()
        for rel in releases:
            simulate_batch(native.body, rel["release_position_m"], rel["release_velocity_mps"],
                           restitution=rel["restitution"], friction=cfg.friction,
                           scale_height=cfg.scale_height, max_time=cfg.max_time)
        t_sim = time.perf_counter() - t0
        total = args.steps * n
        rates["native"].append(total / t_native)
        rates["sync"].append(total / t_sync)
        rates["sb3"].append(total / t_sb3)
        rates["simulate_batch"].append(total / t_sim)
        ratios.append(t_sync / t_native)

    med = {key: statistics.median(v) for key, v in rates.items()}
    print(f"tmgym/TMRelease-v0 ({args.config}), N = {n}, {args.steps} vector steps x {args.repeats} repeats, "
          f"{args.policy} actions, SAME_STEP autoreset, max_time {cfg.max_time:g} s")
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          f"TMGYM_NUM_THREADS={os.environ.get('TMGYM_NUM_THREADS', 'all')}")
    print(f"{'':34s}{'median steps/s':>16s}{'min':>10s}{'max':>10s}")
    for key, label in (("native", "native TMReleaseVectorEnv"), ("sb3", "TMReleaseSB3VecEnv"),
                       ("sync", "gymnasium SyncVectorEnv"), ("simulate_batch", "bare simulate_batch (floor)")):
        v = rates[key]
        print(f"{label:34s}{med[key]:16.0f}{min(v):10.0f}{max(v):10.0f}")
    print(f"native / SyncVectorEnv: median of per-repeat ratios {statistics.median(ratios):.1f}x "
          f"(range {min(ratios):.1f}-{max(ratios):.1f}x)")
    print(f"env overhead over the bare simulator: {100 * (med['simulate_batch'] / med['native'] - 1):.0f} %")
    print(f"other processes kept {statistics.median(other):.2f} cores busy (median of the blocks; "
          f"range {min(other):.2f}-{max(other):.2f}; os load average now {os.getloadavg()[0]:.2f})")
    quiet = [i for i, c in enumerate(other) if c < args.quiet_cores]
    if quiet:
        q = {key: statistics.median([rates[key][i] for i in quiet]) for key in ("native", "sync")}
        qr = [ratios[i] for i in quiet]
        print(f"quiet blocks (other processes < {args.quiet_cores:g} cores): {len(quiet)} of {args.repeats}; "
              f"native {q['native']:.0f} steps/s, SyncVectorEnv {q['sync']:.0f} steps/s, ratio "
              f"{statistics.median(qr):.1f}x (range {min(qr):.1f}-{max(qr):.1f}x)")
    else:
        print(f"quiet blocks (other processes < {args.quiet_cores:g} cores): none of {args.repeats}")


if __name__ == "__main__":
    main()
