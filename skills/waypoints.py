"""Reduce a slow, shaky demonstration to a few joint-space waypoints for replay.

A demonstration recorded at 500 Hz holds thousands of samples and the demonstrator's tremor.
:func:`simplify` keeps only the samples needed so that the straight joint-space segments between
consecutive waypoints

* stay within a position and an orientation tolerance of the demonstrated TCP path, and
* are admissible: within the joint limits and collision-free (``Kinematics.admissible``),

using Ramer–Douglas–Peucker (RDP) on the TCP path over a decimated set of candidate samples.

Deviation measure. For a demonstration sample ``q_i`` between waypoints ``q_a`` and ``q_b`` the
matching point of the segment is its orthogonal projection in joint space,
``q(s_i) = q_a + s_i (q_b - q_a)``, ``s_i`` clipped to [0, 1]. The deviation is the TCP pose
error between ``fk(q_i)`` and ``fk(q(s_i))``. It bounds the distance from the sample to the
executed TCP path from above (the nearest path point can only be closer), and because ``s_i``
runs continuously from 0 to 1 along the demonstration, every point of the segment is also matched
by some sample: the bound holds in both directions (a discrete Fréchet-like distance) at the
resolution of the recording. It is evaluated against every recorded sample, not only the
candidates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendtree.skills.errors import ConfigError, KinematicsError
from tendtree.skills.kinematics import Kinematics


@dataclass(frozen=True, eq=False)
class SimplifiedPath:
    """Waypoints chosen from a demonstration.

    Attributes:
        waypoints: joint positions of the kept samples (M, 6) [rad]; the first and last
            demonstration samples are always kept.
        indices: their indices in the demonstration (M,), strictly increasing.
        max_deviation_m: largest TCP position deviation of any demonstration sample from the
            segments [m].
        max_deviation_rad: largest TCP orientation deviation [rad].
        collision_splits: how many segments were split because they were not admissible
            (joint limits or collision), although within tolerance.
    """

    waypoints: np.ndarray
    indices: np.ndarray
    max_deviation_m: float
    max_deviation_rad: float
    collision_splits: int


def _rotation_angles(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Angles [rad] between stacks of rotations (n, 3, 3) and (n, 3, 3)."""
    # trace(R_a^T R_b) is the elementwise product sum; clip guards arccos against round-off.
    tr = np.einsum("nij,nij->n", R_a, R_b)
    return np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))


class _Simplifier:
    """One simplification run: caches the demonstration's TCP poses."""

    def __init__(
        self,
        q: np.ndarray,
        kin: Kinematics,
        tol_m: float,
        tol_rad: float,
        stride: int,
        check_step_rad: float,
    ) -> None:
        self.q = q
        self.kin = kin
        self.tol_m = tol_m
        self.tol_rad = tol_rad
        self.check_step_rad = check_step_rad
        n = len(q)
        self.is_candidate = np.zeros(n, dtype=bool)
        self.is_candidate[::stride] = True
        self.is_candidate[-1] = True
        poses = np.array([kin.fk(qi) for qi in q])  # (n, 4, 4)
        self.p = poses[:, :3, 3]
        self.R = poses[:, :3, :3]

    def deviations(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        """Position [m] and orientation [rad] deviation of samples a+1..b-1 from segment a-b."""
        inner = self.q[a + 1 : b]
        if len(inner) == 0:
            return np.zeros(0), np.zeros(0)
        qa, d = self.q[a], self.q[b] - self.q[a]
        dd = float(d @ d)
        s = np.clip((inner - qa) @ d / dd, 0.0, 1.0) if dd > 0.0 else np.zeros(len(inner))
        proj = np.array([self.kin.fk(qa + si * d) for si in s])  # (n, 4, 4)
        dp = np.linalg.norm(proj[:, :3, 3] - self.p[a + 1 : b], axis=1)
        dr = _rotation_angles(proj[:, :3, :3], self.R[a + 1 : b])
        return dp, dr

    def admissible(self, a: int, b: int) -> bool:
        """Whether the straight joint segment a-b is admissible, sampled densely."""
        qa, qb = self.q[a], self.q[b]
        if not self.kin.obstacles:
            # The joint-limit box is convex: the end points decide for the whole segment.
            return self.kin.within_limits(qa) and self.kin.within_limits(qb)
        n = max(1, int(np.ceil(np.sum(np.abs(qb - qa)) / self.check_step_rad)))
        return all(self.kin.admissible(qa + (qb - qa) * (k / n)) for k in range(n + 1))

    def split_index(self, a: int, b: int, score: np.ndarray) -> int:
        """Sample to insert between a and b: the candidate of largest deviation score."""
        idx = np.arange(a + 1, b)
        cand = self.is_candidate[a + 1 : b]
        if np.any(cand):
            return int(idx[cand][np.argmax(score[cand])])
        # Adjacent candidates that still violate: fall back to the raw samples between them.
        return int(idx[np.argmax(score)])


def simplify(
    q_traj: np.ndarray,
    kin: Kinematics,
    tol_m: float = 0.005,
    tol_rad: float = float(np.radians(2.0)),
    *,
    stride: int = 10,
    reach_m: float = 1.0,
    check_step_rad: float | None = None,
) -> SimplifiedPath:
    """Choose few waypoints from a demonstration (decimation + RDP on the TCP path).

    Segments are split at the sample of largest deviation until every segment is within
    tolerance and admissible. A segment within tolerance but not admissible (it cuts through an
    obstacle the demonstration went around, or leaves the joint limits) is split the same way.

    Defaults: 5 mm and 2° suffice for transport moves because obstacles are checked explicitly;
    a tighter tolerance only adds waypoints. ``stride`` 10 turns a 500 Hz recording into 50 Hz
    candidates, so a waypoint is not placed at every tremor peak.

    Args:
        q_traj: demonstrated joint positions (N, 6) [rad], N >= 2, in time order.
        kin: kinematics with the cell's obstacles and the tool.
        tol_m: TCP position tolerance [m].
        tol_rad: TCP orientation tolerance [rad].
        stride: every ``stride``-th sample (and the last) may become a waypoint; deviation is
            always measured against every sample.
        reach_m: upper bound on the distance of any arm or tool point from any joint axis [m].
            With it the collision check step guarantees that no point of the arm moves more
            than ``kin.safety_margin`` between two checked configurations, so a segment whose
            samples keep that margin cannot touch an obstacle in between.
        check_step_rad: override of the collision check step (sum of |Δq| between checks)
            [rad]; default ``kin.safety_margin / reach_m``.

    Returns:
        The waypoints, their demonstration indices and the achieved maximum deviation.

    Raises:
        ConfigError: malformed trajectory or non-positive tolerance/stride/step.
        KinematicsError: the demonstration itself is not admissible (two consecutive samples
            span a segment that collides or leaves the joint limits).
    """
    q = np.asarray(q_traj, dtype=float)
    if q.ndim != 2 or q.shape[1] != 6 or q.shape[0] < 2:
        raise ConfigError(f"q_traj must have shape (N >= 2, 6), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ConfigError("q_traj contains NaN or inf")
    for name, value in (("tol_m", tol_m), ("tol_rad", tol_rad), ("reach_m", reach_m)):
        if not value > 0.0:
            raise ConfigError(f"{name} must be > 0, got {value}")
    if stride < 1:
        raise ConfigError(f"stride must be >= 1, got {stride}")
    if check_step_rad is None:
        # A zero safety margin gives no guarantee between samples; 2 mrad keeps sampling dense.
        check_step_rad = kin.safety_margin / reach_m if kin.safety_margin > 0.0 else 2e-3
    if not check_step_rad > 0.0:
        raise ConfigError(f"check_step_rad must be > 0, got {check_step_rad}")

    sim = _Simplifier(q, kin, float(tol_m), float(tol_rad), int(stride), float(check_step_rad))
    kept: list[int] = [0]
    max_dp = 0.0
    max_dr = 0.0
    collision_splits = 0
    # Explicit stack instead of recursion: deep splits cannot hit Python's recursion limit.
    stack: list[tuple[int, int]] = [(0, len(q) - 1)]
    while stack:
        a, b = stack.pop()
        dp, dr = sim.deviations(a, b)
        score = np.maximum(dp / sim.tol_m, dr / sim.tol_rad)
        within = score.size == 0 or float(score.max()) <= 1.0
        if within and sim.admissible(a, b):
            kept.append(b)
            if dp.size:
                max_dp = max(max_dp, float(dp.max()))
                max_dr = max(max_dr, float(dr.max()))
            continue
        if b == a + 1:
            raise KinematicsError(
                f"the demonstration is not admissible between samples {a} and {b} "
                f"(q = {np.round(q[a], 4)} -> {np.round(q[b], 4)} rad): it leaves the joint "
                "limits or comes closer than the safety margin to an obstacle"
            )
        if within:
            collision_splits += 1
        k = sim.split_index(a, b, score)
        # Push the right half first so the left half is finished first: kept stays ordered.
        stack.append((k, b))
        stack.append((a, k))
    indices = np.array(kept, dtype=int)
    return SimplifiedPath(
        waypoints=q[indices].copy(),
        indices=indices,
        max_deviation_m=max_dp,
        max_deviation_rad=max_dr,
        collision_splits=collision_splits,
    )
