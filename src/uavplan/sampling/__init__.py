"""Sampling-based planners (OMPL) as peers of the optimisers; ``ompl`` is an optional extra, imported lazily."""
