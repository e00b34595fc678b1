"""The simulation engine: one compiled, batched core under every face."""

from .results import BatchResult, Impact, SimulationResult
from .simulate import simulate, simulate_batch

__all__ = ["BatchResult", "Impact", "SimulationResult", "simulate", "simulate_batch"]
