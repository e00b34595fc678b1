"""Write the benchmark report: measure (:mod:`.experiments`), draw (:mod:`.plots`), write (:mod:`.text`).

``out_md`` gets the Markdown; the folder beside it named after its stem gets the PNGs, ``per_site.csv``,
``analytic_anatomy.csv`` and ``summary.json`` (every number of the report, and the code version it was
made from).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from tmgym.version_info import code_version

from ..reports import plots as shared_plots
from . import plots
from .config import BenchmarkConfig, load_benchmark_config
from .experiments import Measurements, measure
from .text import report_text


def _figures(m: Measurements, fig_dir: Path) -> dict[str, Path]:
    e = m.config.restitution
    figs = {
        "cost": shared_plots.cost_by_site(m.summary, fig_dir / "cost_by_site.png"),
        "fig6": shared_plots.fig6_settling_vs_travel(m.episodes, fig_dir / "fig6_settling_vs_travel.png", e),
        "map": shared_plots.impact_maps(m.episodes, fig_dir / "impact_map.png", e),
        "zoom": shared_plots.site_zoom(m.episodes, fig_dir / "site_zoom.png", *m.sites[m.focus], e),
        "learnt": plots.plot_learnt(m.summary, m.episodes, m.grid, e, fig_dir / "what_ppo_learnt.png"),
        "anatomy": plots.plot_anatomy(m.anatomy, fig_dir / "analytic_anatomy.png"),
        "convergence": plots.plot_convergence(m.convergence, fig_dir / "oracle_convergence.png"),
    }
    if len(m.training.metrics) and m.training.config is not None:
        split = m.training.config.eval.split
        figs["training"] = plots.plot_training(m.training.metrics, m.training.curve_baselines,
                                               fig_dir / "training.png", f"the {split!r} split")
    return figs


def run_benchmark(model_path: str | Path, out_md: Path, config: BenchmarkConfig | None = None,
                  work_dir: Path | None = None, progress: bool = True, timings: dict[str, float] | None = None,
                  command: str = "python -m agents.benchmark", started_at: float | None = None,
                  config_name: str | None = None) -> dict[str, Any]:
    """Evaluate and write the benchmark report (``out_md`` and its stem folder); returns its summary.

    ``work_dir`` keeps the finished evaluation batches and the oracle's cache (default: beside the
    model), so a rerun or an interrupted run picks up where it stopped; ``started_at`` (a
    ``time.perf_counter()`` value) lets the report state the main job's time end to end; ``command`` and
    ``config_name`` say in the report how it was made.
    """
    cfg = config or load_benchmark_config()
    t_start = time.perf_counter()
    model_path, out_md = Path(model_path), Path(out_md)
    work_dir = Path(work_dir) if work_dir is not None else model_path.parent / "benchmark"
    fig_dir = out_md.parent / out_md.stem
    fig_dir.mkdir(parents=True, exist_ok=True)
    m = measure(model_path, cfg, work_dir, progress=progress)
    figs = _figures(m, fig_dir)
    m.summary.to_csv(fig_dir / "per_site.csv", index=False)
    m.anatomy.to_csv(fig_dir / "analytic_anatomy.csv", index=False)
    timings = {**(timings or {}), "benchmark_evaluation": m.evaluation_wall_s,
               "benchmark_total": time.perf_counter() - t_start}
    if started_at is not None:
        timings["main_total"] = time.perf_counter() - started_at
    name = config_name if config_name is not None else "(a BenchmarkConfig given in code)"
    result = {"goals": m.goals, "training": m.training.summary, "timings_s": timings, "config": cfg.model_dump(),
              "config_name": name, "model": str(model_path), "sites": m.sites, "focus_site": m.focus,
              "training_provenance": asdict(m.provenance), "code_version": code_version(), "command": command}
    (fig_dir / "summary.json").write_text(json.dumps(result, indent=1, default=float))
    out_md.write_text(report_text(m, figs, out_md, timings, command, name))
    return result
