"""tmgym: target-marker release on rotating asteroids — simulator, Gymnasium environment, agents."""

__version__ = "0.1.0"
