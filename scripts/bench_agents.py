"""Benchmark of the agents layer (run on demand; figures go into docs/benchmarks.md, "Training and evaluation").

    .venv/bin/python scripts/bench_agents.py [--repeat 5] [--out runs/bench_agents.json]

Each comparison is measured in the same run, its two sides interleaved, repeated; medians are reported:

1. environment throughput for PPO: the native batched ``TMReleaseSB3VecEnv`` (one ``simulate_batch`` call for
   all sub-envs) against SB3's ``DummyVecEnv`` over 256 single ``TMReleaseEnv``, the usual way (releases/s);
2. PPO training throughput with each of them (ppo_short's settings, a fixed number of releases);
3. the oracle's common-random-number sample (recorded draws replayed) against building the seeded generators
   for every candidate: one CMA-ES generation's cost evaluation (12 candidates x 128 releases);
4. one per-site evaluation (``run_site_episodes``, 500 releases) for the analytic policy.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
import torch


def _time(fn, repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--ppo-steps", type=int, default=16384, help="releases per PPO timing")
    ap.add_argument("--out", type=Path, default=Path("runs/bench_agents.json"))
    args = ap.parse_args()
    torch.set_num_threads(1)

    from gymnasium.utils import seeding
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    from agents.evaluation import run_site_episodes
    from agents.policies import AnalyticPolicy
    from agents.policies.oracle import CommonNumbers
    from agents.train_config import load_train_config
    from tmgym.envs.config import load_config
    from tmgym.envs.core import ReleaseCore
    from tmgym.envs.sb3 import TMReleaseSB3VecEnv
    from tmgym.envs.tm_release import TMReleaseEnv

    cfg = load_train_config("ppo_short")
    env_cfg = cfg.env_config()
    n = cfg.n_envs
    batched = TMReleaseSB3VecEnv(num_envs=n, config=env_cfg)
    dummy = DummyVecEnv([lambda: TMReleaseEnv(env_cfg) for _ in range(n)])
    for v in (batched, dummy):
        v.seed(0)
        v.reset()
        v.step(np.zeros((n, 5), dtype=np.float32))  # warm-up: compiled code loaded
    rng = np.random.default_rng(0)
    steps = 8
    results: dict[str, dict[str, list[float]]] = {"env": {"batched": [], "dummy": []}, "ppo": {"batched": [], "dummy": []},
                                                  "oracle": {"replay": [], "fresh": []}, "evaluate": {"analytic": []}}

    def run_env(v):
        for _ in range(steps):
            v.step(rng.uniform(-0.3, 0.3, (n, 5)).astype(np.float32))

    def ppo_on(v):
        env = VecNormalize(VecMonitor(v), gamma=1e-8)
        model = PPO(env=env, seed=0, device="cpu", **cfg.ppo_kwargs())
        model.learn(args.ppo_steps)

    core = ReleaseCore(load_config("nominal"))
    actions = rng.uniform(-0.3, 0.3, (12, 5))
    seeds = 2_000_000_000 + np.arange(128)
    crn = CommonNumbers(seeds, "gaussian")

    def oracle_eval(replay: bool):
        rngs = crn.generators(12) if replay else [seeding.np_random(int(s))[0] for _ in range(12) for s in seeds]
        ep = core.new_episodes(rngs, {"lat_deg": 0.0, "lon_deg": 45.0, "restitution": 0.1})
        core.step(ep, np.repeat(actions, 128, axis=0), rngs)

    analytic = AnalyticPolicy("nominal")
    for _ in range(args.repeat):  # interleaved
        results["env"]["batched"] += _time(lambda: run_env(batched), 1)
        results["env"]["dummy"] += _time(lambda: run_env(dummy), 1)
        results["oracle"]["replay"] += _time(lambda: oracle_eval(True), 1)
        results["oracle"]["fresh"] += _time(lambda: oracle_eval(False), 1)
        results["evaluate"]["analytic"] += _time(lambda: run_site_episodes(analytic, "nominal", 0.0, 45.0, 0.1, 500, 0), 1)
    for _ in range(max(1, args.repeat // 2)):
        results["ppo"]["batched"] += _time(lambda: ppo_on(batched), 1)
        results["ppo"]["dummy"] += _time(lambda: ppo_on(dummy), 1)

    med = {k: {s: statistics.median(v) for s, v in d.items()} for k, d in results.items()}
    env_rate = {s: n * steps / t for s, t in med["env"].items()}
    ppo_rate = {s: args.ppo_steps / t for s, t in med["ppo"].items()}
    print(f"| measurement | this | baseline | ratio |\n|---|---|---|---|")
    print(f"| env releases/s, {n} sub-envs | batched {env_rate['batched']:.0f} | DummyVecEnv {env_rate['dummy']:.0f} | "
          f"{env_rate['batched'] / env_rate['dummy']:.1f}x |")
    print(f"| PPO releases/s (ppo_short settings, {args.ppo_steps} releases) | batched {ppo_rate['batched']:.0f} | "
          f"DummyVecEnv {ppo_rate['dummy']:.0f} | {ppo_rate['batched'] / ppo_rate['dummy']:.1f}x |")
    print(f"| oracle generation, 12 x 128 releases (s) | replayed draws {med['oracle']['replay']:.3f} | fresh generators "
          f"{med['oracle']['fresh']:.3f} | {med['oracle']['fresh'] / med['oracle']['replay']:.2f}x |")
    print(f"| run_site_episodes, 500 releases (s) | {med['evaluate']['analytic']:.3f} | — | — |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"raw_s": results, "median_s": med, "repeat": args.repeat}, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
