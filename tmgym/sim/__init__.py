"""The simulation engine: one compiled, batched core under every face."""

from .._parallel import default_threads
from .results import BatchResult, Impact, SimulationResult
from .simulate import simulate, simulate_batch

__all__ = ["BatchResult", "Impact", "SimulationResult", "default_threads", "simulate", "simulate_batch"]
