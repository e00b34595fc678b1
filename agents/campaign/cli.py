"""``tmgym-campaign``: run a campaign spec, report on its dataset, or show how far it got.

    tmgym-campaign run configs/campaigns/nominal_small.yaml            # local Ray, all cores
    tmgym-campaign run SPEC --address ray://head:10001                  # an existing Ray cluster
    tmgym-campaign run SPEC --local --workers 2                         # a process pool, no Ray needed
    tmgym-campaign report SPEC                                          # maps + best/worst sites table
    tmgym-campaign status SPEC

Rerunning ``run`` resumes: written chunks are skipped. Ctrl-C or SIGTERM stops cleanly under every
executor (the chunks in flight are dropped, the summary is printed). Without --address the run starts
its own local Ray instance (--workers CPUs), even if a cluster runs on this machine, and says so; with
--address (or RAY_ADDRESS) it joins that cluster and says so, --workers capping the chunks at once.
Relative paths (output_dir, report_dir, --output-dir, --report-dir) are relative to the working
directory. Exit status: 0 done, 1 some chunks failed (listed, and in <output_dir>/_failures.json),
2 refused (bad spec, Ray missing, another spec's dataset), 130 interrupted (rerun to resume).
"""

from __future__ import annotations

import argparse
import sys
from .spec import SpecError, load_spec
from .storage import DatasetMismatch


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tmgym-campaign", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run or resume a campaign")
    run.add_argument("spec", help="campaign YAML (configs/campaigns/*.yaml)")
    where = run.add_mutually_exclusive_group()
    where.add_argument("--address", help="join the Ray cluster at this address (default: RAY_ADDRESS if set, else "
                       "start a local Ray instance of this run's own)")
    where.add_argument("--local", action="store_true", help="a local process pool instead of Ray")
    where.add_argument("--serial", action="store_true", help="one process, no pool (debugging, baselines)")
    run.add_argument("--workers", type=int, help="processes (--local), CPUs of the local Ray instance, or with "
                     "--address the most chunks running at once (default: all cores / the whole cluster)")
    run.add_argument("--threads-per-worker", type=int, default=1, help="simulator threads per chunk (default 1)")
    run.add_argument("--output-dir", help="dataset folder (overrides the spec's output_dir; relative to the working "
                     "directory)")
    run.add_argument("--retries", type=int, help="extra attempts of a failing chunk (overrides the spec)")
    run.add_argument("--max-chunks", type=int, help="stop after this many new chunks (rerun to go on)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")

    rep = sub.add_parser("report", help="maps and tables from a campaign's dataset")
    rep.add_argument("spec")
    rep.add_argument("--output-dir", help="dataset folder (overrides the spec's output_dir; relative to the working "
                     "directory)")
    rep.add_argument("--report-dir", help="where the PNGs and tables go (overrides the spec's report_dir; relative "
                     "to the working directory)")

    st = sub.add_parser("status", help="chunks written, failed and left")
    st.add_argument("spec")
    st.add_argument("--output-dir", help="dataset folder (overrides the spec's output_dir; relative to the working "
                    "directory)")
    return p


def _check_count(name: str, value: int | None, low: int) -> None:
    if value is not None and value < low:
        raise SpecError(f"{name} must be an integer >= {low}, got {value}")


def _run(args: argparse.Namespace) -> int:
    from .runner import RAY_MISSING, ray_available, run_campaign

    for name in ("workers", "threads_per_worker", "max_chunks"):
        _check_count(f"--{name.replace('_', '-')}", getattr(args, name), 1)
    _check_count("--retries", args.retries, 0)
    spec = load_spec(args.spec, output_dir=args.output_dir, retries=args.retries)
    executor = "serial" if args.serial else "local" if args.local else "ray"
    if executor == "ray" and not ray_available():
        print(f"tmgym-campaign: {RAY_MISSING}", file=sys.stderr)
        return 2
    if executor == "local" and not ray_available():
        print("tmgym-campaign: running on a local process pool (Ray is not installed; for a Ray cluster, "
              "pip install 'tmgym[cluster]')", file=sys.stderr)
    print(f"campaign {spec.name}: {spec.n_chunks} chunks, {spec.n_trajectories:,} trajectories -> "
          f"{spec.output_path} [{executor}{' @ ' + args.address if args.address else ''}]", file=sys.stderr)
    s = run_campaign(spec, executor=executor, address=args.address, workers=args.workers,
                     threads_per_worker=args.threads_per_worker, progress=not args.no_progress,
                     max_chunks=args.max_chunks)
    print(f"{s.written} chunks written, {s.skipped} already there, {len(s.failures)} failed, "
          f"{s.n_chunks - s.written - s.skipped - len(s.failures)} left; {s.trajectories:,} trajectories in "
          f"{s.wall_s:.1f} s ({s.trajectories_per_s:,.0f}/s)", file=sys.stderr)
    for f in s.failures:
        print(f"  FAILED {f['chunk']} after {f['attempts']} attempts: {f['error']}", file=sys.stderr)
    if s.interrupted:
        print("interrupted: rerun the same command to resume", file=sys.stderr)
        return 130
    return 1 if s.failures else 0


def _report(args: argparse.Namespace) -> int:
    from .report import write_report

    spec = load_spec(args.spec, output_dir=args.output_dir, report_dir=args.report_dir)
    out = write_report(spec)
    print(f"report written to {out}", file=sys.stderr)
    return 0


def _status(args: argparse.Namespace) -> int:
    from . import storage
    from .chunks import make_chunks

    spec = load_spec(args.spec, output_dir=args.output_dir)
    root = spec.output_path
    keys = {c.key for c in make_chunks(spec)}
    done = storage.written_keys(root) & keys
    failed = storage.read_failures(root) if root.exists() else []
    print(f"{spec.name}: {len(done)}/{len(keys)} chunks written, {len(failed)} failed in the last run, "
          f"{len(keys) - len(done)} to do ({root})")
    for f in failed:
        print(f"  FAILED {f['chunk']}: {f['error']}")
    return 0 if len(done) == len(keys) else 1


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return {"run": _run, "report": _report, "status": _status}[args.command](args)
    except (SpecError, FileNotFoundError) as exc:
        print(f"tmgym-campaign: {exc}", file=sys.stderr)
        return 2
    except DatasetMismatch as exc:
        print(f"tmgym-campaign: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
