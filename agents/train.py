"""Train a PPO agent on tmgym/TMRelease-v0 from a configs/train YAML (``tmgym-train``).

    tmgym-train --config configs/train/ppo_short.yaml --run-dir runs/ppo_short [--seed 1]
                [--n-timesteps 200000] [--n-envs 256] [--resume] [--no-progress]

The run folder keeps ``config.yaml`` (the resolved config), ``model.zip`` and ``vecnormalize.pkl``
(the final model and its normalisation statistics), ``metrics.csv`` (one row per PPO update and
every evaluation), ``tb/`` (TensorBoard), ``eval/`` (evaluations.npz and the best model on the
held-out sites) and ``checkpoints/``. Ctrl-C saves a checkpoint before exiting; ``--resume``
continues from the newest checkpoint at its step count, with the run's saved config.

Training uses the native batched VecEnv (one ``simulate_batch`` call per step for all n_envs
episodes) under VecMonitor and VecNormalize. Evaluation reseeds the held-out environment the same
way every time, so successive evaluations differ only by the policy.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml
from stable_baselines3.common.logger import KVWriter

from .policies.ppo import MODEL_FILE, RUN_CONFIG_FILE, VECNORMALIZE_FILE
from .train_config import TrainConfig, load_train_config, save_train_config

METRICS_FILE = "metrics.csv"
SUMMARY_FILE = "training.json"
ENV_CONFIG_FILE = "env.yaml"  # the training environment's resolved config: a changed env default shows up here


def resolved_env_config(cfg: TrainConfig) -> dict:
    """The training environment's config with every default filled in (plain data, as saved)."""
    return cfg.env.load().model_dump(mode="json")


def save_env_config(cfg: TrainConfig, run_dir: Path) -> None:
    """Write :func:`resolved_env_config` into the run folder."""
    (run_dir / ENV_CONFIG_FILE).write_text(yaml.safe_dump(resolved_env_config(cfg), sort_keys=False))
CHECKPOINT_DIR = "checkpoints"
CHECKPOINT_PREFIX = "ckpt"
_CKPT = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.zip$")


class MetricsCSV(KVWriter):
    """An SB3 logger output that keeps every logged row in ``metrics.csv`` (rewritten atomically).

    Unlike SB3's CSV output it survives ``--resume``: rows up to the checkpoint's step count are
    kept, later ones (which the resumed run redoes) are dropped.
    """

    def __init__(self, path: Path, keep_until: int | None = None):
        super().__init__()
        self.path = path
        self.rows: list[dict[str, Any]] = []
        if keep_until is not None and path.exists() and path.stat().st_size > 0:
            old = pd.read_csv(path)
            self.rows = old[old["timesteps"] <= keep_until].to_dict("records")

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, Any], step: int = 0) -> None:
        row: dict[str, Any] = {"timesteps": int(step), "wall_time": time.time()}
        for key, value in key_values.items():
            if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
                row[key] = float(value)
        self.rows.append(row)
        tmp = self.path.with_suffix(".tmp")
        pd.DataFrame(self.rows).to_csv(tmp, index=False)
        tmp.replace(self.path)

    def close(self) -> None:
        pass


def latest_checkpoint(run_dir: Path) -> tuple[Path, int] | None:
    """The newest checkpoint of a run and its step count, or None."""
    found = []
    for p in (run_dir / CHECKPOINT_DIR).glob(f"{CHECKPOINT_PREFIX}_*_steps.zip"):
        m = _CKPT.match(p.name)
        if m:
            found.append((int(m.group(1)), p))
    if not found:
        return None
    steps, path = max(found)
    return path, steps


def checkpoint_paths(run_dir: Path, steps: int) -> tuple[Path, Path]:
    d = run_dir / CHECKPOINT_DIR
    return d / f"{CHECKPOINT_PREFIX}_{steps}_steps.zip", d / f"{CHECKPOINT_PREFIX}_vecnormalize_{steps}_steps.pkl"


def _callbacks(cfg: TrainConfig, run_dir: Path, eval_env, extra):
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback

    class Checkpoint(BaseCallback):
        """Model + VecNormalize every ``save_freq`` steps, keeping the newest ``keep``."""

        def __init__(self) -> None:
            super().__init__()
            self.every = cfg.checkpoint.save_freq
            self.next_at = 0

        def _init_callback(self) -> None:
            self.next_at = (self.model.num_timesteps // self.every + 1) * self.every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_at:
                save_checkpoint(self.model, run_dir, keep=cfg.checkpoint.keep)
                self.next_at = (self.num_timesteps // self.every + 1) * self.every
            return True

    class SaveNormalisationOfBest(BaseCallback):
        def _on_step(self) -> bool:
            vn = self.model.get_vec_normalize_env()
            if vn is not None:
                vn.save(str(run_dir / "eval" / "best_model_vecnormalize.pkl"))
            return True

    class SeededEval(EvalCallback):
        """EvalCallback whose held-out episodes are the same every evaluation (seeded each time)."""

        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.seed(cfg.eval.seed)
            return super()._on_step()

    cbs = [Checkpoint()]
    if eval_env is not None:
        cbs.append(SeededEval(eval_env, n_eval_episodes=cfg.eval.n_eval_episodes,
                              eval_freq=max(cfg.eval.eval_freq // cfg.n_envs, 1),
                              log_path=str(run_dir / "eval"), best_model_save_path=str(run_dir / "eval"),
                              deterministic=True, callback_on_new_best=SaveNormalisationOfBest(), verbose=0))
    cbs.extend(extra or [])
    return CallbackList(cbs)


def save_checkpoint(model, run_dir: Path, keep: int = 3) -> Path:
    """Save model + VecNormalize under checkpoints/ at the model's step count; prune to ``keep``."""
    zip_path, pkl_path = checkpoint_paths(run_dir, int(model.num_timesteps))
    zip_path.parent.mkdir(parents=True, exist_ok=True)
    model.save(str(zip_path))
    vn = model.get_vec_normalize_env()
    if vn is not None:
        vn.save(str(pkl_path))
    found = sorted((int(_CKPT.match(p.name).group(1)), p) for p in zip_path.parent.glob(f"{CHECKPOINT_PREFIX}_*_steps.zip")
                   if _CKPT.match(p.name))
    for steps, old in found[:-keep]:
        old.unlink(missing_ok=True)
        checkpoint_paths(run_dir, steps)[1].unlink(missing_ok=True)
    return zip_path


def _make_envs(cfg: TrainConfig):
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from tmgym.envs.sb3 import TMReleaseSB3VecEnv

    venv = TMReleaseSB3VecEnv(num_envs=cfg.n_envs, config=cfg.env_config())
    venv.seed(cfg.seed)
    n = cfg.normalize
    train_env = VecNormalize(VecMonitor(venv), norm_obs=n.norm_obs, norm_reward=n.norm_reward,
                             clip_obs=n.clip_obs, clip_reward=n.clip_reward, gamma=max(cfg.gamma, 1e-8))
    eval_env = None
    if cfg.eval.eval_freq > 0:
        ev = TMReleaseSB3VecEnv(num_envs=cfg.eval.n_envs, config=cfg.env_config(split=cfg.eval.split))
        eval_env = VecNormalize(VecMonitor(ev), training=False, norm_obs=n.norm_obs, norm_reward=False,
                                clip_obs=n.clip_obs)
    return train_env, eval_env


@dataclass(frozen=True)
class TrainResult:
    run_dir: Path
    model_path: Path
    vecnormalize_path: Path
    timesteps: int
    start_timesteps: int
    wall_time_s: float


def train(config: "TrainConfig | str | Path | dict | None", run_dir: str | Path, *, resume: bool = False,
          progress_bar: bool = True, verbose: int = 0, callbacks: list | None = None) -> TrainResult:
    """Train (or resume) one run into ``run_dir`` (see the module docstring); returns where the model is."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger, TensorBoardOutputFormat, HumanOutputFormat
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    run_dir = Path(run_dir)
    saved = run_dir / RUN_CONFIG_FILE
    ckpt = latest_checkpoint(run_dir) if resume else None
    if resume:
        if not saved.exists():
            raise ValueError(f"--resume: {str(run_dir)!r} holds no run ({RUN_CONFIG_FILE} is missing)")
        cfg = load_train_config(saved)
        if config is not None:  # only n_timesteps may differ from the saved run
            given = load_train_config(config)
            same = {k: v for k, v in given.model_dump().items() if k != "n_timesteps"} == \
                {k: v for k, v in cfg.model_dump().items() if k != "n_timesteps"}
            if not same:
                raise ValueError(f"--resume continues {str(saved)!r} with its own config; only n_timesteps may change")
            cfg = load_train_config(cfg, n_timesteps=given.n_timesteps)
    else:
        cfg = load_train_config(config)
        if (run_dir / MODEL_FILE).exists() or latest_checkpoint(run_dir) is not None:
            raise ValueError(f"run folder {str(run_dir)!r} already holds a run; pass --resume to continue it "
                             "or choose another --run-dir")
    run_dir.mkdir(parents=True, exist_ok=True)
    save_train_config(cfg, saved)
    save_env_config(cfg, run_dir)
    torch.set_num_threads(cfg.torch_threads)
    set_random_seed(cfg.seed)

    train_env, eval_env = _make_envs(cfg)
    start = 0
    if ckpt is not None:
        ckpt_zip, start = ckpt
        train_env = VecNormalize.load(str(checkpoint_paths(run_dir, start)[1]), train_env.venv)
        model = PPO.load(str(ckpt_zip), env=train_env, device="cpu")
    else:
        model = PPO(env=train_env, seed=cfg.seed, device="cpu", verbose=0, **cfg.ppo_kwargs())
    formats = [MetricsCSV(run_dir / METRICS_FILE, keep_until=start if resume else None),
               TensorBoardOutputFormat(str(run_dir / "tb"))]
    if verbose:
        formats.append(HumanOutputFormat(sys.stdout))
    model.set_logger(Logger(str(run_dir), formats))
    remaining = cfg.n_timesteps - start
    t0 = time.perf_counter()
    if remaining > 0:
        try:
            model.learn(total_timesteps=remaining, callback=_callbacks(cfg, run_dir, eval_env, callbacks),
                        progress_bar=progress_bar, reset_num_timesteps=ckpt is None)
        except KeyboardInterrupt:
            path = save_checkpoint(model, run_dir, keep=cfg.checkpoint.keep)
            print(f"\ninterrupted at {model.num_timesteps} steps; saved {path}; continue with --resume",
                  file=sys.stderr)
            raise
    wall = time.perf_counter() - t0
    model_path, vn_path = run_dir / MODEL_FILE, run_dir / VECNORMALIZE_FILE
    model.save(str(model_path))
    train_env.save(str(vn_path))
    save_checkpoint(model, run_dir, keep=cfg.checkpoint.keep)
    summary = {"timesteps": int(model.num_timesteps), "start_timesteps": int(start), "wall_time_s": wall,
               "steps_per_s": (model.num_timesteps - start) / wall if wall > 0 else math.nan,
               "torch_threads": cfg.torch_threads, "n_envs": cfg.n_envs}
    (run_dir / SUMMARY_FILE).write_text(json.dumps(summary, indent=1))
    train_env.close()
    if eval_env is not None:
        eval_env.close()
    return TrainResult(run_dir=run_dir, model_path=model_path, vecnormalize_path=vn_path,
                       timesteps=int(model.num_timesteps), start_timesteps=int(start), wall_time_s=wall)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="tmgym-train", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--config", default="ppo_short", help="configs/train name or YAML path (default: ppo_short)")
    ap.add_argument("--run-dir", type=Path, default=None, help="run folder (default: runs/<config name>)")
    ap.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its newest checkpoint")
    ap.add_argument("--seed", type=int, default=None, help="overrides the config's seed")
    ap.add_argument("--n-timesteps", type=int, default=None, help="overrides the config's n_timesteps")
    ap.add_argument("--n-envs", type=int, default=None, help="overrides the config's n_envs")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--verbose", action="store_true", help="print SB3's training tables")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    run_dir = args.run_dir or Path("runs") / Path(str(args.config)).stem
    try:
        if run_dir.exists() and not run_dir.is_dir():
            raise ValueError(f"--run-dir {str(run_dir)!r} is a file, not a folder")
        if args.resume:
            if args.seed is not None or args.n_envs is not None:
                raise ValueError("--resume keeps the run's config; only --n-timesteps may change")
            cfg: Any = load_train_config(run_dir / RUN_CONFIG_FILE, n_timesteps=args.n_timesteps)
        else:
            cfg = load_train_config(args.config, seed=args.seed, n_timesteps=args.n_timesteps, n_envs=args.n_envs)
        result = train(cfg, run_dir, resume=args.resume, progress_bar=not args.no_progress, verbose=int(args.verbose))
    except (ValueError, FileNotFoundError) as exc:
        print(f"tmgym-train: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    print(f"trained {result.timesteps - result.start_timesteps} steps in {result.wall_time_s:.0f} s -> "
          f"{result.model_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
