"""Registers OMPL's sampling-based planners (:mod:`uavplan.sampling.planners`); ompl loads when one is built."""

from __future__ import annotations

from ..sampling import planners as planners
