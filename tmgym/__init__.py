"""tmgym: target-marker release on rotating asteroids — simulator, Gymnasium environment, agents."""

from . import _numba_cache  # noqa: F401  (must run before any compiled kernel is defined)
from . import envs as _envs  # noqa: F401  (registers tmgym/TMRelease-v0 with Gymnasium; light)

__version__ = "0.1.0"
