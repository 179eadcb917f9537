"""3-D dynamic window approach following a global path (paper §4.3, Alg. 3).

The path followed is the *reference*: the global path, moved ``reference_slack`` metres inside the altitude
band and out of the grown static cylinders where it comes closer (:meth:`DwaPlanner._holdable`), so that the
carrot and the corridor never pull the UAV onto a constraint's edge. Each control step:

1. progress: the nearest point of the reference up to 30 m ahead of the previous one (never back) and the
   sub-goal, a carrot point ``lookahead`` metres further along it (the goal itself near the end);
2. the dynamic window: velocities reachable within one step (|u - v| <= a_max dt) and allowed
   (|u| <= v_max), sampled on a lattice plus full-acceleration directions (:func:`sample_window`);
3. every sample is rolled out over ``horizon`` seconds at once, as an (S, K, 3) array: constant
   acceleration to u during the first step, then constant velocity u;
4. hard constraints, each as a violation (> 0 is violated) at every check point: leaving the map,
   the altitude band above ground, the inflated static cylinders and prisms, the inflated moving spheres at their
   *predicted* positions, and the corridor around the global path. A sample is admissible when no
   violation is positive, or, if the UAV already violates a constraint, when it does not make that
   one worse (so it can recover);
5. if no sample is admissible over the whole horizon, the static constraints (map, band, cylinders,
   corridor) are checked instead on each sample's *stopping* rollout (u for one step, then full
   deceleration to rest, checked every dt; Fox et al.'s admissible velocities), the moving spheres still
   over the horizon. The brake command's stopping rollout is the rest of the previous one, so once in
   this tier braking stays admissible. If a sphere in sight leaves nothing admissible, a third tier lets
   the altitude band and the corridor give way (not the ground, the cylinders or the map): a collision
   outranks the mission constraints. Only when every tier is empty does the UAV brake regardless (logged);
6. cost (lower is better): heading to the sub-goal (steered around a blocking sphere), speed error,
   mean deviation from the global path, proximity to static cylinders and to the predicted moving
   spheres (and, off by default, to the edges of the altitude band). The admissible sample of least
   cost is flown.

Only spheres within ``sense`` metres (surface distance) are seen: the environment is partially unknown.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from ..geometry import above_ground, push_out_of_cylinders, push_out_of_prisms
from ..limits import check_rollout_points
from ..scenario import Scenario
from ..spatial_index import cost_index, ground_envelopes, prism_index
from .dynamics import UavLimits, brake_command, sample_window
from .errors import FlightParameterError
from .globalpath import GlobalPath, absolute_point
from .obstacles import MovingObstacles
from .statics import StaticSolids, coordinate_slack

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
_EPS = 1e-9


@dataclass(frozen=True)
class DwaParams:
    """Local planner settings (distances in metres, times in seconds)."""

    horizon: float = 3.0  #: rollout length (the authors' 3.0 s prediction time)
    check_step: float = 0.25  #: time between rollout check points (the corridor: about every 0.75 s)
    grid: int = 9  #: lattice points per axis of the window's box
    shell: int = 64  #: extra full-acceleration directions
    lookahead: float = 30.0  #: carrot distance along the global path
    corridor: float = 60.0  #: hard limit on the distance from the reference (the global path, moved if need be)
    sense: float = 100.0  #: sensing range for moving spheres (surface distance)
    prediction: Literal["constant_velocity", "model"] = "constant_velocity"
    static_margin: float = 2.0  #: beyond radius + UAV size
    moving_margin: float = 2.0  #: beyond radius + UAV size
    moving_margin_rate: float = 0.5  #: extra margin per second of prediction
    steer_buffer: float = 5.0  #: extra radius when steering the heading around a blocking sphere
    pass_behind_speed: float = 1.0  #: a sphere crossing the line of sight faster than this is passed behind
    static_influence: float = 15.0  #: clearance below which the static cost grows
    moving_influence: float = 30.0
    band_influence: float = 10.0
    w_heading: float = 1.0
    w_speed: float = 1.0
    w_path: float = 0.5
    w_static: float = 1.0
    w_moving: float = 3.0
    w_band: float = 0.0  #: off by default: the global path may itself run near a band edge
    approach_decel: float = 0.5  #: fraction of a_max used to plan the stop at the goal
    goal_tolerance: float = 2.0
    #: the reference followed is the global path moved at least this far inside the hard constraints where it
    #: comes closer (band, inflated cylinders); 0 moves only the points that break them
    reference_slack: float = 3.0

    def __post_init__(self) -> None:
        positive = ("horizon", "check_step", "lookahead", "corridor", "goal_tolerance", "approach_decel")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise FlightParameterError(f"{name} must be a positive number, got {value:g}")
        for name in ("sense", "static_margin", "moving_margin", "moving_margin_rate", "reference_slack"):
            value = getattr(self, name)
            if not value >= 0:
                raise FlightParameterError(f"{name} must be >= 0, got {value:g}")
        check_rollout_points(self.horizon, self.check_step, "a horizon", "use a shorter --horizon")
        if self.grid < 2 or self.shell < 0:
            raise FlightParameterError(f"grid must be >= 2 and shell >= 0, got {self.grid} and {self.shell}")
        if self.prediction not in ("constant_velocity", "model"):
            raise FlightParameterError(f"prediction must be 'constant_velocity' or 'model', got {self.prediction!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return asdict(self)


@dataclass(frozen=True)
class Decision:
    """The command chosen at one control step and why."""

    u: FloatArray
    samples: int
    admissible: int  #: samples passing the (recovery-relaxed) hard constraints over the horizon
    feasible: int  #: samples with no violation at all over the horizon
    stopping: int  #: samples admissible on their stopping rollout (computed only when ``admissible`` is 0)
    tier: int  #: 1 horizon, 2 stopping rollout, 3 emergency (band and corridor relaxed), 0 braked
    braked: bool  #: nothing admissible in any tier: full deceleration
    carrot: FloatArray
    visible: int  #: moving spheres within sensing range


def _proximity(clearance: FloatArray, influence: float) -> FloatArray:
    """0 beyond ``influence``, rising quadratically to 1 at zero clearance (and beyond)."""
    return np.square(np.clip(1.0 - clearance / influence, 0.0, None))


def _push_out(
    pts: FloatArray, solids: StaticSolids, push: Callable[[FloatArray, Any, float], bool], gap: float
) -> bool:
    """``push(pts, solids, gap)`` (one of the geometry's pushes out of the solids, which visit every solid in order)
    on only the solids it moves points off: the first one touched, then the first after it on the moved points,
    and so on. In place; True when a point moved."""
    moved = False
    k = solids.first_touched(pts, gap, 0)
    while k >= 0:
        moved |= push(pts, solids.source.subset(np.array([k])), gap)
        k = solids.first_touched(pts, gap, k + 1)
    return moved


class DwaPlanner:
    """The local planner: holds the scene, the global path and the progress along it."""

    def __init__(
        self,
        scenario: Scenario,
        path: GlobalPath,
        limits: UavLimits | None = None,
        params: DwaParams | None = None,
        moving: MovingObstacles | None = None,
    ) -> None:
        self.scenario = scenario
        self.path = path
        self.limits = limits or UavLimits()
        self.params = params or DwaParams()
        self.moving = moving or MovingObstacles()
        lim, prm = self.limits, self.params
        k = max(1, math.ceil(prm.horizon / prm.check_step - 1e-9))
        tau = np.linspace(prm.horizon / k, prm.horizon, k)
        # The state after this step is always checked: every executed position has passed every hard check.
        if tau[0] > lim.dt + 1e-9:
            tau = np.concatenate([[lim.dt], tau])
        self.tau = tau
        k = tau.shape[0]
        # Rollout: position = p + v * a + (u - v) * b + u * c (constant acceleration for dt, then constant u).
        t1 = np.minimum(tau, lim.dt)
        self._a = t1[None, :, None]
        self._b = (0.5 * t1 * t1 / lim.dt)[None, :, None]
        self._c = np.maximum(tau - lim.dt, 0.0)[None, :, None]
        # Stopping rollout, checked at every multiple of dt until rest from full speed.
        self._stop_steps = 1 + math.ceil(lim.max_speed / lim.max_accel / lim.dt - 1e-9)
        self._sigma = np.arange(self._stop_steps, dtype=np.float64) * lim.dt  # time braking, after the first step
        self._cyl = scenario.obstacles
        self._prisms = scenario.prisms  # grown by the same inflation as the cylinders, sideways and vertically
        # The spatial indexes (boxes of influence hold each obstacle's own solid): the static constraint looks
        # only at the obstacles listed near the UAV (disabled indexes: at every one), measured by numba kernels.
        self._cyl_solids = StaticSolids.of_cylinders(self._cyl, cost_index(scenario))
        self._prism_solids = StaticSolids.of_prisms(self._prisms, prism_index(scenario))
        terrain = scenario.terrain
        elev = terrain.elevation
        ranges = np.array([*terrain.x_range, *terrain.y_range, elev.min(), elev.max(), *scenario.altitude])
        self._slack = max(coordinate_slack(ranges), self._cyl_solids.slack, self._prism_solids.slack)
        # The scenario's obstacle margin holds for the local planner too (when larger than its own).
        self._inflate = scenario.cost.uav_size + max(prm.static_margin, scenario.safety.obstacle_margin)
        self._moving_req = scenario.cost.uav_size + prm.moving_margin + prm.moving_margin_rate * tau
        self._moving_req0 = scenario.cost.uav_size + prm.moving_margin
        # The corridor (60 m wide by default) is checked every ~0.75 s of the rollout, always at its end.
        stride = max(1, round(0.75 / (prm.horizon / k)))
        self._corridor_idx = np.arange(k - 1, -1, -stride)[::-1]
        self.goal = absolute_point(scenario, scenario.goal)
        self.s = 0.0
        self._reach = lim.max_speed * prm.horizon
        # Conservative ground envelopes for the horizon rollouts: a point between two check points lies within
        # ``spacing`` metres of both, so within ``radius`` cells of each one's nearest cell. Checking the band
        # against the highest (lowest) ground that near covers the whole straight rollout, not just its points.
        spacing = lim.max_speed * float(np.max(np.diff(np.concatenate([[0.0], tau]))))
        radius = math.floor(spacing / scenario.terrain.cell) + 1  # in cells
        self._ground_hi, self._ground_lo = ground_envelopes(scenario.terrain, radius)
        # Likewise the corridor, checked only every ``stride`` points: the distance to the path is 1-Lipschitz.
        corridor_gap = float(np.max(np.diff(np.concatenate([[0.0], tau[self._corridor_idx]]))))
        self._corridor_slack = 0.5 * lim.max_speed * corridor_gap
        # The reference actually followed (carrot, corridor, path cost): the global path where a UAV on it passes
        # the horizon check, else moved inside. A path on (or across) a constraint's edge, e.g. a polyline whose
        # band is checked only at its waypoints, would otherwise pull the UAV onto that edge, where the carrot's
        # pull and the constraint's push leave hovering the cheapest admissible command.
        self.path = self._holdable(path)

    def _holdable(self, path: GlobalPath) -> GlobalPath:
        """The global path moved ``reference_slack`` inside the band and the grown cylinders where it comes closer.

        Out of (or over) the cylinders, then up or down into the band as the horizon check sees it (the ground
        envelopes); twice, as each move can undo the other. Returns ``path`` itself when nothing moves.
        """
        sc, slack = self.scenario, self.params.reference_slack
        terrain = sc.terrain
        pts = path.points.copy()
        zmin, zmax = sc.altitude
        moved = False
        for _ in range(2):
            if _push_out(pts, self._cyl_solids, push_out_of_cylinders, self._inflate + slack):
                moved = True
                pts[:, 0], pts[:, 1] = terrain.clamp(pts[:, 0], pts[:, 1])
            if _push_out(pts, self._prism_solids, push_out_of_prisms, self._inflate + slack):
                moved = True
                pts[:, 0], pts[:, 1] = terrain.clamp(pts[:, 0], pts[:, 1])
            row, col = terrain.cell_index(pts[:, 0], pts[:, 1])
            lo = self._ground_hi[row, col] + zmin + slack
            hi = self._ground_lo[row, col] + zmax - slack
            z = np.where(lo <= hi, np.clip(pts[:, 2], lo, hi), 0.5 * (lo + hi))
            moved |= bool(np.any(z != pts[:, 2]))
            pts[:, 2] = z
        if not moved:
            return path
        return GlobalPath(pts, path.spacing, max(path.tolerance, 1.0), loop_gap=0.0)

    # ------------------------------------------------------------------ progress along the path
    def update_progress(self, p: FloatArray) -> float:
        """Advance the arc-length progress to the nearest path point up to 30 m ahead (it never goes back)."""
        # Never back: where the path doubles back on itself (a hairpin, a spur) both legs are equally near, and
        # stepping back onto the first leg turns the carrot round, again and again at the hairpin's tip.
        self.s, _ = self.path.closest(p, self.s, self.s + 30.0)
        return self.s

    def carrot(self) -> FloatArray:
        """The current sub-goal."""
        if self.s + self.params.lookahead >= self.path.length:
            return self.goal
        return self.path.point_at(self.s + self.params.lookahead)

    def distance_to_go(self, p: FloatArray) -> float:
        """Remaining distance: path length still ahead, at least the straight distance to the goal."""
        return max(float(np.linalg.norm(self.goal - p)), self.path.length - self.s)

    # ------------------------------------------------------------------ rollouts
    def rollout(self, p: FloatArray, v: FloatArray, u: FloatArray) -> FloatArray:
        """Positions (S, K, 3) of every sample at the check times :attr:`tau`."""
        return p + v * self._a + (u - v)[:, None, :] * self._b + u[:, None, :] * self._c

    def stopping_rollout(self, p: FloatArray, v: FloatArray, u: FloatArray) -> FloatArray:
        """Positions (S, J, 3) at t = dt, 2 dt, ...: reach u in one step, then brake at a_max to rest."""
        lim = self.limits
        p1 = p + 0.5 * (v + u) * lim.dt  # (S, 3)
        speed = np.sqrt(np.einsum("ij,ij->i", u, u))
        sigma = np.minimum(self._sigma[None, :], (speed / lim.max_accel)[:, None])  # (S, J)
        travel = speed[:, None] * sigma - 0.5 * lim.max_accel * sigma * sigma  # distance along u
        direction = u / np.maximum(speed, _EPS)[:, None]
        return p1[:, None, :] + travel[..., None] * direction[:, None, :]

    # ------------------------------------------------------------------ constraints
    def _static_violations(
        self,
        pts: FloatArray,
        p: FloatArray,
        corridor_idx: NDArray[np.intp] | None,
        envelope: bool,
        mission: bool = True,
    ) -> tuple[list[FloatArray], list[float], dict[str, FloatArray]]:
        """Worst violation per sample for map, band, cylinders and prisms, corridor; the same at p; cost inputs.

        With ``envelope`` (the horizon rollouts, checked at coarse points) the band is checked against the
        ground envelopes and the corridor with its slack, so that the straight lines between the check points
        are covered; without it (the stopping rollouts, checked every dt) against the DEM itself. Without
        ``mission`` the altitude band and the corridor give way to a bare ground clearance (emergency tier).
        """
        prm, sc = self.params, self.scenario
        terrain = sc.terrain
        x, y, z = pts[..., 0], pts[..., 1], pts[..., 2]
        fams: list[FloatArray] = []
        now: list[float] = []
        extra: dict[str, FloatArray] = {}
        (x0, x1), (y0, y1) = terrain.x_range, terrain.y_range
        fams.append(np.maximum(np.maximum(x0 - x, x - x1), np.maximum(y0 - y, y - y1)).max(1))
        now.append(max(x0 - p[0], p[0] - x1, y0 - p[1], p[1] - y1))
        zmin, zmax = sc.altitude
        if envelope:
            row, col = terrain.cell_index(x, y)
            h_lo = z - self._ground_hi[row, col]
            h_hi = z - self._ground_lo[row, col]
            h = h_lo
        else:
            h = above_ground(terrain, pts)
            h_lo = h_hi = h
        ground = float(terrain.height_at(*terrain.clamp(p[0], p[1])))
        if mission:
            fams.append(np.maximum(zmin - h_lo, h_hi - zmax).max(1))
            now.append(max(zmin - (p[2] - ground), (p[2] - ground) - zmax))
            extra["band_clear"] = np.minimum(h_lo - zmin, zmax - h_hi).min(1)
        else:
            fams.append((self._inflate - h_lo).max(1))
            now.append(self._inflate - (p[2] - ground))
        reach = self._reach + prm.static_influence
        # A rollout point farther than this from a solid neither violates it nor adds to its proximity cost.
        far = self._inflate + prm.static_influence + self._slack
        for solids in (self._cyl_solids, self._prism_solids):
            got = solids.near(p, reach)
            if got is None:
                continue
            fam, worst, _, prox = solids.violations(pts, got, self._inflate, far, prm.static_influence)
            fams.append(fam)
            now.append(worst)
            # The proximity cost sums over cylinders and prisms alike: (S, C + P).
            extra["prox"] = np.concatenate([extra["prox"], prox], axis=1) if "prox" in extra else prox
        if not mission:
            return fams, now, extra
        # Corridor: a rollout point is within reach of p, so its nearest path point is within reach + dev_now
        # of p; search the arc lengths that far (plus slack) either side of the progress point.
        dev_now = float(self.path.distances(p[None], self.s - 20.0, self.s + 20.0)[0])
        window = self._reach + dev_now + 10.0
        sub = pts if corridor_idx is None else pts[:, corridor_idx]
        dev = self.path.distances(sub, self.s - window, self.s + window)
        fams.append(dev.max(1) - (prm.corridor - (self._corridor_slack if envelope else 0.0)))
        now.append(dev_now - prm.corridor)
        extra["dev"] = dev
        return fams, now, extra

    @staticmethod
    def _admissible(fams: list[FloatArray], now: list[float]) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """(strictly feasible, admissible): no violation, or none worse than the current one."""
        viol = np.stack(fams, axis=1)
        allowed = np.maximum(np.asarray(now), 0.0) + 1e-6
        return np.all(viol <= 1e-6, axis=1), np.all(viol <= allowed, axis=1)

    def control(self, p: FloatArray, v: FloatArray, t: float) -> Decision:
        """Choose the velocity command for the step starting at time t in state (p, v)."""
        prm, lim = self.params, self.limits
        p = np.asarray(p, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        self.update_progress(p)
        carrot = self.carrot()
        u = sample_window(v, lim, prm.grid, prm.shell)
        n = u.shape[0]
        pts = self.rollout(p, v, u)  # (S, K, 3)
        fams, now, extra = self._static_violations(pts, p, self._corridor_idx, True)

        # Moving spheres within sensing range, at their predicted positions.
        moving_cost = np.zeros(n)
        moving_fam: FloatArray | None = None
        moving_now = 0.0
        visible = 0
        if self.moving.count:
            c_now = self.moving.positions(t)
            seen = np.linalg.norm(c_now - p, axis=1) - self.moving.radius <= prm.sense
            visible = int(seen.sum())
            if visible:
                radii = self.moving.radius[seen]
                vel = self.moving.velocities(t)[seen]
                if prm.prediction == "model":
                    pred = self.moving.positions(t + self.tau)[:, seen]  # (K, M, 3)
                else:
                    pred = c_now[seen] + self.tau[:, None, None] * vel  # (K, M, 3)
                gap = np.linalg.norm(pts[:, :, None, :] - pred[None], axis=-1) - radii  # (S, K, M)
                moving_fam = (self._moving_req[None, :, None] - gap).max(axis=(1, 2))
                gap_now = np.linalg.norm(c_now[seen] - p, axis=1) - radii
                moving_now = float((self._moving_req0 - gap_now).max())
                moving_cost = _proximity(gap.min(axis=1) - self._moving_req0, prm.moving_influence).sum(axis=1)
        if moving_fam is not None:
            fams.append(moving_fam)
            now.append(moving_now)
        feasible, admissible = self._admissible(fams, now)

        # Costs.
        speed = np.sqrt(np.einsum("ij,ij->i", u, u))
        target = carrot - p
        if visible:
            target = self._steer(p, carrot, c_now[seen], radii, vel)
        norm_target = float(np.linalg.norm(target))
        if norm_target > _EPS:
            cosang = (u @ target) / (np.maximum(speed, _EPS) * norm_target)
            heading = np.where(speed > 1e-6, 0.5 * (1.0 - cosang), 0.5)
        else:
            heading = np.zeros(n)
        v_des = min(lim.max_speed, math.sqrt(2.0 * prm.approach_decel * lim.max_accel * self.distance_to_go(p)))
        v_des = min(v_des, self._slope_speed(target, norm_target))
        cost = (
            prm.w_heading * heading
            + prm.w_speed * np.square((speed - v_des) / lim.max_speed)
            + prm.w_path * np.square(extra["dev"] / prm.corridor).mean(axis=1)
            + prm.w_moving * moving_cost
        )
        if "prox" in extra:
            cost += prm.w_static * extra["prox"].sum(axis=1)
        if prm.w_band:
            cost += prm.w_band * _proximity(extra["band_clear"], prm.band_influence)

        n_adm = int(admissible.sum())
        n_stop = 0
        if n_adm == 0:
            # Second tier: static constraints on the stopping rollouts (checked every dt), moving ones as before.
            stop_fams, stop_now, _ = self._static_violations(self.stopping_rollout(p, v, u), p, None, False)
            if moving_fam is not None:
                stop_fams.append(moving_fam)
                stop_now.append(moving_now)
            _, admissible = self._admissible(stop_fams, stop_now)
            n_stop = int(admissible.sum())
        n_emergency = 0
        if n_adm == 0 and n_stop == 0 and moving_fam is not None:
            # Third tier, only with a sphere in sight: a collision outranks the mission constraints, so the band
            # and the corridor give way (the ground, the cylinders and the map do not).
            em_fams, em_now, _ = self._static_violations(self.stopping_rollout(p, v, u), p, None, False, False)
            em_fams.append(moving_fam)
            em_now.append(moving_now)
            _, admissible = self._admissible(em_fams, em_now)
            n_emergency = int(admissible.sum())
        tier = 1 if n_adm else 2 if n_stop else 3 if n_emergency else 0
        if tier:
            command = u[int(np.argmin(np.where(admissible, cost, np.inf)))]
        else:
            command = brake_command(v, lim)
        return Decision(command, n, n_adm, int(feasible.sum()), n_stop, tier, tier == 0, carrot, visible)

    def _slope_speed(self, target: FloatArray, norm_target: float) -> float:
        """The fastest speed towards ``target`` the vehicle's climb or descent rate lets it hold (inf: no limit).

        Without it a climb-limited UAV keeps full horizontal speed, falls below the path it should follow and
        drifts to the corridor's edge before it can regain the height."""
        lim = self.limits
        if norm_target <= _EPS:
            return math.inf
        slope = float(target[2]) / norm_target
        rate = lim.max_climb if slope > 0.0 else lim.max_descent
        if rate is None or abs(slope) < 1e-12:
            return math.inf
        return rate / abs(slope)

    def _steer(
        self, p: FloatArray, carrot: FloatArray, centres: FloatArray, radii: FloatArray, vel: FloatArray
    ) -> FloatArray:
        """Direction for the heading term: to the sub-goal, or grazing the first sphere that blocks the way.

        A sphere blocks when the segment from p to the sub-goal passes within its radius + UAV size + margin
        + ``steer_buffer``. The heading then aims at the edge of that inflated sphere, so that the UAV goes
        around instead of waiting in front of it. Eight sides around the sphere are tried, nearest first to
        the preferred one (behind a sphere that crosses the line of sight, else the sub-goal's side; dead ahead
        and still, the right-hand side); the first whose straight line past the sphere stays on the map, in the
        altitude band, in the corridor and clear of the cylinders and the other spheres is taken.
        """
        d = carrot - p
        length = float(np.linalg.norm(d))
        if length < _EPS:
            return d
        d_hat = d / length
        rho = radii + self.scenario.cost.uav_size + self.params.moving_margin + self.params.steer_buffer
        w = centres - p
        along = np.clip(w @ d_hat, 0.0, length)
        miss = np.linalg.norm(w - along[:, None] * d_hat, axis=1)
        blocking = np.flatnonzero(miss < rho)
        if blocking.size == 0:
            return d
        k = int(blocking[np.argmin(along[blocking])])
        dist = float(np.linalg.norm(w[k]))
        w_hat = w[k] / max(dist, _EPS)
        lateral = vel[k] - (vel[k] @ w_hat) * w_hat  # the sphere's motion across the line of sight
        if np.linalg.norm(lateral) > self.params.pass_behind_speed:
            side = -lateral  # pass behind a sphere that crosses: it moves away from that side
        else:
            side = d_hat - (d_hat @ w_hat) * w_hat  # the sub-goal's side, perpendicular to the sphere's bearing
            if np.linalg.norm(side) < 1e-3:
                side = -lateral
                if np.linalg.norm(side) < 1e-3:
                    side = np.cross(w_hat, [0.0, 0.0, 1.0])  # still sphere dead ahead: keep right
                    if np.linalg.norm(side) < 1e-3:
                        side = np.array([1.0, 0.0, 0.0])
        e0 = side / np.linalg.norm(side)
        e1 = np.cross(w_hat, e0)
        phi = np.radians([0.0, 45.0, -45.0, 90.0, -90.0, 135.0, -135.0, 180.0])
        sides = np.cos(phi)[:, None] * e0 + np.sin(phi)[:, None] * e1  # (8, 3)
        if dist <= rho[k]:
            dirs = sides  # inside the buffer: slide around
            reach = rho[k]
        else:
            alpha = math.asin(rho[k] / dist)
            dirs = math.cos(alpha) * w_hat + math.sin(alpha) * sides
            reach = math.sqrt(dist * dist - rho[k] * rho[k]) + rho[k]
        reach = min(reach, 2.0 * self._reach)
        pts = p + np.linspace(3.0, reach, 8)[None, :, None] * dirs[:, None, :]  # (8, L, 3)
        ok = self._static_clear(pts, p)
        others = np.delete(np.arange(centres.shape[0]), k)
        if others.size:
            gap = np.linalg.norm(pts[:, :, None, :] - centres[others], axis=-1) - radii[others]
            ok &= (gap > self._moving_req0).all(axis=(1, 2))
        first = np.flatnonzero(ok)
        return dirs[int(first[0])] if first.size else dirs[0]

    def _static_clear(self, pts: FloatArray, p: FloatArray) -> NDArray[np.bool_]:
        """For each row of points (R, L, 3): on the map, in the band, in the corridor, off the inflated cylinders
        and prisms."""
        sc, prm = self.scenario, self.params
        terrain = sc.terrain
        x, y = pts[..., 0], pts[..., 1]
        ok = terrain.contains(x, y).all(axis=1)
        h = above_ground(terrain, pts)
        ok &= ((h >= sc.altitude[0]) & (h <= sc.altitude[1])).all(axis=1)
        ok &= ~self._cyl_solids.violated(pts, p, self._inflate)
        ok &= ~self._prism_solids.violated(pts, p, self._inflate)
        window = float(np.max(np.linalg.norm(pts - p, axis=-1))) + prm.corridor + 10.0
        ok &= (self.path.distances(pts, self.s - window, self.s + window) <= prm.corridor).all(axis=1)
        return np.asarray(ok, dtype=bool)
