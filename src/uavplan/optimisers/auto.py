"""``auto``, the recommended planner: coarse-to-fine search chains on one evaluation budget.

The search starts with 3 waypoints (a tenth of n on long missions, n > 34: 5 at n = 50, 10 at n = 100), where
the budget goes far and the route is chosen (by ACOSRA_R), and grows them to the scenario's n in steps of at
most × 3 (3, 5, 10; 3, 6, 14, 30; 10, 22, 46, 100; ...). Four
independent chains run through the coarse stages; between stages a chain's best paths, with
waypoints inserted along their segments (the path itself unchanged), enter the next stage through
the inverse encoding, and the next L-SHADE population is drawn around them. Into a stage of 11
waypoints or more each path enters twice: with the waypoints spread along it, and with its segments
split only as far as the step bound needs and the other waypoints repeated at its corners (fewer
points that follow the terrain). The chains meet in the
L-SHADE stage at n. On long missions (n >= 35; never at the paper's n) the stage at n is cut into
rounds: after each, the best path's corners are pruned greedily (drop the run of up to 5 corners whose
removal lowers the cost most, while one does; the freed waypoints repeat the other corners), and the next
round's L-SHADE starts around the pruned path. An optional CMA-ES polish of the best path
(``polish_share``) is off: measured, it did not help. The same settings serve every scenario;
docs/algorithms.md gives each component's measured contribution. A problem without waypoints runs the stage at n only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..errors import InfeasibleScenarioError
from ..problem import PathProblem, Problem
from .base import InitialPopulation, Optimiser, PopSize, Positive, PositiveInt, Run, initial_population, register

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AutoParams:
    """Settings of ``auto`` (one set for every scenario; docs/algorithms.md for how they were chosen)."""

    pop_size: PopSize = 500  # the protocol's shared initial population (uniform, repaired) at n waypoints
    coarse_waypoints: PositiveInt = 3  # waypoints of the first stage; then up to n in steps of at most × 3
    # long missions: the first stage has at least this share of n's waypoints (10 at n = 100; 3 up to n = 34)
    coarse_fraction: Annotated[float, Field(ge=0, le=1)] = 0.1
    first_share: Annotated[float, Field(ge=0, lt=1)] = 0.3  # share of the budget for the first stage
    coarse_share: Annotated[float, Field(ge=0, lt=1)] = 0.5  # share of the budget spent before the stage at n
    coarse_runs: PositiveInt = 4  # independent searches of the first stage (their best paths go on together)
    coarse_search: Literal["de", "acosrar"] = "acosrar"  # the optimiser of the first stage (it finds the route)
    search: Literal["de", "acosrar"] = "de"  # the optimiser of the later stages
    stage_pop: Annotated[int, Field(ge=4)] = 200  # population of every stage
    elite: PositiveInt = 20  # best distinct paths of a stage carried into the next
    spread: Positive = 0.02  # later stages: the population around the carried paths, σ as a share of the box
    # share of the budget for a CMA-ES polish of the best path (0: none; measured, it did not help)
    polish_share: Annotated[float, Field(ge=0, lt=1)] = 0.0
    polish_sigma: Positive = 0.02  # CMA-ES step size of the polish, in the [0, 1]-scaled box
    polish_popsize: Annotated[int, Field(ge=2)] = 32  # CMA-ES λ of the polish (IPOP restarts from the best path)
    # how a stage's paths enter a stage of at least ``lift_from`` waypoints: "spread" (waypoints spread along the
    # segments), "corners" (segments split only as far as the step bound needs, the other waypoints repeated at
    # the corners) or "both" (each path both ways); into smaller stages always "spread" (measured: into the
    # stage at n = 10 the corners cost case 5 its refinement; into 11 to 100 waypoints they help)
    lift: Literal["spread", "corners", "both"] = "both"
    lift_from: PositiveInt = 11
    # long missions (n >= prune_from): the share of the budget kept back for pruning the best path's corners
    # (greedy: drop the corner whose removal lowers the cost most, the freed waypoints repeating the corners)
    prune_share: Annotated[float, Field(ge=0, lt=1)] = 0.06
    prune_from: PositiveInt = 35
    prune_span: PositiveInt = 5  # pruning: up to this many consecutive corners dropped at once
    prune_rounds: PositiveInt = 4  # long missions: prunings of the stage at n, each followed by more L-SHADE
    prune_split: Annotated[float, Field(gt=0, le=1)] = 0.25  # long missions: the stage at n's share before pruning


class _Stage(Run):
    """A run with its own budget (and maybe its own problem) whose evaluations are also paid by ``parent``.

    It keeps the ``keep`` best distinct solutions it evaluated, to seed the next stage.
    """

    def __init__(self, parent: Run, problem: Problem, budget: int, keep: int) -> None:
        super().__init__(problem, budget)
        self.parent = parent
        self.same = problem is parent.problem
        self.keep = keep
        self.elite_x = np.empty((0, problem.dim))
        self.elite_f = np.empty(0)

    def evaluate(self, population: FloatArray) -> FloatArray:
        """Evaluate through this stage; the parent pays, and sees the costs when it is the same problem."""
        pop = np.atleast_2d(population)
        f = super().evaluate(pop)
        if self.same:
            self.parent.charge(InitialPopulation(pop, f, pop.shape[0]))
        else:
            self.parent.charge(InitialPopulation(np.empty((0, self.parent.problem.dim)), np.empty(0), pop.shape[0]))
        self._remember(pop, f)
        return f

    def charge(self, initial: InitialPopulation) -> None:
        """An initial population the parent has paid for already."""
        super().charge(initial)
        self._remember(initial.x, initial.f)

    def end_iteration(self) -> None:
        """Record this stage's iteration and the parent's."""
        super().end_iteration()
        self.parent.end_iteration()

    def _remember(self, pop: FloatArray, f: FloatArray) -> None:
        if self.keep == 0:
            return
        if self.elite_f.shape[0] >= self.keep:  # most batches hold nothing better than the elite's worst
            better = f < self.elite_f[-1]
            if not better.any():
                return
            pop, f = pop[better], f[better]
        x = np.vstack([self.elite_x, pop])
        fx = np.concatenate([self.elite_f, f])
        ok = np.isfinite(fx)
        x, fx = x[ok], fx[ok]
        _, first = np.unique(fx, return_index=True)  # distinct costs stand for distinct paths
        order = first[np.argsort(fx[first], kind="stable")][: self.keep]
        self.elite_x, self.elite_f = x[order], fx[order]


def waypoint_levels(coarse: int, n: int, ratio: float = 3.0) -> list[int]:
    """Waypoint counts of the stages: from ``coarse`` to n in geometric steps of at most ``ratio``."""
    if coarse >= n:
        return [n]
    steps = math.ceil(math.log(n / coarse) / math.log(ratio) - 1e-9)
    levels = [round(coarse * (n / coarse) ** (i / steps)) for i in range(steps + 1)]
    return sorted(set(levels))


def stage_levels(params: AutoParams, n: int) -> list[int]:
    """Waypoint counts of ``auto``'s stages at n: from the first stage's (3, or a tenth of n when more) up to n."""
    return waypoint_levels(max(params.coarse_waypoints, round(params.coarse_fraction * n)), n)


def insert_waypoints(points: FloatArray, n: int, *, last_free: bool = False) -> FloatArray:
    """n interior waypoints on the polyline ``points`` (start, waypoints, goal): the same path, more waypoints.

    Repeated points are dropped first; each extra point splits the segment whose pieces are longest.
    ``last_free``: none on the last segment (the one to the goal, which the encoding does not bound).
    """
    from ..sampling.convert import pad_polyline

    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    poly = np.vstack([points[:1], points[1:][step > 0.0]])
    if last_free and poly.shape[0] > 2:
        return pad_polyline(poly[:-1], n)[1:]
    if poly.shape[0] - 1 > n + 1:  # more corners than waypoints: keep the path as it is (only when n shrinks)
        return points[1:-1][:n]
    return pad_polyline(poly, n + 1)[1:-1]


def lift(coarse: PathProblem, fine: PathProblem, x: FloatArray) -> FloatArray:
    """Decision vectors of ``coarse`` as decision vectors of ``fine`` describing the same paths.

    The waypoints are inserted in height above ground, where the altitude term wants them (inserted
    in absolute altitude, measured: the lifted paths cost more). A path whose last segment points
    outside the encoding's window (it is free in the coarse path) gets no waypoints there.
    """
    sc = coarse.scenario
    wps = coarse.encoding.decode(np.atleast_2d(x))
    n = fine.scenario.n_waypoints
    polys = [np.vstack([sc.start, w, sc.goal]) for w in wps]
    out, clipped = fine.encoding.encode_rows(np.asarray([insert_waypoints(q, n) for q in polys]))
    for i in np.flatnonzero(clipped).tolist():
        out[i] = fine.encoding.encode(insert_waypoints(polys[i], n, last_free=True))
    return out


def corner_waypoints(points: FloatArray, n: int, r_max: float) -> FloatArray | None:
    """n interior waypoints on the polyline ``points``: segments split only into pieces of at most ``r_max``.

    The waypoints left over repeat the corners (zero-length steps), so the path has as few distinct
    waypoints as the encoding's step bound allows; the segment to the goal is not split (it is not encoded).
    None when the pieces need more than n waypoints.
    """
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    poly = np.vstack([points[:1], points[1:][step > 0.0]])
    inner = poly[:-1]  # start and the distinct waypoints: the encoded steps run between them
    if inner.shape[0] < 2:
        return None
    seg = np.linalg.norm(np.diff(inner, axis=0), axis=1)
    parts = np.maximum(np.ceil(seg / (r_max * (1.0 - 1e-9))).astype(np.intp), 1)
    spare = n - int(parts.sum())
    if spare < 0:
        return None
    # the spare waypoints repeat the corners, as evenly as they go (the first corners get one more)
    repeat = np.full(parts.shape[0], spare // parts.shape[0], dtype=np.intp)
    repeat[: spare % parts.shape[0]] += 1
    out = []
    for s, (c, extra) in enumerate(zip(parts.tolist(), repeat.tolist(), strict=True)):
        frac = np.arange(1, c + 1, dtype=np.float64)[:, None] / c
        out.append(inner[s] + frac * (inner[s + 1] - inner[s]))
        out.append(np.repeat(inner[s + 1][None], extra, axis=0))
    return np.vstack(out)


def lift_corners(coarse: PathProblem, fine: PathProblem, x: FloatArray) -> FloatArray:
    """:func:`lift` with :func:`corner_waypoints`: the same paths, extra waypoints at their corners.

    A path that cannot be held this way is lifted by :func:`lift` (:func:`_encode_corners` gives the vector).
    """
    sc = coarse.scenario
    enc = fine.encoding
    n = fine.scenario.n_waypoints
    wps = coarse.encoding.decode(np.atleast_2d(x))
    out = lift(coarse, fine, x)
    for i, w in enumerate(wps):
        pts = corner_waypoints(np.vstack([sc.start, w, sc.goal]), n, enc.r_max)
        g = None if pts is None else _encode_corners(fine, pts)
        if g is not None:
            out[i] = g
    return out


def _encode_corners(problem: PathProblem, pts: FloatArray) -> FloatArray | None:
    """The decision vector of waypoints ``pts`` with repeated corners; None when the encoding cannot hold them.

    A zero-length step takes the direction of the step after it, so that the search, growing it, moves the
    waypoint along the path.
    """
    enc = problem.encoding
    n = problem.scenario.n_waypoints
    g = enc.encode(pts)
    r, psi, phi = g[:n], g[n : 2 * n], g[2 * n :]
    for j in range(n - 2, -1, -1):  # back to front: a run of zero steps takes the direction after it
        if r[j] == 0.0:
            psi[j], phi[j] = psi[j + 1], phi[j + 1]
    if np.allclose(enc.decode(g), pts, rtol=0.0, atol=1e-6):
        return g
    return None


def pruned_paths(problem: PathProblem, x: FloatArray, span: int = 1) -> FloatArray:
    """Decision vectors of the path ``x`` with a run of 1 to ``span`` consecutive distinct corners dropped.

    One row per run; the waypoints freed repeat the remaining corners (:func:`corner_waypoints`); runs
    whose removal the encoding cannot hold give no row.
    """
    sc = problem.scenario
    pts = np.vstack([sc.start, problem.encoding.decode(np.atleast_2d(x))[0], sc.goal])
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    poly = np.vstack([pts[:1], pts[1:][step > 0.0]])
    rows = []
    for k in range(1, span + 1):
        for i in range(1, poly.shape[0] - k):
            w = corner_waypoints(np.delete(poly, range(i, i + k), axis=0), sc.n_waypoints, problem.encoding.r_max)
            g = None if w is None else _encode_corners(problem, w)
            if g is not None:
                rows.append(g)
    return np.asarray(rows).reshape(-1, problem.dim)


#: A chain's paths between stages: the problem they solve, their decision vectors and costs (best first).
_Carried = tuple[PathProblem, FloatArray, FloatArray]


class Auto(Optimiser):
    """Coarse-to-fine chains (ACOSRA_R, then L-SHADE stages) on the common protocol; see the module docstring."""

    name = "auto"
    Params = AutoParams
    params: AutoParams

    def _search(self, problem: Problem, run: Run, rng: np.random.Generator, initial: InitialPopulation) -> None:
        p = self.params
        total = run.remaining
        polish = int(p.polish_share * total)
        levels = [problem.dim]
        if isinstance(problem, PathProblem):
            levels = stage_levels(p, problem.scenario.n_waypoints)
        # The first stage, where the route is chosen, gets a fixed share; the later coarse ones split the rest.
        middle = len(levels) - 2
        rest = max(p.coarse_share - p.first_share, 0.0)
        shares = [int((p.first_share + (0.0 if middle > 0 else rest)) * total)]
        shares += [int(rest * total / max(middle, 1))] * middle
        # Independent chains through the coarse stages: a route that looks worse with few waypoints
        # can still win with more, so the chains meet only in the stage at n.
        chains: list[_Carried | None] = [None] * p.coarse_runs
        for k, share in zip(levels[:-1], shares[: len(levels) - 1], strict=True):
            assert isinstance(problem, PathProblem)
            stage_problem = PathProblem(
                problem.scenario.with_waypoints(k),
                repair=problem.repair_params,
                init_repair=problem.init_repair,
                backend=problem.backend,
            )
            chains = [self._carry(run, stage_problem, share // len(chains), rng, c) for c in chains]
        seeds = None
        if isinstance(problem, PathProblem):  # the chains' best paths, each chain equally represented
            per = max(1, p.elite // len(chains))
            lifted = [self._lift(c[0], problem, c[1][:per]) for c in chains if c is not None]
            seeds = np.vstack(lifted) if lifted else None
        if isinstance(problem, PathProblem) and problem.scenario.n_waypoints >= p.prune_from:
            self._final_pruned(problem, run, rng, seeds, initial, polish, total)
        else:
            self._stage(run, problem, run.remaining - polish, rng, seeds, initial, 0)
        # The (optional) polish starts from the best path of the whole run (the parent run keeps it).
        if not run.exhausted and run.best_x is not None:
            self._polish(problem, run, rng, run.best_x[None], np.array([run.best_f]))

    def _carry(
        self, run: Run, problem: PathProblem, budget: int, rng: np.random.Generator, carried: _Carried | None
    ) -> _Carried | None:
        """One coarse stage of a chain, from the paths the chain carries (None: a fresh start); its best paths."""
        seeds = None if carried is None else self._lift(carried[0], problem, carried[1])
        stage = self._stage(run, problem, budget, rng, seeds, None, self.params.elite)
        if stage.elite_f.size == 0:
            return carried
        return problem, stage.elite_x, stage.elite_f

    def _lift(self, coarse: PathProblem, fine: PathProblem, x: FloatArray) -> FloatArray:
        """A stage's paths as decision vectors of the next stage, lifted as ``params.lift`` says."""
        p = self.params
        mode = p.lift if fine.scenario.n_waypoints >= p.lift_from else "spread"
        if mode == "spread":
            return lift(coarse, fine, x)
        if mode == "corners":
            return lift_corners(coarse, fine, x)
        # a path the corner lift cannot hold enters spread twice (lift_corners falls back to lift)
        return np.vstack([lift(coarse, fine, x), lift_corners(coarse, fine, x)])

    def _stage(
        self,
        run: Run,
        problem: Problem,
        budget: int,
        rng: np.random.Generator,
        seeds: FloatArray | None,
        shared: InitialPopulation | None,
        keep: int,
    ) -> _Stage:
        """One search of ``budget`` evaluations: from a fresh population, or around the ``seeds`` it is given."""
        from . import make_optimiser

        p = self.params
        stage = _Stage(run, problem, max(1, min(budget, run.remaining)), keep)
        if run.exhausted or budget < 1:
            return stage
        if seeds is None:
            try:
                start = initial_population(problem, p.stage_pop, rng, stage)
            except InfeasibleScenarioError:
                if shared is None:  # a coarse stage: the later stages start without its paths
                    return stage
                start = InitialPopulation(shared.x[:0], shared.f[:0], 0)
            algorithm = p.coarse_search
        else:
            width = problem.upper - problem.lower
            picks = seeds[np.arange(p.stage_pop - seeds.shape[0]) % seeds.shape[0]]
            around = problem.clip(picks + rng.normal(0.0, p.spread, picks.shape) * width)
            x = stage.take(np.vstack([seeds, around]))
            start = InitialPopulation(x, stage.evaluate(x), x.shape[0])
            algorithm = p.search
        if shared is not None:
            stage._remember(shared.x, shared.f)
            start = InitialPopulation(np.vstack([start.x, shared.x]), np.concatenate([start.f, shared.f]), 0)
        stage.end_iteration()
        if not stage.exhausted:
            opt = make_optimiser(algorithm, pop_size=p.stage_pop)
            opt._search(problem, stage, rng, start)
        return stage

    def _final_pruned(
        self,
        problem: PathProblem,
        run: Run,
        rng: np.random.Generator,
        seeds: FloatArray | None,
        initial: InitialPopulation,
        polish: int,
        total: int,
    ) -> None:
        """The stage at n on a long mission: L-SHADE, then ``prune_rounds`` times pruning and L-SHADE around it."""
        p = self.params
        each = int(p.prune_share * total) // p.prune_rounds  # each pruning's budget (it stops when no drop pays)
        search = run.remaining - polish - p.prune_rounds * each
        first = int(p.prune_split * search)
        later = (search - first) // max(p.prune_rounds - 1, 1)
        stage = self._stage(run, problem, first, rng, seeds, initial, p.elite)
        for k in range(p.prune_rounds):
            if run.best_x is None:
                return
            if k:  # around the pruned path and the last stage's best paths
                again = np.vstack([run.best_x[None], stage.elite_x])
                stage = self._stage(run, problem, later, rng, again, None, p.elite)
            self._prune(problem, run, run.remaining - polish - (p.prune_rounds - 1 - k) * (each + later))
        # what the last pruning left (it stops when no drop pays) goes to a last search around the best path
        if run.remaining > polish and run.best_x is not None:
            self._stage(run, problem, run.remaining - polish, rng, run.best_x[None], None, 0)

    def _prune(self, problem: PathProblem, run: Run, budget: int) -> None:
        """Greedy corner pruning of the best path: while it pays, drop the corner whose removal helps most."""
        stop = run.remaining - budget
        while run.best_x is not None and run.remaining > stop:
            cand = pruned_paths(problem, run.best_x, self.params.prune_span)[: run.remaining - stop]
            if cand.shape[0] == 0:
                return
            best = run.best_f
            f = run.evaluate(cand)
            run.end_iteration()
            if not f.min() < best:
                return

    def _polish(self, problem: Problem, run: Run, rng: np.random.Generator, x: FloatArray, f: FloatArray) -> None:
        """CMA-ES from the best path with a small step size, restarts from the best-so-far, to the end."""
        from . import make_optimiser

        p = self.params
        opt = make_optimiser(
            "cmaes",
            pop_size=x.shape[0],
            sigma0=p.polish_sigma,
            restart_x0="best",
            restarts="ipop",
            cma_popsize=p.polish_popsize,
        )
        stage = _Stage(run, problem, run.remaining, 0)
        stage.charge(InitialPopulation(x, f, 0))
        opt._search(problem, stage, rng, InitialPopulation(x, f, 0))


register(
    "auto",
    summary="recommended: 4 chains from 3 waypoints up to n (ACOSRA_R picks the route, L-SHADE refines), one budget",
    reference="uavplan (issue 24), composing ACOSRA_R (Niu et al.) and L-SHADE (Tanabe & Fukunaga 2014)",
)(Auto)
