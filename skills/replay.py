"""Online jerk-limited joint motion through waypoints with ruckig's community edition.

The community edition plans one state-to-state motion at a time: intermediate waypoints need
the cloud (offline they fail) and position limits are silently ignored. :class:`JointReplay`
therefore chains state-to-state segments itself, with one ``Ruckig.update`` per control period.

Blending. At an intermediate waypoint ``w`` with incoming and outgoing directions ``u_in`` and
``u_out`` (unit vectors in joint space) the replay switches early: it runs straight toward
``w`` until it is ``r`` short of it (the entry ``w - r u_in``), then turns toward the exit
``w + r u_out`` on the next segment, and runs straight on from there. It passes the entry and
the exit at a corner speed ``c`` (``c u_in``, ``c u_out``, zero acceleration), chosen where it is
safe (:func:`corner_speeds`); a waypoint where that is not safe (a turn of more than 90°, too
short a segment) is reached exactly and at rest. The final waypoint is always reached exactly,
at rest. A corner is given the duration in which every joint covers its part of the corner at
the mean of its boundary speeds: a time-optimal corner would be shorter and bulge out, and other
durations may fall into ruckig's blocked intervals of the fast joints and become long detours.
The corner then cuts the polyline by less than ``r sin(φ/2)`` (φ the turn angle), in joint
space.

Straight lines. Between corners the motion is phase synchronised, i.e. exactly on the straight
joint-space line that :func:`tendtree.skills.waypoints.simplify` checked for collisions. Two
details make ruckig accept phase synchronisation every time:

* it requires the position difference and the boundary velocities to be collinear to within
  machine epsilon (absolute), so the boundary velocities are rounded to the nearest exactly
  collinear floating-point vector (a change of ~1e-16 rad/s) before each straight segment;
* with unequal per-joint limits the scaled profile of the limiting joint can violate another
  joint's limit, so each straight segment runs with the limits along its line
  (``v_line |u_j|`` per joint, ``v_line = min_j v_j / |u_j|``), which are never above the
  joint's own and give the same time-optimal motion on the line.

Otherwise ruckig silently falls back to time synchronisation and the segment bends.
Joint limits are enforced here: the position extrema of every new plan and every commanded
position are checked, and a violation stops the replay with a :class:`KinematicsError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Real

import numpy as np
import ruckig
from ruckig import InputParameter, OutputParameter, Result, Ruckig, Synchronization, Trajectory

from tendtree.skills import ur5e
from tendtree.skills.errors import ConfigError, KinematicsError, TendtreeError
from tendtree.skills.kinematics import Kinematics

_DOF = 6
#: Two positions closer than this (max over joints) [rad] count as the same waypoint.
_SAME_POINT = 1e-9
#: Ruckig's collinearity tolerance (absolute, machine epsilon).
_EPS = float(np.finfo(float).eps)
#: Corner speeds below this [rad/s] are not worth a blend: stop at the waypoint instead.
_MIN_CORNER_SPEED = 1e-3
#: Fraction of the acceleration and jerk limits a corner may use by the turn estimate: ruckig
#: also has to synchronise the joints and may need the rest.
_CORNER_MARGIN = 0.5


def _real(value: object) -> float | None:
    """A real number (not a bool) as a float, else None."""
    if isinstance(value, bool) or not isinstance(value, Real):
        return None
    return float(value)


def _vector(name: str, value: Sequence[float] | np.ndarray, positive: bool) -> np.ndarray:
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.shape != (_DOF,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be 6 finite values, got {value!r}")
    if positive and not np.all(arr > 0.0):
        raise ConfigError(f"{name} must be > 0 for every joint, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class ReplayLimits:
    """Kinematic limits of a replay, per joint.

    Attributes:
        max_velocity: joint speed limits (6,) [rad/s]; default the UR5e's π rad/s.
        max_acceleration: (6,) [rad/s²]; default :data:`tendtree.skills.ur5e.QDD_MAX`.
        max_jerk: (6,) [rad/s³]; default :data:`tendtree.skills.ur5e.QDDD_MAX`.
        speed_scale: time scaling in (0, 1]. Velocity, acceleration and jerk are scaled by
            s, s² and s³, so a scaled motion is the full-speed motion played 1/s times slower
            (same path, same shape). Default 0.5: the part hangs on a compliant suction cup, and
            inertial loads on the seal scale with acceleration (a quarter of the maximum here).
        q_min: lower joint position limits (6,) [rad]; default the UR5e's.
        q_max: upper joint position limits (6,) [rad].
    """

    max_velocity: Sequence[float] | np.ndarray = field(default_factory=lambda: ur5e.QD_MAX.copy())
    max_acceleration: Sequence[float] | np.ndarray = field(
        default_factory=lambda: ur5e.QDD_MAX.copy()
    )
    max_jerk: Sequence[float] | np.ndarray = field(default_factory=lambda: ur5e.QDDD_MAX.copy())
    speed_scale: float = 0.5
    q_min: Sequence[float] | np.ndarray = field(default_factory=lambda: ur5e.Q_MIN.copy())
    q_max: Sequence[float] | np.ndarray = field(default_factory=lambda: ur5e.Q_MAX.copy())

    def __post_init__(self) -> None:
        for name in ("max_velocity", "max_acceleration", "max_jerk"):
            object.__setattr__(self, name, _vector(name, getattr(self, name), positive=True))
        for name in ("q_min", "q_max"):
            object.__setattr__(self, name, _vector(name, getattr(self, name), positive=False))
        if not np.all(np.asarray(self.q_min) < np.asarray(self.q_max)):
            raise ConfigError(
                f"q_min must be below q_max for every joint, got {self.q_min}, {self.q_max}"
            )
        s = self.speed_scale
        sf = _real(s)
        if sf is None or not (np.isfinite(sf) and 0.0 < sf <= 1.0):
            raise ConfigError(f"speed_scale must be in (0, 1], got {s!r}")

    @property
    def velocity(self) -> np.ndarray:
        """Scaled velocity limit (6,) [rad/s]."""
        return np.asarray(self.max_velocity) * self.speed_scale

    @property
    def acceleration(self) -> np.ndarray:
        """Scaled acceleration limit (6,) [rad/s²]."""
        return np.asarray(self.max_acceleration) * self.speed_scale**2

    @property
    def jerk(self) -> np.ndarray:
        """Scaled jerk limit (6,) [rad/s³]."""
        return np.asarray(self.max_jerk) * self.speed_scale**3

    def check_position(self, q: np.ndarray, what: str) -> None:
        """Raise a :class:`KinematicsError` naming the joint if q leaves the position limits."""
        lo, hi = np.asarray(self.q_min), np.asarray(self.q_max)
        bad = np.flatnonzero((q < lo) | (q > hi))
        if bad.size:
            j = int(bad[0])
            raise KinematicsError(
                f"{what}: joint {j} ({ur5e.JOINT_NAMES[j]}) at {q[j]:.6f} rad is outside "
                f"[{lo[j]:.6f}, {hi[j]:.6f}] rad"
            )


def _input(limits: ReplayLimits) -> InputParameter:
    inp = InputParameter(_DOF)
    inp.max_velocity = limits.velocity.tolist()
    inp.max_acceleration = limits.acceleration.tolist()
    inp.max_jerk = limits.jerk.tolist()
    return inp


def _line_limits(limits: ReplayLimits, direction: np.ndarray) -> InputParameter:
    """Input whose per-joint limits are the limits along a straight line.

    Along direction u the motion is limited by the joint that saturates first,
    ``v_line = min_j v_j / |u_j|`` (likewise for acceleration and jerk). Giving each joint
    ``v_line |u_j|`` makes all joints equally limited, so ruckig's phase synchronisation always
    succeeds (with unequal per-joint limits it can fail and silently fall back to time
    synchronisation, which bends the line) and the motion is the time-optimal one on the line.
    Joints that do not move keep their own limits.
    """
    inp = InputParameter(_DOF)
    au = np.abs(direction)
    moving = au > 1e-12
    for name, lim in (
        ("max_velocity", limits.velocity),
        ("max_acceleration", limits.acceleration),
        ("max_jerk", limits.jerk),
    ):
        along = float(np.min(lim[moving] / au[moving])) if np.any(moving) else 0.0
        setattr(inp, name, np.where(moving, along * au, lim).tolist())
    return inp


def _rest_to_rest(
    q_from: np.ndarray, q_to: np.ndarray, limits: ReplayLimits
) -> tuple[Trajectory, float]:
    """Time-optimal rest-to-rest motion on the straight joint line (phase synchronised)."""
    d = q_to - q_from
    n = float(np.linalg.norm(d))
    inp = _line_limits(limits, d / n) if n > 0.0 else _input(limits)
    inp.current_position = q_from.tolist()
    inp.target_position = q_to.tolist()
    inp.synchronization = Synchronization.Phase
    traj = Trajectory(_DOF)
    try:
        res = Ruckig(_DOF).calculate(inp, traj)
    except ruckig.RuckigError as exc:
        raise KinematicsError(f"ruckig could not plan {q_from} -> {q_to}: {exc}") from exc
    if res not in (Result.Working, Result.Finished):
        raise KinematicsError(f"ruckig could not plan {q_from} -> {q_to}: {res}")
    return traj, float(traj.duration)


def _collinear(pd: list[float], v: Sequence[float]) -> list[float] | None:
    """The vector closest to v that ruckig's phase-synchronisation test sees as collinear with
    the position difference pd, or None when v is not nearly collinear with pd.

    Ruckig scales by the first joint s with |pd_s| > eps and requires
    |v_d - (v_s / pd_s) pd_d| <= eps for every joint d, in floating point. A vector
    w_d = fl(k pd_d) whose k reproduces itself as fl(w_s / pd_s) passes with zero error.
    """
    s = next((i for i, x in enumerate(pd) if abs(x) > _EPS), None)
    if s is None:
        return None
    vf = [float(x) for x in v]
    pp = sum(x * x for x in pd)
    k = sum(a * b for a, b in zip(vf, pd, strict=True)) / pp
    resid = max(abs(a - k * b) for a, b in zip(vf, pd, strict=True))
    if resid > 1e-9 * (1.0 + max(abs(x) for x in vf)):
        return None
    w = [k * x for x in pd]
    for _ in range(8):
        k_next = w[s] / pd[s]
        if k_next == k:
            break
        k = k_next
        w = [k * x for x in pd]
    return w


def _speed_change_distance(v_hi: float, v_lo: float, a: float, j: float) -> float:
    """Shortest distance [rad] over which a jerk-limited motion changes its speed from v_hi
    to v_lo (or back), with zero acceleration at both ends. The acceleration profile is a
    trapezoid (a triangle for small changes) symmetric in time, so the mean speed is the mean
    of the two speeds."""
    dv = v_hi - v_lo
    if dv <= 0.0:
        return 0.0
    if dv >= a * a / j:
        return (v_hi + v_lo) / 2.0 * (dv / a + a / j)
    return (v_hi + v_lo) * float(np.sqrt(dv / j))


def _reachable_speed(v_other: float, distance: float, a: float, j: float, v_max: float) -> float:
    """Largest speed <= v_max that can change to (or come from) v_other within distance."""
    if _speed_change_distance(v_max, v_other, a, j) <= distance:
        return v_max
    lo, hi = v_other, v_max
    for _ in range(60):  # bisection to ~1e-18 of v_max: the function is monotone in the speed
        mid = 0.5 * (lo + hi)
        if _speed_change_distance(mid, v_other, a, j) <= distance:
            lo = mid
        else:
            hi = mid
    return lo


def corner_speeds(
    points: np.ndarray, limits: ReplayLimits, blend_radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Blend radius and corner speed at every point of a joint-space polyline.

    The radius at a point is ``blend_radius`` shrunk to 40 % of either adjacent segment, so the
    blends of neighbouring points never overlap. The corner speed ``c`` (joint-space norm
    [rad/s]) is the largest value that is safe by each of these estimates:

    * velocity: ``c |u_j| <= v_j`` on both directions;
    * turning: joint j changes its velocity by ``c |Δu_j|`` (``Δu = u_out - u_in``) over the
      blend of length ~2r, i.e. in ``T = 2r / c``; with half the acceleration and jerk limits,
      ``c |Δu_j| / T <= a_j / 2`` and ``c |Δu_j| <= (j_j / 2) T² / 4``;
    * look-ahead: on the straight part between two blends (or a blend and a stop) the speed
      can change from one corner speed to the next within 90 % of its length, under the
      limits along that line (a backward and a forward pass). So ruckig never needs to
      overshoot along a line, and a stop further on is always reached at rest.

    End points, points where the path turns by more than 90° (``u_in · u_out < 0``, a near
    reversal that cannot be blended inside the radius) and speeds below 1 mrad/s get zero: the
    motion stops exactly there.

    Args:
        points: polyline (M, 6) [rad] without repeated points.
        limits: replay limits.
        blend_radius: nominal radius [rad] (joint-space norm).

    Returns:
        Radii (M,) [rad] and corner speeds (M,) [rad/s]; zero where the motion stops.
    """
    pts = np.asarray(points, dtype=float)
    m = len(pts)
    radii = np.zeros(m)
    speeds = np.zeros(m)
    if m < 3 or blend_radius <= 0.0:
        return radii, speeds
    d = np.diff(pts, axis=0)  # (M - 1, 6)
    seg_len = np.linalg.norm(d, axis=1)
    u = d / seg_len[:, None]
    v_lim, a_lim, j_lim = limits.velocity, limits.acceleration, limits.jerk
    uk = np.maximum(np.abs(u), 1e-12)  # (M - 1, 6)
    # Limits along each straight segment: the joint that reaches its limit first decides.
    v_line = np.min(v_lim / uk, axis=1)
    a_line = np.min(a_lim / uk, axis=1)
    j_line = np.min(j_lim / uk, axis=1)
    for k in range(1, m - 1):
        u_in, u_out = u[k - 1], u[k]
        if float(u_in @ u_out) < 0.0:
            continue
        r = min(blend_radius, 0.4 * seg_len[k - 1], 0.4 * seg_len[k])
        # Headroom against round-off: the line limits must not be below the entry speed.
        c = (1.0 - 1e-6) * min(v_line[k - 1], v_line[k])
        du = np.abs(u_out - u_in)
        moving = du > 1e-12
        if np.any(moving):
            a_turn = _CORNER_MARGIN * a_lim[moving]
            j_turn = _CORNER_MARGIN * j_lim[moving]
            c = min(c, float(np.min(np.sqrt(2.0 * r * a_turn / du[moving]))))
            c = min(c, float(np.min((j_turn * r * r / du[moving]) ** (1.0 / 3.0))))
        radii[k] = r
        speeds[k] = c
    straight = seg_len - radii[:-1] - radii[1:]  # (M - 1,), >= 20 % of each segment
    room = 0.9 * straight
    for k in range(m - 2, 0, -1):  # backward: able to slow down for what follows
        speeds[k] = _reachable_speed(speeds[k + 1], room[k], a_line[k], j_line[k], speeds[k])
    for k in range(1, m - 1):  # forward: able to speed up from what precedes
        speeds[k] = _reachable_speed(
            speeds[k - 1], room[k - 1], a_line[k - 1], j_line[k - 1], speeds[k]
        )
    slow = speeds < _MIN_CORNER_SPEED
    radii[slow] = 0.0
    speeds[slow] = 0.0
    return radii, speeds


@dataclass(frozen=True, eq=False)
class _Target:
    """One state-to-state segment's goal."""

    position: np.ndarray
    velocity: np.ndarray
    straight: bool  # phase-synchronised straight line (False: a corner blend)
    waypoint: int  # index in the polyline (start = 0) this target belongs to


class JointReplay:
    """Jerk-limited online replay of joint waypoints, one ruckig update per control period.

    Usage: ``start(q_measured)`` once, then ``step()`` every period and stream ``q_cmd`` to the
    robot until :attr:`done`.

    Args:
        waypoints: joint positions (M, 6) [rad], M >= 1, within the position limits.
        dt: control period [s] (0.002 on a UR e-series).
        limits: velocity/acceleration/jerk/position limits; default :class:`ReplayLimits`.
        blend_radius: corners start this far before an intermediate waypoint [rad] (joint-space
            norm); 0 stops exactly at every waypoint. A corner cuts the checked segments by less
            than ``r sin(φ/2)`` <= 0.71 r (turns above 90° are not blended): with the default
            0.02 rad at most 14 mrad, about 1.4 cm at 1 m from the axes, and only near the
            waypoint. Near obstacles keep it below the clearance, or pass ``kin``.
        kin: when given, every commanded configuration is also checked for collisions (about
            20 µs per step with a few obstacles) and a collision raises a KinematicsError.

    Raises:
        ConfigError: malformed waypoints, period or blend radius.
        KinematicsError: a waypoint outside the joint limits.
    """

    def __init__(
        self,
        waypoints: np.ndarray,
        dt: float,
        limits: ReplayLimits | None = None,
        *,
        blend_radius: float = 0.02,
        kin: Kinematics | None = None,
    ) -> None:
        wps = np.array(waypoints, dtype=float)
        if wps.ndim == 1:
            wps = wps[None, :]
        if wps.ndim != 2 or wps.shape[1] != _DOF or len(wps) < 1:
            raise ConfigError(f"waypoints must have shape (M >= 1, 6), got {wps.shape}")
        if not np.all(np.isfinite(wps)):
            raise ConfigError("waypoints contain NaN or inf")
        dt_f = _real(dt)
        if dt_f is None or not (np.isfinite(dt_f) and dt_f > 0.0):
            raise ConfigError(f"dt must be a positive period [s], got {dt!r}")
        if not (np.isfinite(blend_radius) and blend_radius >= 0.0):
            raise ConfigError(f"blend_radius must be >= 0 [rad], got {blend_radius!r}")
        self.limits = limits if limits is not None else ReplayLimits()
        for k, w in enumerate(wps):
            self.limits.check_position(w, f"waypoint {k}")
        # Repeated waypoints would make zero-length segments (no direction to blend).
        keep = np.ones(len(wps), dtype=bool)
        keep[1:] = np.max(np.abs(np.diff(wps, axis=0)), axis=1) > _SAME_POINT
        self.waypoints = wps[keep]
        self.dt = dt_f
        self.blend_radius = float(blend_radius)
        self.kin = kin
        self._otg = Ruckig(_DOF, self.dt)
        self._inp = _input(self.limits)
        self._full = _input(self.limits)
        self._out = OutputParameter(_DOF)
        self._lo = np.asarray(self.limits.q_min)
        self._hi = np.asarray(self.limits.q_max)
        # (lo, hi) per joint as floats: the period's limit check without two numpy reductions
        self._bounds = tuple(zip(self._lo.tolist(), self._hi.tolist(), strict=True))
        self._points = self.waypoints
        self._durations = np.array(
            [
                _rest_to_rest(self.waypoints[k], self.waypoints[k + 1], self.limits)[1]
                for k in range(len(self.waypoints) - 1)
            ]
        )
        self._targets: list[_Target] = []
        self._i = 0
        self._q: np.ndarray | None = None
        self._done = False
        self._faulted = False
        self._steps = 0
        self._progress = 0.0

    # --- properties ----------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        """True once the final waypoint is reached with zero velocity and acceleration."""
        return self._done

    @property
    def progress(self) -> float:
        """Fraction of the polyline covered, in [0, 1] (segments counted equally)."""
        return self._progress

    @property
    def time(self) -> float:
        """Replay time elapsed: number of steps times dt [s]."""
        return self._steps * self.dt

    @property
    def duration_estimate(self) -> float:
        """Duration if the robot stopped at every waypoint [s]: an upper estimate, blending
        shortens it. Includes the approach from the start position once :meth:`start` has been
        called."""
        return float(np.sum(self._durations))

    @property
    def polyline(self) -> np.ndarray:
        """The joint-space polyline being replayed (K, 6) [rad]: the start position, then the
        waypoints (the first omitted when the start is on it)."""
        return self._points.copy()

    # --- motion --------------------------------------------------------------------------------
    def start(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Begin (or restart) the replay from the measured state.

        Args:
            q: current joint positions (6,) [rad].
            qd: current joint velocities (6,) [rad/s]; default zero. A velocity not along the
                first segment bends that segment (time synchronisation).

        Raises:
            ConfigError: malformed state, or a velocity beyond the limit.
            KinematicsError: q outside the joint limits.
        """
        q0 = np.array(q, dtype=float).reshape(-1)
        v0 = np.zeros(_DOF) if qd is None else np.array(qd, dtype=float).reshape(-1)
        if q0.shape != (_DOF,) or v0.shape != (_DOF,):
            raise ConfigError(f"q and qd must have 6 values, got {q0.shape} and {v0.shape}")
        if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(v0))):
            raise ConfigError("q or qd contains NaN or inf")
        if np.any(np.abs(v0) > self.limits.velocity * (1.0 + 1e-9)):
            raise ConfigError(
                f"qd {v0.tolist()} exceeds the scaled velocity limit {self.limits.velocity}"
            )
        self.limits.check_position(q0, "start position")
        wps = self.waypoints
        skip_first = np.max(np.abs(q0 - wps[0])) <= _SAME_POINT
        rest = wps[1:] if skip_first else wps
        self._points = np.vstack([q0[None, :], rest])
        self._durations = np.array(
            [
                _rest_to_rest(self._points[k], self._points[k + 1], self.limits)[1]
                for k in range(len(self._points) - 1)
            ]
        )
        # per segment k-1 → k: its start, direction and squared length (for the progress)
        self._segments = [(None, None, 0.0)] + [
            (a, b - a, float((b - a) @ (b - a)))
            for a, b in zip(self._points[:-1], self._points[1:], strict=True)
        ]
        self._targets = self._plan_targets()
        self._otg.reset()
        inp = self._inp
        inp.current_position = q0.tolist()
        inp.current_velocity = v0.tolist()
        inp.current_acceleration = [0.0] * _DOF
        self._q = q0
        self._done = False
        self._faulted = False
        self._steps = 0
        self._progress = 0.0
        if not self._targets:  # already on the only waypoint
            self._targets = [_Target(q0.copy(), np.zeros(_DOF), True, 0)]
        self._set_target(0)

    def _plan_targets(self) -> list[_Target]:
        pts = self._points
        radii, speeds = corner_speeds(pts, self.limits, self.blend_radius)
        targets: list[_Target] = []
        for k in range(1, len(pts)):
            if speeds[k] > 0.0:
                u_in = pts[k] - pts[k - 1]
                u_in /= np.linalg.norm(u_in)
                u_out = pts[k + 1] - pts[k]
                u_out /= np.linalg.norm(u_out)
                r, c = radii[k], speeds[k]
                targets.append(_Target(pts[k] - r * u_in, c * u_in, True, k))
                targets.append(_Target(pts[k] + r * u_out, c * u_out, False, k))
            else:
                targets.append(_Target(pts[k].copy(), np.zeros(_DOF), True, k))
        return targets

    def _set_target(self, i: int) -> None:
        self._i = i
        tgt = self._targets[i]
        inp = self._inp
        inp.target_position = tgt.position.tolist()
        inp.target_acceleration = [0.0] * _DOF
        inp.synchronization = Synchronization.Phase
        inp.minimum_duration = None
        cur_p = inp.current_position
        pd = [a - b for a, b in zip(inp.target_position, cur_p, strict=True)]
        target_v = tgt.velocity.tolist()
        collinear = False
        if tgt.straight:
            # Make the boundary state exactly collinear in floating point (see the module
            # docstring); leave it alone when it is genuinely not (a start with a sideways
            # velocity), ruckig then falls back to time synchronisation.
            if max(abs(x) for x in inp.current_acceleration) <= 1e-9:
                inp.current_acceleration = [0.0] * _DOF
            collinear = max(abs(x) for x in inp.current_acceleration) == 0.0
            cur_v = inp.current_velocity
            if max(abs(x) for x in cur_v) <= 1e-12:
                inp.current_velocity = [0.0] * _DOF
            else:
                w = _collinear(pd, cur_v)
                collinear = collinear and w is not None
                if w is not None:
                    inp.current_velocity = w
            if any(target_v):
                w = _collinear(pd, target_v)
                if w is not None:
                    target_v = w
        n = float(np.linalg.norm(pd))
        lim_inp = _line_limits(self.limits, np.asarray(pd) / n) if collinear and n else self._full
        inp.max_velocity = lim_inp.max_velocity
        inp.max_acceleration = lim_inp.max_acceleration
        inp.max_jerk = lim_inp.max_jerk
        if not tgt.straight:
            # A corner lasts as long as every joint needs at the mean of its boundary speeds
            # (the same for all joints by construction). A time-optimal corner would be
            # shorter and bulge out; other durations can fall into ruckig's blocked intervals
            # of the fast joints and turn into long detours.
            v_mean = (np.asarray(inp.current_velocity) + tgt.velocity) / 2.0
            inp.minimum_duration = float(np.asarray(pd) @ v_mean / (v_mean @ v_mean))
        inp.target_velocity = target_v

    def _update(self) -> Result:
        try:
            res = self._otg.update(self._inp, self._out)
        except ruckig.RuckigError as exc:
            self._faulted = True
            raise KinematicsError(f"ruckig failed toward target {self._i}: {exc}") from exc
        if res not in (Result.Working, Result.Finished):
            self._faulted = True
            raise KinematicsError(f"ruckig failed toward target {self._i}: {res}")
        return res

    def step(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance one control period.

        Returns:
            Commanded joint positions (6,) [rad], velocities (6,) [rad/s] and accelerations
            (6,) [rad/s²] at the end of this period. After :attr:`done` the final waypoint is
            held with zero velocity.

        Raises:
            TendtreeError: :meth:`start` was not called.
            KinematicsError: the planned or commanded motion leaves the joint limits (or
                collides, with ``kin``); the replay is stopped and refuses further steps.
        """
        if self._q is None:
            raise TendtreeError("JointReplay.step() called before start()")
        if self._faulted:
            raise KinematicsError("the replay was stopped by a limit violation; call start() again")
        if self._done:
            return self._targets[-1].position.copy(), np.zeros(_DOF), np.zeros(_DOF)
        res = self._update()
        out = self._out
        if out.new_calculation:
            self._check_plan(out.trajectory)
        q_list = out.new_position
        q_new = np.array(q_list)
        t_cmd = (self._steps + 1) * self.dt
        if any(x < lo or x > hi for x, (lo, hi) in zip(q_list, self._bounds, strict=True)):
            self._faulted = True
            self.limits.check_position(q_new, f"replay command at t = {t_cmd:.3f} s")
        if self.kin is not None and self.kin.in_collision(q_new):
            self._faulted = True
            dist, pair = self.kin.min_distance(q_new)
            raise KinematicsError(
                f"replay command at t = {t_cmd:.3f} s comes within {dist * 1e3:.1f} mm of an "
                f"obstacle ({pair}); motion stopped"
            )
        out.pass_to_input(self._inp)
        self._steps += 1
        self._q = q_new
        if res == Result.Finished:
            if self._i == len(self._targets) - 1:
                self._done = True
            else:
                self._set_target(self._i + 1)
        self._update_progress()
        return q_new, np.array(out.new_velocity), np.array(out.new_acceleration)

    def _check_plan(self, traj: Trajectory) -> None:
        """Refuse a plan whose position extrema leave the limits, before it is streamed."""
        ext = traj.position_extrema
        lo = np.array([e.min for e in ext])
        hi = np.array([e.max for e in ext])
        bad = np.flatnonzero((lo < self._lo) | (hi > self._hi))
        if bad.size:
            self._faulted = True
            j = int(bad[0])
            k = self._targets[self._i].waypoint
            raise KinematicsError(
                f"the motion planned toward waypoint {k} would move joint {j} "
                f"({ur5e.JOINT_NAMES[j]}) over [{lo[j]:.6f}, {hi[j]:.6f}] rad, outside the "
                f"limits [{self._lo[j]:.6f}, {self._hi[j]:.6f}] rad; motion stopped"
            )

    def _update_progress(self) -> None:
        if self._done:
            self._progress = 1.0
            return
        assert self._q is not None
        k = self._targets[self._i].waypoint
        a, d, dd = self._segments[k]
        # min/max on the float: np.clip's value without its dispatch
        frac = min(max(float((self._q - a).dot(d)) / dd, 0.0), 1.0) if dd > 0.0 else 1.0
        n = max(len(self._points) - 1, 1)
        self._progress = max(self._progress, min(1.0, (k - 1 + frac) / n))


@dataclass(frozen=True, eq=False)
class ReplaySamples:
    """A replay sampled at the control period.

    Attributes:
        t: time stamps (K,) [s], t[0] = 0 is the start state.
        q: joint positions (K, 6) [rad].
        qd: joint velocities (K, 6) [rad/s].
        qdd: joint accelerations (K, 6) [rad/s²].
        closest: per waypoint, the smallest distance the replay came to it (M,) [rad],
            joint-space norm.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    closest: np.ndarray

    @property
    def duration(self) -> float:
        """Time until the final waypoint was reached [s]."""
        return float(self.t[-1])


def replay_offline(
    waypoints: np.ndarray,
    dt: float,
    limits: ReplayLimits | None = None,
    *,
    q_start: np.ndarray | None = None,
    qd_start: np.ndarray | None = None,
    blend_radius: float = 0.02,
    kin: Kinematics | None = None,
    max_duration: float | None = None,
) -> ReplaySamples:
    """Run a :class:`JointReplay` to completion and return every commanded sample.

    For tests and benchmarks; a controller calls :meth:`JointReplay.step` once per period.

    Args:
        waypoints: joint positions (M, 6) [rad].
        dt: control period [s].
        limits: replay limits.
        q_start: start position (6,) [rad]; default the first waypoint.
        qd_start: start velocity (6,) [rad/s]; default zero.
        blend_radius: see :class:`JointReplay` [rad].
        kin: check every sample for collisions (see :class:`JointReplay`); run this before
            executing a blended replay near obstacles.
        max_duration: give up after this replay time [s]; default 10 x the duration estimate
            + 1 s.

    Raises:
        KinematicsError: limit violation, collision (with ``kin``), or the replay did not
            finish in ``max_duration``.
    """
    rep = JointReplay(waypoints, dt, limits, blend_radius=blend_radius, kin=kin)
    q0 = rep.waypoints[0] if q_start is None else np.asarray(q_start, dtype=float)
    rep.start(q0, qd_start)
    if max_duration is None:
        max_duration = 10.0 * rep.duration_estimate + 1.0
    n_max = int(np.ceil(max_duration / dt))
    q = [np.array(q0, dtype=float)]
    qd = [np.zeros(_DOF) if qd_start is None else np.asarray(qd_start, dtype=float)]
    qdd = [np.zeros(_DOF)]
    for _ in range(n_max):
        a, b, c = rep.step()
        q.append(a)
        qd.append(b)
        qdd.append(c)
        if rep.done:
            break
    else:
        raise KinematicsError(f"replay did not finish within {max_duration:.3f} s")
    Q = np.array(q)
    closest = np.array([np.min(np.linalg.norm(Q - w, axis=1)) for w in rep.waypoints])
    return ReplaySamples(
        t=np.arange(len(Q)) * dt, q=Q, qd=np.array(qd), qdd=np.array(qdd), closest=closest
    )


@dataclass(frozen=True, eq=False)
class PointToPoint:
    """A time-optimal jerk-limited rest-to-rest joint motion on a straight line.

    Attributes:
        q_start: start (6,) [rad].
        q_goal: goal (6,) [rad].
        duration: motion time [s].
        trajectory: the ruckig trajectory (for ``at_time`` and extrema).
    """

    q_start: np.ndarray
    q_goal: np.ndarray
    duration: float
    trajectory: Trajectory

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [rad], velocity [rad/s] and acceleration [rad/s²] at time t [s] (held
        before 0 and after the end)."""
        t = min(max(float(t), 0.0), self.duration)
        p, v, a = self.trajectory.at_time(t)
        return np.array(p), np.array(v), np.array(a)

    def sample(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Samples every dt [s] up to and including the end: t (K,), q, qd, qdd (K, 6)."""
        if not dt > 0.0:
            raise ConfigError(f"dt must be > 0 [s], got {dt!r}")
        n = int(np.ceil(self.duration / dt))
        ts = np.minimum(np.arange(n + 1) * dt, self.duration)
        rows = [self.at(t) for t in ts]
        q = np.array([r[0] for r in rows])
        qd = np.array([r[1] for r in rows])
        qdd = np.array([r[2] for r in rows])
        return ts, q, qd, qdd


def plan_to(
    q_start: np.ndarray, q_goal: np.ndarray, limits: ReplayLimits | None = None
) -> PointToPoint:
    """Plan a single straight-line (phase-synchronised) jerk-limited motion, rest to rest.

    Args:
        q_start: start joint positions (6,) [rad].
        q_goal: goal joint positions (6,) [rad].
        limits: replay limits; default :class:`ReplayLimits`.

    Raises:
        ConfigError: malformed positions.
        KinematicsError: start, goal or the planned motion outside the joint limits.
    """
    lim = limits if limits is not None else ReplayLimits()
    qs = np.array(q_start, dtype=float).reshape(-1)
    qg = np.array(q_goal, dtype=float).reshape(-1)
    if qs.shape != (_DOF,) or qg.shape != (_DOF,):
        raise ConfigError(f"q_start and q_goal must have 6 values, got {qs.shape}, {qg.shape}")
    if not (np.all(np.isfinite(qs)) and np.all(np.isfinite(qg))):
        raise ConfigError("q_start or q_goal contains NaN or inf")
    lim.check_position(qs, "plan_to start")
    lim.check_position(qg, "plan_to goal")
    traj, duration = _rest_to_rest(qs, qg, lim)
    ext = traj.position_extrema
    lim.check_position(np.array([e.min for e in ext]), "plan_to motion (minimum)")
    lim.check_position(np.array([e.max for e in ext]), "plan_to motion (maximum)")
    return PointToPoint(q_start=qs, q_goal=qg, duration=duration, trajectory=traj)
