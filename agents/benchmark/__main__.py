"""``python -m agents.benchmark --model runs/<run>/model.zip``: the benchmark report for a trained model."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from tmgym.paths import REPORTS_DIR

from .config import config_source, load_benchmark_config
from .report import run_benchmark


def main(argv: list[str] | None = None) -> int:
    """Parse the command line, write the report, print its goals; 2 on a bad config or model."""
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(prog="python -m agents.benchmark",
                                 description="Write the benchmark report for a trained PPO model")
    ap.add_argument("--model", type=Path, required=True, help="PPO model .zip (from tmgym-train)")
    ap.add_argument("--config", default="nominal", help="configs/benchmark name or YAML")
    ap.add_argument("--out", type=Path, default=REPORTS_DIR / "demo" / "benchmark.md",
                    help="the Markdown; its PNGs go beside it (default: reports/demo/, ignored by git)")
    ap.add_argument("--work-dir", type=Path, default=None,
                    help="where finished batches and the oracle cache are kept (default: beside the model)")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    try:
        cfg = load_benchmark_config(args.config)
        result = run_benchmark(args.model, args.out, cfg, work_dir=args.work_dir, progress=not args.no_progress,
                               command=shlex.join(["python", "-m", "agents.benchmark", *argv]),
                               config_name=config_source(args.config))
    except (ValueError, FileNotFoundError) as exc:
        print(f"benchmark: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result["goals"], indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
