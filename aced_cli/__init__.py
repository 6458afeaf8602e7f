"""aced: ACED, the actor-critic with generalized energy distance, in pure NumPy."""

__version__ = "0.1.0"
