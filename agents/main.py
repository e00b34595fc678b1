"""The main job (``make demo``): train PPO on the nominal ellipsoid, then write the benchmark report.

    python scripts/main.py [--train-config ppo_short] [--benchmark-config nominal]
                           [--run-dir runs/ppo_short] [--out reports/demo/benchmark.md] [--retrain]

Trains with ``configs/train/<train-config>.yaml`` into ``--run-dir`` — reusing a finished run of the
same config in the same environment (``env.yaml`` in the run holds its resolved config), resuming an
interrupted one from its newest checkpoint — and then evaluates PPO, eq.
(11), the nominal release and the oracle on held-out sites (``configs/benchmark/<name>.yaml``)
and writes ``--out`` (default ``reports/demo/benchmark.md``, ignored by git) with its PNGs in the folder
beside it named after its stem; ``make reports`` passes ``--out reports/benchmark.md``, the committed report.
"""

from __future__ import annotations

import argparse
import math
import shlex
import shutil
import sys
import time
from pathlib import Path

from tmgym.paths import REPORTS_DIR
from tmgym.yaml_io import read_yaml

from .policies.ppo import MODEL_FILE, RUN_CONFIG_FILE
from .benchmark import load_benchmark_config, run_benchmark
from .benchmark.config import config_source
from .train import ENV_CONFIG_FILE, SUMMARY_FILE, latest_checkpoint, resolved_env_config, train
from .train_config import load_train_config


def _same_config(a, b) -> bool:
    return a.model_dump() == b.model_dump()


def _check_environment(run_dir: Path, tcfg) -> None:
    """Refuse to reuse a model trained in an environment whose resolved config has changed since (for example a
    new default), which the train config alone, naming the variant, does not show."""
    path = run_dir / ENV_CONFIG_FILE
    if not path.exists():
        print(f"note: {run_dir} predates {ENV_CONFIG_FILE}; its environment cannot be checked against today's")
        return
    saved = read_yaml(path, mapping=True, what="environment-config keys")
    now = resolved_env_config(tcfg)
    changed = sorted(k for k in set(saved) | set(now) if saved.get(k) != now.get(k))
    if changed:
        raise ValueError(f"{run_dir} was trained in another environment (changed: {', '.join(changed)}); "
                         "pass --retrain or another --run-dir")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="scripts/main.py", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--benchmark-config", default="nominal", help="configs/benchmark name or YAML")
    ap.add_argument("--train-config", default=None, help="configs/train name or YAML (default: the benchmark's)")
    ap.add_argument("--run-dir", type=Path, default=None, help="training run folder (default runs/<train config>)")
    ap.add_argument("--out", type=Path, default=REPORTS_DIR / "demo" / "benchmark.md",
                    help="the report; its PNGs go beside it (default: reports/demo/, ignored by git)")
    ap.add_argument("--retrain", action="store_true", help="move an existing run aside and train afresh")
    ap.add_argument("--no-progress", action="store_true")
    argv = sys.argv[1:] if argv is None else list(argv)
    args = ap.parse_args(argv)
    started = time.perf_counter()
    try:
        bcfg = load_benchmark_config(args.benchmark_config)
        name = args.train_config or bcfg.train_config
        tcfg = load_train_config(name)
        run_dir = args.run_dir or Path("runs") / Path(str(name)).stem
        saved = run_dir / RUN_CONFIG_FILE
        if args.retrain and run_dir.exists():
            aside = run_dir.with_name(f"{run_dir.name}.old-{time.strftime('%Y%m%d-%H%M%S')}")
            shutil.move(str(run_dir), str(aside))
            print(f"moved the old run to {aside}")
        timings = {}
        finished = (run_dir / MODEL_FILE).exists() and (run_dir / SUMMARY_FILE).exists()
        if saved.exists() and not _same_config(load_train_config(saved), tcfg):
            raise ValueError(f"{run_dir} holds a run of another config; pass --retrain or another --run-dir")
        if finished:
            _check_environment(run_dir, tcfg)
            print(f"reusing the trained model in {run_dir} (pass --retrain to train again)")
        else:
            resume = saved.exists() and latest_checkpoint(run_dir) is not None
            print(("resuming" if resume else "training") + f" PPO ({name}: {tcfg.n_timesteps:,} releases) in {run_dir}")
            result = train(tcfg, run_dir, resume=resume, progress_bar=not args.no_progress)
            timings["training"] = result.wall_time_s
        print("benchmark: evaluating on the held-out sites")
        out = run_benchmark(run_dir / MODEL_FILE, args.out, bcfg, work_dir=run_dir / "benchmark",
                            progress=not args.no_progress, timings=timings,
                            command=shlex.join(["python", "scripts/main.py", *argv]), started_at=started,
                            config_name=config_source(args.benchmark_config))
    except (ValueError, FileNotFoundError) as exc:
        print(f"main: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ninterrupted: run the same command again to resume", file=sys.stderr)
        return 130
    g = out["goals"]["main"]
    print(f"held-out sites at e = {bcfg.restitution:g}: analytic {g['mean_cost']['analytic']:.3f}, "
          f"PPO {g['mean_cost']['ppo']:.3f}, oracle {g['mean_cost']['oracle']:.3f}; "
          + (f"gap closed {100 * g['gap_closure']:.0f}%" if math.isfinite(g["gap_closure"])
             else "no gap to close (the oracle is no better than eq. (11))"))
    print(f"wrote {args.out} in {(time.perf_counter() - started) / 60:.1f} min")
    return 0


if __name__ == "__main__":
    sys.exit(main())
