"""Spherical waypoint encoding (r, ψ, φ per waypoint) and its inverse, batched over a population.

A decision vector holds 3n values laid out as [r_1..r_n, ψ_1..ψ_n, φ_1..φ_n]. Waypoints are
built from the start one step at a time, each coordinate clipped to the map and the relative
altitude band before the next step, as in the reference code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._optional import numba_module
from .scenario import Scenario

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def path_kernels() -> Any:
    """The numba kernels module (``_path_numba``), or None when numba is not importable."""
    return numba_module("_path_numba")


@dataclass(frozen=True, eq=False)
class SphericalEncoding:
    """Bounds and transforms of the spherical encoding for one scenario."""

    n: int
    start: FloatArray
    r_max: float
    phi0: float
    angle_range: float
    phi_axis: str
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    z_range: tuple[float, float]
    r_min: float = 0.0

    @classmethod
    def for_scenario(cls, scenario: Scenario) -> SphericalEncoding:
        """Bounds from the scenario: r in [r_min, r_max] = factors·|ST|/n, ψ in ±range, φ in φ0 ± range."""
        enc = scenario.encoding
        dx, dy = (scenario.goal[:2] - scenario.start[:2]).tolist()
        n = scenario.n_waypoints
        return cls(
            n=n,
            start=scenario.start.copy(),
            r_max=enc.r_max_factor * math.hypot(dx, dy) / n,
            r_min=enc.r_min_factor * math.hypot(dx, dy) / n,
            phi0=math.atan2(dy, dx),
            angle_range=enc.angle_range,
            phi_axis=enc.phi_axis,
            x_range=scenario.terrain.x_range,
            y_range=scenario.terrain.y_range,
            z_range=scenario.altitude,
        )

    @property
    def dim(self) -> int:
        """Number of decision variables, 3n."""
        return 3 * self.n

    @cached_property
    def lower(self) -> FloatArray:
        """Lower bound of each decision variable (read-only)."""
        n, a = self.n, self.angle_range
        out = np.concatenate([np.full(n, self.r_min), np.full(n, -a), np.full(n, self.phi0 - a)])
        out.setflags(write=False)
        return out

    @cached_property
    def upper(self) -> FloatArray:
        """Upper bound of each decision variable (read-only)."""
        n, a = self.n, self.angle_range
        out = np.concatenate([np.full(n, self.r_max), np.full(n, a), np.full(n, self.phi0 + a)])
        out.setflags(write=False)
        return out

    def clip(self, genomes: FloatArray) -> FloatArray:
        """Clamp decision vectors to the bounds."""
        return np.clip(genomes, self.lower, self.upper)

    def decode(self, genomes: FloatArray) -> FloatArray:
        """Decision vectors (m, 3n) -> waypoints (m, n, 3) with z above ground (numba when available)."""
        kernels = path_kernels()
        if kernels is None:
            return self.decode_numpy(genomes)
        g = np.ascontiguousarray(genomes, dtype=np.float64)
        single = g.ndim == 1
        g = g.reshape(-1, 3 * self.n)
        out = np.empty((g.shape[0], self.n, 3))
        kernels.decode(
            g, self.n, self.start, self.phi_axis == "reference", *self.x_range, *self.y_range, *self.z_range, out
        )
        return out[0] if single else out

    def decode_numpy(self, genomes: FloatArray) -> FloatArray:
        """The numpy reference of :meth:`decode`."""
        g = np.asarray(genomes, dtype=np.float64)
        single = g.ndim == 1
        g = g.reshape(-1, 3 * self.n)
        n = self.n
        r, psi, phi = g[:, :n], g[:, n : 2 * n], g[:, 2 * n :]
        horiz = r * np.cos(psi)
        if self.phi_axis == "reference":
            dx, dy = horiz * np.sin(phi), horiz * np.cos(phi)
        else:
            dx, dy = horiz * np.cos(phi), horiz * np.sin(phi)
        dz = r * np.sin(psi)
        out = np.empty((g.shape[0], n, 3))
        x = np.full(g.shape[0], self.start[0])
        y = np.full(g.shape[0], self.start[1])
        z = np.full(g.shape[0], self.start[2])
        # Each clipped waypoint is the origin of the next step, so this recursion is inherently
        # sequential over waypoints (n steps), while vectorised over the population.
        for j in range(n):
            x = np.clip(x + dx[:, j], *self.x_range)
            y = np.clip(y + dy[:, j], *self.y_range)
            z = np.clip(z + dz[:, j], *self.z_range)
            out[:, j, 0], out[:, j, 1], out[:, j, 2] = x, y, z
        return out[0] if single else out

    def encode(self, waypoints: FloatArray, *, clip: bool = True) -> FloatArray:
        """Waypoints (m, n, 3) with z above ground -> decision vectors (m, 3n), clipped to the bounds.

        Exact inverse of :meth:`decode` for waypoints whose steps lie inside the bounds.
        """
        return self.encode_rows(waypoints, clip=clip)[0]

    def encode_rows(self, waypoints: FloatArray, *, clip: bool = True) -> tuple[FloatArray, BoolArray]:
        """:meth:`encode`, and per row whether clipping to the bounds changed it (its decoding moves then)."""
        kernels = path_kernels()
        if kernels is None:
            g = self.encode_numpy(waypoints, clip=False)
            gc = self.clip(g) if clip else g
            return gc, np.asarray((gc != g).any(axis=-1))
        w = np.ascontiguousarray(waypoints, dtype=np.float64)
        single = w.ndim == 2
        w = w.reshape(-1, self.n, 3)
        dx, dy, dz, horiz = (np.empty(w.shape[:2]) for _ in range(4))
        kernels.steps(w, self.start, dx, dy, dz, horiz)
        # numpy's arctan2 (SIMD) is kept so that the result is bit-identical to encode_numpy.
        psi = np.arctan2(dz, horiz)
        phi = np.arctan2(dx, dy) if self.phi_axis == "reference" else np.arctan2(dy, dx)
        g = np.empty((w.shape[0], 3 * self.n))
        clipped = np.empty(w.shape[0], dtype=np.bool_)
        kernels.assemble(horiz, dz, psi, phi, self.phi0, self.lower, self.upper, clip, g, clipped)
        return (g[0], clipped[:1]) if single else (g, clipped)

    def encode_numpy(self, waypoints: FloatArray, *, clip: bool = True) -> FloatArray:
        """The numpy reference of :meth:`encode`."""
        w = np.asarray(waypoints, dtype=np.float64)
        single = w.ndim == 2
        w = w.reshape(-1, self.n, 3)
        prev = np.concatenate([np.broadcast_to(self.start, (w.shape[0], 1, 3)), w[:, :-1]], axis=1)
        d = w - prev
        horiz = np.hypot(d[..., 0], d[..., 1])
        r = np.sqrt(horiz**2 + d[..., 2] ** 2)
        psi = np.arctan2(d[..., 2], horiz)
        if self.phi_axis == "reference":
            phi = np.arctan2(d[..., 0], d[..., 1])
        else:
            phi = np.arctan2(d[..., 1], d[..., 0])
        # Bring φ to within ±π of the window centre so a window that straddles ±π still works.
        phi = self.phi0 + np.remainder(phi - self.phi0 + math.pi, 2 * math.pi) - math.pi
        g = np.concatenate([r, psi, phi], axis=1)
        if clip:
            g = self.clip(g)
        return g[0] if single else g
