"""Evaluate policies per site (``tmgym-evaluate``): tables for people and machines, and pictures.

    tmgym-evaluate --policy analytic --policy oracle --policy runs/ppo_nominal/model.zip \\
                   --sites "0,45;0,-45;30,60" --restitution 0.1 --episodes 500 --seed 0 --out results/

``--sites`` takes "lat,lon;lat,lon;...", a YAML file (a list of [lat, lon], or a mapping with
``sites:`` or ``heldout: N``) or ``heldout:N`` (N well-spread sites of the environment's held-out
split); ``--restitution`` one value or several ("0.05,0.1,0.3"); ``--env-config`` the environment
variant (default: the nominal ellipsoid). Every argument - each policy name or model file, the
sites, the restitutions, the counts - is checked before the body is built, and every policy is
loaded before anything is simulated; a bad argument is a one-line error and exit status 2. For
each (policy, site, restitution) the ``--episodes`` releases, seeded ``seed``, ``seed + 1``, ...,
run in one batch (the same seeds for every policy: paired comparisons).

Writes into ``--out``: ``per_site.csv`` and ``per_site.md`` (the statistics of
:func:`agents.evaluation.summarise`), ``episodes.parquet`` (every release), ``fig6_settling_vs_travel.png``,
``impact_map.png`` (Fig. 4-style) and ``cost_by_site.png``. Finished (policy, site, restitution)
batches are kept in ``out/batches/`` and reused when the same evaluation is run again, so an
interrupted run resumes where it stopped.
"""

from __future__ import annotations

import argparse
import hashlib
import re
import sys
from pathlib import Path
from typing import Any, Sequence

import pandas as pd
from tqdm.auto import tqdm

from tmgym.yaml_io import read_yaml

from .evaluation import SUMMARY_COLUMNS, heldout_sites, run_site_episodes, summarise_all
from .policies import BASELINES, OracleSettings, Policy, check_policy_spec, make_policy
from .policies.base import as_env_config


def parse_site_request(text: str) -> "list[tuple[float, float]] | int":
    """The sites of ``--sites`` without building anything: a list of (lat, lon), or N of "heldout:N"
    (or a YAML ``heldout: N``), whose sites :func:`parse_sites` picks on the body."""
    text = str(text).strip()
    path = Path(text).expanduser()
    if text.endswith((".yaml", ".yml")) or path.is_file():
        if not path.is_file():
            raise FileNotFoundError(f"--sites: file {text!r} does not exist")
        data = read_yaml(path)
        if isinstance(data, dict) and "heldout" in data:
            return _heldout_n(data["heldout"], f"--sites: {text}: heldout")
        if isinstance(data, dict):
            data = data.get("sites")
        if not isinstance(data, list) or not data:
            raise ValueError(f"--sites: {text} must hold a list of [lat, lon] pairs (or 'sites:' / 'heldout: N')")
        pairs = data
    elif text.startswith("heldout:"):
        try:
            n = int(text.split(":", 1)[1])
        except ValueError:
            raise ValueError(f"--sites: 'heldout:N' needs an integer N, got {text!r}") from None
        return _heldout_n(n, "--sites: heldout:N")
    else:
        pairs = [p.split(",") for p in text.split(";") if p.strip()]
    sites = []
    for i, pair in enumerate(pairs):
        try:
            if not isinstance(pair, (list, tuple)) or len(pair) != 2 or any(isinstance(v, bool) for v in pair):
                raise ValueError
            lat, lon = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise ValueError(f"--sites: entry {i} ({pair!r}) is not a 'lat,lon' pair of numbers") from None
        if not -90.0 <= lat <= 90.0:
            raise ValueError(f"--sites: entry {i} latitude must lie in [-90, 90] deg, got {lat}")
        if not -360.0 <= lon <= 360.0:
            raise ValueError(f"--sites: entry {i} longitude must lie in [-360, 360] deg, got {lon}")
        sites.append((lat, lon))
    if not sites:
        raise ValueError("--sites: no site given")
    return sites


def _heldout_n(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return value


def check_heldout_request(n: int, env_config: Any) -> None:
    """ValueError unless the environment holds out at least ``n`` sites (cheap: no body is built)."""
    from tmgym.envs.site_pool import heldout_count

    available = heldout_count(as_env_config(env_config))
    if n > available:
        raise ValueError(f"--sites: heldout:{n} asks for more sites than the environment holds out ({available}); "
                         f"use heldout:N with N <= {available}")


def parse_sites(text: str, env_config: Any = None) -> list[tuple[float, float]]:
    """Sites from "lat,lon;lat,lon", "heldout:N" or a YAML file (see the module docstring).

    "heldout:N" builds the environment's body to pick its N best-spread held-out sites."""
    request = parse_site_request(text)
    if isinstance(request, int):
        check_heldout_request(request, env_config)
        return heldout_sites(env_config, request)
    return request


def parse_restitutions(values: Sequence[str | float]) -> list[float]:
    """Restitutions from repeated and/or comma-separated values, each in [0, 1)."""
    out: list[float] = []
    for v in values:
        for part in str(v).split(","):
            if not part.strip():
                continue
            try:
                e = float(part)
            except ValueError:
                raise ValueError(f"--restitution: {part!r} is not a number") from None
            if not 0.0 <= e < 1.0:
                raise ValueError(f"--restitution must lie in [0, 1), got {e}")
            out.append(e)
    if not out:
        raise ValueError("--restitution: no value given")
    return list(dict.fromkeys(out))


def check_policy_specs(specs: Sequence[str]) -> None:
    """Check every ``--policy`` (name or model file) cheaply, before anything is loaded or built."""
    for spec in specs:
        try:
            check_policy_spec(spec)
        except (FileNotFoundError, ValueError) as exc:
            raise type(exc)(f"--policy {spec!r}: {exc}") from None


def load_policies(specs: Sequence[str], env_config: Any, oracle_settings: OracleSettings | None = None,
                  oracle_cache: Path | None = None) -> list[Policy]:
    """Every policy of ``specs``, loaded and checked (before any simulation); duplicate names made unique.

    All specs are checked by :func:`check_policy_specs` first, and the oracle, which builds the
    environment's body, is made last, so a bad model file is named before any body is built."""
    check_policy_specs(specs)
    order = sorted(range(len(specs)), key=lambda i: str(specs[i]) == "oracle")  # stable: the oracle last
    made: dict[int, Policy] = {}
    for i in order:
        try:
            made[i] = make_policy(specs[i], env_config, oracle_settings=oracle_settings, oracle_cache=oracle_cache)
        except (FileNotFoundError, ValueError) as exc:
            raise ValueError(f"--policy {specs[i]!r}: {exc}") from exc
    policies = [made[i] for i in range(len(specs))]
    names = [p.name for p in policies]
    for p, spec in zip(policies, specs):
        if names.count(p.name) > 1 and spec not in BASELINES:
            path = Path(spec)
            p.name = f"{p.name}:{path.parent.name}/{path.stem}" if path.suffix else f"{p.name}:{path.name}"
    names = [p.name for p in policies]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ValueError(f"--policy: the policies {dupes} are given more than once")
    return policies


def _fingerprint(policy: Policy, env_config: Any) -> str:
    config = as_env_config(env_config)
    try:
        env = config.model_dump_json()
    except Exception:  # a Body object in the config
        env = repr(config)
    ident = getattr(policy, "fingerprint", None) or f"{type(policy).__module__}.{type(policy).__qualname__}"
    return hashlib.sha256(f"{ident}|{policy.name}|{env}".encode()).hexdigest()[:12]


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", text).strip("_")


def evaluate(policies: Sequence[Policy], env_config: Any, sites: Sequence[tuple[float, float]],
             restitutions: Sequence[float], episodes: int, seed: int, out: Path | None = None,
             progress: bool = True) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(episodes, per-site summary) of every policy at every site and restitution (one batch each).

    With ``out``, each finished batch is stored in ``out/batches/`` and reused by a later call with
    the same policy (file hash), environment, site, restitution, episodes and seed.
    """
    config = as_env_config(env_config)
    jobs = [(p, lat, lon, e) for e in restitutions for (lat, lon) in sites for p in policies]
    frames = []
    cache_dir = out / "batches" if out is not None else None
    for p, lat, lon, e in tqdm(jobs, desc="evaluate", unit="batch", disable=not progress):
        path = None
        if cache_dir is not None:
            key = f"{_slug(p.name)}_{lat:+.4f}_{lon:+.4f}_e{e:.4f}_n{episodes}_s{seed}_{_fingerprint(p, config)}"
            path = cache_dir / f"{key}.parquet"
            if path.exists():
                frames.append(pd.read_parquet(path))
                continue
        df = run_site_episodes(p, config, lat, lon, e, episodes, seed)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".tmp")
            df.to_parquet(tmp, index=False)
            tmp.replace(path)
        frames.append(df)
    episodes_df = pd.concat(frames, ignore_index=True)
    return episodes_df, summarise_all(episodes_df)


def markdown_table(summary: pd.DataFrame) -> str:
    """The per-site statistics for people (minutes and metres, rates in %)."""
    head = ("| policy | lat | lon | e | episodes | mean cost ± sem | settling mean / median / p95 (min) | "
            "miss mean / CEP90 (m) | escape | timeout | budget cut |")
    lines = [head, "|" + "---|" * 11]
    for r in summary.itertuples(index=False):
        lines.append(
            f"| {r.policy} | {r.lat:.1f} | {r.lon:.1f} | {r.restitution:g} | {r.episodes} | "
            f"{r.mean_cost:.3f} ± {r.sem_cost:.3f} | {r.mean_settling_time / 60:.1f} / "
            f"{r.median_settling_time / 60:.1f} / {r.p95_settling_time / 60:.1f} | {r.mean_miss:.1f} / "
            f"{r.cep90_miss:.1f} | {100 * r.escape_rate:.1f}% | {100 * r.timeout_rate:.1f}% | "
            f"{100 * r.budget_rate:.1f}% |")
    return "\n".join(lines) + "\n"


def write_outputs(episodes_df: pd.DataFrame, summary: pd.DataFrame, out: Path) -> list[Path]:
    """The tables and figures of one evaluation in ``out`` (see the module docstring)."""
    from .reports import plots

    out.mkdir(parents=True, exist_ok=True)
    summary = summary[list(SUMMARY_COLUMNS)]
    paths = [out / "per_site.csv", out / "per_site.md", out / "episodes.parquet"]
    summary.to_csv(paths[0], index=False)
    paths[1].write_text(markdown_table(summary))
    episodes_df.to_parquet(paths[2], index=False)
    paths.append(plots.fig6_settling_vs_travel(episodes_df, out / "fig6_settling_vs_travel.png"))
    paths.append(plots.impact_maps(episodes_df, out / "impact_map.png"))
    paths.append(plots.cost_by_site(summary, out / "cost_by_site.png"))
    return paths


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="tmgym-evaluate", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--policy", action="append", required=True,
                    help="analytic | nominal | oracle | path to a PPO model .zip (repeatable)")
    ap.add_argument("--sites", required=True, help='"lat,lon;lat,lon", heldout:N, or a YAML file')
    ap.add_argument("--restitution", action="append", default=None,
                    help="coefficient(s) of restitution in [0, 1) (repeatable or comma-separated; default 0.1)")
    ap.add_argument("--episodes", type=int, default=500, help="Monte Carlo releases per site (default 500)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the first release (default 0)")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder (default results/)")
    ap.add_argument("--env-config", default="nominal", help="environment variant name or YAML (default nominal)")
    ap.add_argument("--oracle-samples", type=int, default=None, help="oracle: releases per cost estimate")
    ap.add_argument("--oracle-iterations", type=int, default=None, help="oracle: CMA-ES generations")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def _oracle_settings(args: argparse.Namespace) -> OracleSettings:
    overrides = {"samples": args.oracle_samples, "iterations": args.oracle_iterations}
    try:
        return OracleSettings(**{k: v for k, v in overrides.items() if v is not None})
    except ValueError as exc:
        raise ValueError(f"--oracle-samples / --oracle-iterations: {exc}") from None


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:  # every argument is checked before a body is built (a polyhedron's field can take many minutes)
        if args.episodes < 1:
            raise ValueError(f"--episodes must be an integer >= 1, got {args.episodes}")
        if args.seed < 0:
            raise ValueError(f"--seed must be an integer >= 0, got {args.seed}")
        if args.out.exists() and not args.out.is_dir():
            raise ValueError(f"--out {str(args.out)!r} is a file, not a folder")
        check_policy_specs(args.policy)
        env_config = as_env_config(args.env_config)
        restitutions = parse_restitutions(args.restitution or ["0.1"])
        request = parse_site_request(args.sites)
        if isinstance(request, int):
            check_heldout_request(request, env_config)
        oracle_settings = _oracle_settings(args)
        policies = load_policies(args.policy, env_config, oracle_settings=oracle_settings,
                                 oracle_cache=args.out / "oracle_cache.json")
        sites = heldout_sites(env_config, request) if isinstance(request, int) else request
    except (ValueError, FileNotFoundError) as exc:
        print(f"tmgym-evaluate: error: {exc}", file=sys.stderr)
        return 2
    episodes_df, summary = evaluate(policies, env_config, sites, restitutions, args.episodes, args.seed,
                                    out=args.out, progress=not args.no_progress)
    paths = write_outputs(episodes_df, summary, args.out)
    print(markdown_table(summary))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    sys.exit(main())
