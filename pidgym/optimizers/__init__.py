"""Optimisers: one ask/tell interface over a bounded box (knows nothing about robots)."""

from pidgym.optimizers.space import SearchSpace

__all__ = ["SearchSpace"]
