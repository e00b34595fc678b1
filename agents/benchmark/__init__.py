"""The benchmark of PPO against the paper's eq. (11), the nominal release and a per-site oracle.

``config`` reads configs/benchmark/*.yaml, ``experiments`` runs and measures, ``plots`` draws,
``text`` writes the Markdown from the measurements, ``report`` puts them together
(:func:`run_benchmark`); ``python -m agents.benchmark --model ...`` is the command line.
"""

from .config import BenchmarkConfig, load_benchmark_config
from .experiments import goals, paired_differences
from .report import run_benchmark

__all__ = ["BenchmarkConfig", "goals", "load_benchmark_config", "paired_differences", "run_benchmark"]
