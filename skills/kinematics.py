"""Kinematics of the UR5e and its tool with pinocchio: FK, Jacobians, damped-least-squares IK,
joint limits and the collision-free set Q_c (arm and tool against the cell's obstacles).

Built from :func:`tendtree.skills.ur5e.arm_mjcf`, the same source the MuJoCo cell uses.

Q_c is asked at the control rate (every replay command is checked) while the arm is almost
always centimetres from any obstacle, and asking coal about every robot~obstacle pair costs tens
of microseconds. :meth:`Kinematics.in_collision` therefore remembers the last configuration q0
it asked coal about and coal's distance there, and answers without coal while no robot point
can have moved far enough since to come within the margin: along the straight joint-space line
from q0 to q a point carried by the arm moves at most ``Σ_j ρ_j |q_j − q0_j|``, where ρ_j bounds
the distance from joint j's axis to any robot shape it carries (link offsets plus shape
extents, the same for every q). The decisions are the ones coal alone gives; the tests compare
them on random and near-obstacle configurations.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from tendtree.skills import ur5e
from tendtree.skills.errors import KinematicsError
from tendtree.skills.transforms import make_T


def _checked_solve1(a: np.ndarray, b: np.ndarray, signature: str = "dd->d") -> np.ndarray:
    return np.linalg.solve(a, b)


#: The LAPACK gesv gufunc behind ``np.linalg.solve`` for one right-hand side.
_solve1: Callable[..., np.ndarray]
try:  # numpy's private module: fall back to the public solve if a numpy release moves it
    from numpy.linalg import _umath_linalg

    _solve1 = _umath_linalg.solve1
except (ImportError, AttributeError):  # depends on the numpy release
    _solve1 = _checked_solve1

#: Room [m] kept beyond the safety margin before a coal distance proves later configurations
#: clear: more than coal's GJK tolerance (warm-started, its distances of the same pair differ by
#: up to ~1e-6 m from call to call).
_COAL_SLACK = 1e-5


@dataclass(frozen=True)
class BoxObstacle:
    """A box the arm must not touch, fixed in the base frame.

    Attributes:
        name: label used in messages.
        base_T_box: pose of the box centre (4, 4).
        half_extents: half side lengths (3,) [m].
    """

    name: str
    base_T_box: np.ndarray
    half_extents: tuple[float, float, float]


@dataclass(frozen=True)
class Capsule:
    """A capsule fixed to the flange: segment end points in the flange frame [m] and radius [m]."""

    name: str
    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float


def _capsule_placement(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """Frame (4, 4) whose z axis runs from a to b, centred between them, and the half length."""
    axis = b - a
    length = float(np.linalg.norm(axis))
    z = axis / length if length > 1e-12 else np.array([0.0, 0.0, 1.0])
    x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_T(np.column_stack([x, y, z]), (a + b) / 2.0), length / 2.0


class Kinematics:
    """Pinocchio model of the UR5e with a rigid tool.

    Args:
        flange_T_tcp: TCP in the flange frame (4, 4), the nominal (undeformed) tool.
        tool_capsules: tool collision shapes fixed to the flange (cup, sensor, camera).
        obstacles: boxes in the base frame that define Q_c.
        safety_margin: configurations closer than this to an obstacle count as colliding [m].
    """

    def __init__(
        self,
        flange_T_tcp: np.ndarray | None = None,
        tool_capsules: Sequence[Capsule] = (),
        obstacles: Sequence[BoxObstacle] = (),
        safety_margin: float = 0.005,
    ) -> None:
        self.flange_T_tcp = (
            np.eye(4) if flange_T_tcp is None else np.array(flange_T_tcp, dtype=float)
        )
        self.q_min = ur5e.Q_MIN.copy()
        self.q_max = ur5e.Q_MAX.copy()
        self.qd_max = ur5e.QD_MAX.copy()
        self.safety_margin = float(safety_margin)
        fd, path = tempfile.mkstemp(suffix=".xml", prefix="tendtree_ur5e_")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(ur5e.arm_mjcf())
            self.model = pin.buildModelFromMJCF(path)
            self._geom = pin.buildGeomFromMJCF(self.model, path, pin.GeometryType.COLLISION)
        finally:
            os.unlink(path)
        self.data = self.model.createData()
        flange = self.model.getFrameId("flange", pin.FrameType.BODY)
        fl = self.model.frames[flange]
        self._joint6 = fl.parentJoint
        self._flange_placement = fl.placement
        tcp_frame = pin.Frame(
            "tcp",
            fl.parentJoint,
            flange,
            fl.placement * pin.SE3(self.flange_T_tcp[:3, :3], self.flange_T_tcp[:3, 3]),
            pin.FrameType.OP_FRAME,
        )
        self.tcp_id = self.model.addFrame(tcp_frame)
        self.flange_id = flange
        self.data = self.model.createData()
        self._robot_geoms: list[int] = list(range(len(self._geom.geometryObjects)))
        for cap in tool_capsules:
            M, half = _capsule_placement(np.asarray(cap.a, float), np.asarray(cap.b, float))
            placement = fl.placement * pin.SE3(M[:3, :3], M[:3, 3])
            obj = pin.GeometryObject(
                cap.name, self._joint6, placement, coal.Capsule(cap.radius, 2 * half)
            )
            self._robot_geoms.append(self._geom.addGeometryObject(obj))
        self._obstacle_geoms: list[int] = []
        self.obstacles: tuple[BoxObstacle, ...] = tuple(obstacles)
        for ob in self.obstacles:
            T = np.asarray(ob.base_T_box, float)
            shape = coal.Box(*(2.0 * np.asarray(ob.half_extents, float)))
            obj = pin.GeometryObject(ob.name, 0, pin.SE3(T[:3, :3], T[:3, 3]), shape)
            self._obstacle_geoms.append(self._geom.addGeometryObject(obj))
        for r in self._robot_geoms:
            for o in self._obstacle_geoms:
                self._geom.addCollisionPair(pin.CollisionPair(r, o))
        self._gdata = pin.GeometryData(self._geom)
        self._pair_names = [
            (self._geom.geometryObjects[p.first].name, self._geom.geometryObjects[p.second].name)
            for p in self._geom.collisionPairs
        ]
        self._lever = self._lever_arms()
        self._lever_list = self._lever.tolist()
        self._damping_eyes: dict[float, np.ndarray] = {}
        # the last configuration in_collision asked coal about, and coal's distance there [m]
        self._checked_q: list[float] | None = None
        self._checked_d = 0.0

    def _lever_arms(self) -> np.ndarray:
        """ρ (nq,) [m/rad]: ρ_j bounds the distance from joint j's axis to any point of a robot
        shape that joint j moves, whatever q (triangle inequality along the chain)."""
        m = self.model
        offset = [float(np.linalg.norm(m.jointPlacements[j].translation)) for j in range(m.njoints)]
        reach = np.zeros(m.njoints)  # farthest shape point from each joint's origin [m]
        for g in self._robot_geoms:
            obj = self._geom.geometryObjects[g]
            shape = obj.geometry
            r, half = float(shape.radius), float(shape.halfLength)
            extent = half + r if isinstance(shape, coal.Capsule) else float(np.hypot(half, r))
            centre = float(np.linalg.norm(obj.placement.translation))
            reach[obj.parentJoint] = max(reach[obj.parentJoint], centre + extent)
        lever = np.zeros(m.nq)
        for j in range(1, m.njoints):
            for k in range(1, m.njoints):
                chain, i = 0.0, k
                while i > j:  # offsets of the joints between j and k
                    chain += offset[i]
                    i = m.parents[i]
                if i == j:  # k is j or carried by j
                    q_idx = m.joints[j].idx_q
                    lever[q_idx] = max(lever[q_idx], chain + reach[k])
        return lever

    def _frame_id(self, frame: str) -> int:
        if frame == "tcp":
            return self.tcp_id
        if frame == "flange":
            return self.flange_id
        return self.model.getFrameId(frame, pin.FrameType.BODY)

    # --- forward kinematics -------------------------------------------------------------------
    def fk(self, q: np.ndarray, frame: str = "tcp") -> np.ndarray:
        """Pose of ``frame`` ('tcp' or 'flange') in the base frame (4, 4)."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))
        return self.data.oMf[self._frame_id(frame)].homogeneous

    def jacobian(self, q: np.ndarray, frame: str = "tcp") -> np.ndarray:
        """Frame Jacobian (6, 6): joint velocities to the frame's twist [v; w], both expressed in
        the base frame, v the velocity of the frame origin."""
        fid = self._frame_id(frame)
        J = pin.computeFrameJacobian(
            self.model, self.data, np.asarray(q, float), fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return np.array(J)

    def pose_and_jacobian(self, q: np.ndarray, frame: str = "tcp") -> tuple[np.ndarray, np.ndarray]:
        """:meth:`fk` and :meth:`jacobian` of ``q`` from one forward pass: pinocchio's frame
        Jacobian places the frame as ``framesForwardKinematics`` does (the same numbers), so
        a controller that needs both per period runs the kinematics once."""
        fid = self._frame_id(frame)
        J = pin.computeFrameJacobian(
            self.model, self.data, np.asarray(q, float), fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return self.data.oMf[fid].homogeneous, J  # both fresh arrays

    # --- differential and inverse kinematics ---------------------------------------------------
    def dls(
        self,
        q: np.ndarray,
        twist: np.ndarray,
        damping: float = 1e-3,
        jacobian: np.ndarray | None = None,
    ) -> np.ndarray:
        """Joint velocities (6,) realising a TCP twist [v; w] (base frame), damped least squares.
        ``jacobian``: the TCP Jacobian at ``q`` when the caller has it (else computed)."""
        J = self.jacobian(q) if jacobian is None else jacobian
        # ndarray.dot: the BLAS call of `@` on these 6×6 / 6 operands (the same bits) at half
        # its dispatch cost (streaming asks every period)
        JJt = J.dot(J.T) + self._damping_eye(damping)
        b = np.asarray(twist, float)
        if damping > 0.0:
            # J Jᵀ + λ²I is positive definite: numpy's LAPACK solve without the wrapper's
            # checks and error-state context, which cost three times the solve (same call,
            # same bits)
            return J.T.dot(_solve1(JJt, b, signature="dd->d"))
        return J.T.dot(np.linalg.solve(JJt, b))

    def _damping_eye(self, damping: float) -> np.ndarray:
        """damping² · I (6, 6), made once per damping value (streaming asks every period)."""
        eye = self._damping_eyes.get(damping)
        if eye is None:
            eye = self._damping_eyes[damping] = (damping**2) * np.eye(6)
        return eye

    def ik(
        self,
        base_T_tcp: np.ndarray,
        q_seed: np.ndarray,
        *,
        tol_pos: float = 1e-6,
        tol_rot: float = 1e-5,
        max_iter: int = 300,
        damping: float = 1e-4,
        max_step: float = 0.05,
    ) -> np.ndarray:
        """Damped-least-squares IK seeded at ``q_seed`` (stays on the seed's branch).

        Each iteration moves at most ``max_step`` [m] (and 6·max_step [rad]) toward the target,
        so a far target is reached along a continuous path instead of a jump to another branch.

        Raises:
            KinematicsError: no convergence, or the solution leaves the joint limits.
        """
        q = np.array(q_seed, dtype=float)
        target = np.asarray(base_T_tcp, float)
        for _ in range(max_iter):
            T, J = self.pose_and_jacobian(q)  # J for the step, from the same pass
            err = self._pose_error_world(T, target)
            if np.linalg.norm(err[:3]) < tol_pos and np.linalg.norm(err[3:]) < tol_rot:
                if not self.within_limits(q):
                    raise KinematicsError(f"IK solution {np.round(q, 3)} violates the joint limits")
                return q
            scale = max(
                1.0, np.linalg.norm(err[:3]) / max_step, np.linalg.norm(err[3:]) / (6 * max_step)
            )
            q = q + self.dls(q, err / scale, damping, J)
        raise KinematicsError(
            f"IK did not converge in {max_iter} iterations "
            f"(residual {np.linalg.norm(err[:3]) * 1e3:.3f} mm, "
            f"{np.degrees(np.linalg.norm(err[3:])):.3f} deg)"
        )

    def track(
        self, base_T_tcp: np.ndarray, q_seed: np.ndarray, iterations: int = 1, damping: float = 1e-3
    ) -> np.ndarray:
        """A few damped-least-squares steps from ``q_seed`` toward a nearby target (for streaming
        servo targets at the control rate; never raises, the caller checks the limits)."""
        q = np.array(q_seed, dtype=float)
        for _ in range(iterations):
            T, J = self.pose_and_jacobian(q)
            q = q + self.dls(q, self._pose_error_world(T, base_T_tcp), damping, J)
        return q

    @staticmethod
    def _pose_error_world(T: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Twist [v; w] (base frame) that moves T to target in unit time (first order)."""
        err = np.empty(6)  # filled in place: no concatenation of two fresh 3-vectors
        np.subtract(target[:3, 3], T[:3, 3], out=err[:3])
        # rotation T -> target, base frame (.dot: @'s BLAS call, the same bits, half the cost)
        err[3:] = pin.log3(target[:3, :3].dot(T[:3, :3].T))
        return err

    # --- constraints ---------------------------------------------------------------------------
    def within_limits(self, q: np.ndarray, margin: float = 0.0) -> bool:
        """Whether q lies within the joint position limits shrunk by ``margin`` [rad]."""
        q = np.asarray(q)
        if q.shape != self.q_min.shape:
            return bool(np.all(q >= self.q_min + margin) and np.all(q <= self.q_max - margin))
        # one configuration (every streamed period asks): the comparisons on floats
        for x, lo, hi in zip(q.tolist(), self.q_min.tolist(), self.q_max.tolist(), strict=True):
            if not (x >= lo + margin and x <= hi - margin):
                return False
        return True

    def clip_velocity(self, qd: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """Scale qd uniformly (keeping its direction) so every joint is within scale·qd_max."""
        qd = np.asarray(qd, float)
        ratio = float(np.max(np.abs(qd) / (scale * self.qd_max)))
        return qd / ratio if ratio > 1.0 else qd.copy()

    def min_distance(self, q: np.ndarray) -> tuple[float, str]:
        """Smallest distance [m] between the arm/tool and any obstacle, and the pair's name."""
        if not self._obstacle_geoms:
            return float("inf"), ""
        pin.updateGeometryPlacements(
            self.model, self.data, self._geom, self._gdata, np.asarray(q, float)
        )
        k = pin.computeDistances(self._geom, self._gdata)  # the first pair of least distance
        d = float(self._gdata.distanceResults[k].min_distance)
        return d, f"{self._pair_names[k][0]}~{self._pair_names[k][1]}"

    def in_collision(self, q: np.ndarray) -> bool:
        """True when q is outside Q_c: within ``safety_margin`` of an obstacle.

        Answered without coal while the last configuration coal was asked about proves q clear
        (see the module docstring).
        """
        q = np.asarray(q, float)
        clear = max(self.safety_margin, 0.0) + _COAL_SLACK
        if self._checked_q is not None and self._checked_d > clear:
            # Σ ρ_j |q_j − q0_j| on floats (every streamed period asks): no robot point moved more
            moved = 0.0
            for x, x0, rho in zip(q.tolist(), self._checked_q, self._lever_list, strict=True):
                moved += rho * abs(x - x0)
            if moved < self._checked_d - clear:
                return False
        d = self.min_distance(q)[0]
        self._checked_q, self._checked_d = q.tolist(), d
        return d < self.safety_margin

    def admissible(self, q: np.ndarray) -> bool:
        """q within joint limits and in Q_c (eqs. (4)-(5) of the paper)."""
        return self.within_limits(q) and not self.in_collision(q)
