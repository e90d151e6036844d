"""IBVS-follow: keep the marker where it was in RF1 while the demonstrator carries the part.

At the camera rate (robot clock) the leaf detects the marker, computes the camera twist
``v_c = −λ L⁺ (s − s*)`` (s* from RF1, depths from the marker's known size, ViSP-style adaptive
gain), by default with the target-motion term fed forward (``law = "feedforward"``: the
target's own error rate from :class:`~tendtree.skills.feature_rate.FeatureRateFilter`, whose
input is the camera motion measured between frames; ramped in over ``feedforward_ramp_s`` after
the marker is acquired), maps it to a TCP twist through the hand–eye transform and to joint
velocities by damped least squares under the joint position, joint velocity and collision
constraints of eqs. (4)–(7) (``skills.ibvs.constrained_joint_step``, with the joint
acceleration limit ``qdd_max``: the constrained step has the last word). Between frames it
integrates ``q_{k+1} = q_k + δ q̇_k`` at the control rate and streams the joint target.

Success: the mean feature error over the last ``settle_time_s`` of tracking is below
``settle_error_px`` and the demonstrator is done (the operator says so).

Lost features (a hand in the view, the part out of view): the robot first moves on with the
part's last estimated motion for ``predict_s`` (where the part went: the last feed-forward
twist, held constant in the base frame), then backs away along the optical axis by
``search_backoff_m`` (a wider view) and holds
still and waits, up to ``lost_grace_s`` on the robot clock, for the marker to come back; then it
resumes following (the rate filter starts a new track). Only after the window the leaf fails,
with the reason. Feedback to the person (:meth:`Operator.notify`, also kept under
``keys.IBVS_EVENTS``): ``SLOW_DOWN`` when the error exceeds ``slow_down_px`` (at most every
``feedback_interval_s``), ``LOST_PART`` once the marker has been missing ``lost_notice_s``,
``RESUMED`` when it is found again.

Yield on contact (``yield_on_contact``): the wrist F/T, tared when following starts, is watched
every control period; a push beyond ``yield_admittance.breakaway_n`` (the person carries the
part into the cup, a hand pushes the tool) adds the freedrive admittance velocity along the push
(:func:`~tendtree.skills.operator_models.freedrive_velocity`) to the IBVS motion, through the
constrained step, instead of holding stiff; the person is told ``YIELDING``. The tool's own
inertia is taken out of the reading first (``yield_inertia``, :mod:`tendtree.skills.tool_inertia`):
accelerating the tool reads as a push.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from py_trees.common import Status

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE, RobotLeaf
from tendtree.behaviours.ibvs_follow_config import LAWS, IbvsFollowConfig
from tendtree.skills import operator as op
from tendtree.skills.feature_rate import FeatureRateFilter
from tendtree.skills.ibvs import (
    IbvsController,
    camera_to_tcp_twist,
    constrained_joint_step,
    feature_error,
    point_depths,
)
from tendtree.skills.markers import detect_marker, marker_object_points, marker_pose
from tendtree.skills.operator_models import freedrive_velocity, reach_of
from tendtree.skills.tool_inertia import ToolInertia
from tendtree.skills.transforms import inv_T, log6

__all__ = ["LAWS", "IbvsFollow", "IbvsFollowConfig"]

#: A reported frame age beyond this is clipped [s] (the prediction's bound: ``latency_s``'s).
MAX_FRAME_AGE_S = 0.5


class IbvsFollow(RobotLeaf):
    def __init__(
        self,
        *,
        marker_id: int,
        marker_side_m: float,
        config: IbvsFollowConfig | None = None,
        name: str = "IBVS follow",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(name, namespace)
        self.marker_id, self.side = marker_id, marker_side_m
        self.cfg = config or IbvsFollowConfig()
        self.reads(keys.RF1)
        self.writes(keys.IBVS_ERROR_PX, keys.IBVS_HISTORY, keys.IBVS_EVENTS)
        self._ctrl = IbvsController(self.cfg.ibvs)
        self._rate = FeatureRateFilter(self.cfg.feature_rate)
        self._obj_pts = marker_object_points(marker_side_m)

    def start(self) -> None:
        rf1 = self.bb.get(keys.RF1)
        self._s_star = np.asarray(rf1.corners, float)
        self._Z_star = point_depths(rf1.cam_T_marker, self._obj_pts)
        self._ctrl.reset()
        self._rate.reset()
        self._track: tuple[float, np.ndarray, np.ndarray] | None = None  # t, base_T_cam, L
        self._cam_poses: deque[tuple[float, np.ndarray]] = deque()  # (t, base_T_cam), latency
        age = getattr(self.robot, "camera_frame_age", None)
        self._frame_age = age if self.cfg.latency_from_camera and callable(age) else None
        self._keep_poses = self.cfg.latency_s > 0.0 or self._frame_age is not None
        self._exposed: float | None = None  # exposure time of the last frame processed [s]
        self._acquired_at = self.robot.time
        self._q_cmd = self.robot.joint_positions()
        self._qd = np.zeros(6)
        self._next_frame = self.robot.time
        self._lost_since: float | None = None
        self._told_lost = False
        self._told_slow = -float("inf")
        self._coast = np.zeros(6)  # the part's last estimated motion: feed-forward, base axes
        self._ff = np.zeros(6)
        self._search_from: np.ndarray | None = None  # camera pose where the back-off began
        self._window: deque[tuple[float, float]] = deque()  # (t, rms) of the settle window
        self._settled = False
        self._rms = float("inf")
        self._history: list[tuple[float, float]] = []
        self.events: list[tuple[float, str]] = []
        self.bounds: set[str] = set()
        self.yielding = False
        self.max_push_n = 0.0
        self._f_prev: tuple[float, np.ndarray] | None = None  # (t, push) of the last period
        self._inertia = self._tool_inertia()
        if self.cfg.yield_on_contact:
            self.robot.zero_ft()  # the tool's own weight is no push

    def _tell(self, t: float, message: str) -> None:
        self.events.append((t, message))
        self.bb.set(keys.IBVS_EVENTS, list(self.events))
        if self._operator is not None:
            self._operator.notify(message)

    def _command(self, cam_twist: np.ndarray) -> None:
        """The joint velocity for one frame that realises a camera twist under the limits."""
        r = self.robot
        twist = camera_to_tcp_twist(r.tcp_T_cam(), r.kinematics.fk(self._q_cmd), cam_twist)
        _, qd, info = constrained_joint_step(
            r.kinematics,
            self._q_cmd,
            twist,
            1.0 / self.cfg.camera_rate_hz,
            self.cfg.qd_scale,
            qd_prev=self._qd,
            qdd_max=self.cfg.qdd_max,
        )
        self.bounds.update(info.bounds)
        self._qd = qd

    def _lost(self, t: float) -> str | None:
        """A frame without the marker: predict, then hold and wait; a reason once too long."""
        self._window.clear()
        self._settled = False
        if self._lost_since is None:
            self._lost_since = t
            self._coast = self._last_motion()
            self._search_from = None
            self._rate.reset()
            self._track = None
        lost_for = t - self._lost_since
        if lost_for >= self.cfg.lost_notice_s and not self._told_lost:
            self._told_lost = True
            self._tell(t, op.LOST_PART)
        if lost_for > self.cfg.lost_grace_s:
            return (
                f"features lost: marker {self.marker_id} not seen for {lost_for:.2f} s "
                f"(occluded or out of view; waited {self.cfg.lost_grace_s:g} s for it)"
            )
        # the constant-velocity prediction (straight on in the base frame, as the part went),
        # then back away along the optical axis (a wider view), then decelerate and hold
        cam = self.robot.kinematics.fk(self._q_cmd) @ self.robot.tcp_T_cam()
        if lost_for < self.cfg.predict_s:
            R = cam[:3, :3]
            self._command(np.r_[R.T @ self._coast[:3], R.T @ self._coast[3:]])
            return None
        if self._search_from is None:
            self._search_from = cam
        start = self._search_from
        backed = -float(start[:3, 2] @ (cam[:3, 3] - start[:3, 3]))  # along −z of the camera
        if backed < self.cfg.search_backoff_m:
            v = min(self.cfg.search_speed, (self.cfg.search_backoff_m - backed) * 5.0)
            self._command(np.r_[0.0, 0.0, -v, 0.0, 0.0, 0.0])
        else:
            self._command(np.zeros(6))
        return None

    def _last_motion(self) -> np.ndarray:
        """The part's last estimated motion (the feed-forward twist of the last frame: the
        camera motion that keeps up with it) in base axes ``[v; w]`` [m/s, rad/s]."""
        if self._track is None:
            return np.zeros(6)
        R = self._track[1][:3, :3]  # the camera's orientation at that frame
        return np.r_[R @ self._ff[:3], R @ self._ff[3:]]

    def _frame(self) -> str | None:
        """Process one camera frame; returns a failure reason or None."""
        r = self.robot
        image = r.camera_image()
        t = r.time
        tau = self._latency()
        if self._exposed is not None and t - tau < self._exposed + 0.5 / self.cfg.camera_rate_hz:
            return None  # the frame seen last time (a stamped stream that has not moved on)
        self._exposed = t - tau
        det = detect_marker(image, self.marker_id)
        if det is None:
            return self._lost(t)
        if self._lost_since is not None:
            self._lost_since = None
            if self._told_lost:
                self._told_lost = False
                self._tell(t, op.RESUMED)
        K = r.camera_intrinsics().K
        Z = point_depths(marker_pose(det.corners, self.side, K), self._obj_pts)
        # the frame shows the scene tau ago: the camera's motion is taken between the
        # exposures, and the error is predicted over the camera's motion since this one
        cam_now = r.tcp_pose() @ r.tcp_T_cam()
        t_img, cam_img = (t, cam_now) if tau <= 0.0 else (t - tau, self._cam_pose_at(t - tau))
        since = None if tau <= 0.0 else log6(inv_T(cam_img) @ cam_now)
        e = feature_error(det.corners, self._s_star, K)
        target_rate = self._target_rate(t_img, e, cam_img)
        res = self._ctrl.compute(
            det.corners,
            self._s_star,
            Z,
            K,
            t,
            Z_star=self._Z_star,
            target_rate=target_rate,
            latency_s=tau,
            camera_since=since,
        )
        self._track = (t_img, cam_img, res.interaction)
        self._ff = res.feedforward
        self._command(res.twist)
        if (
            res.rms_px > self.cfg.slow_down_px
            and t - self._told_slow >= self.cfg.feedback_interval_s
        ):
            self._told_slow = t
            self._tell(t, op.SLOW_DOWN)
        self._rms = res.rms_px
        self._history.append((t, res.rms_px))
        self.bb.set(keys.IBVS_ERROR_PX, res.rms_px)
        # settled: the mean error over the last settle_time_s of tracking is below the bound
        # (a mean, so that one noisy frame at the noise floor does not restart the wait)
        w = self._window
        w.append((t, res.rms_px))
        while w and w[0][0] < t - self.cfg.settle_time_s - 1e-9:
            w.popleft()
        span_ok = t - w[0][0] >= self.cfg.settle_time_s - 1.0 / self.cfg.camera_rate_hz - 1e-9
        mean = sum(e for _, e in w) / len(w)
        self._settled = span_ok and mean < self.cfg.settle_error_px
        return None

    def _latency(self) -> float:
        """The age of the frame just read [s]: reported by the robot (a stamped stream) when it
        can, else the configured ``latency_s``."""
        if self._frame_age is not None:
            age = self._frame_age()
            if age is not None:
                return min(float(age), MAX_FRAME_AGE_S)
        return self.cfg.latency_s

    def _cam_pose_at(self, t: float) -> np.ndarray:
        """The camera pose measured at the last control period at or before ``t`` (the oldest
        kept when none is that old)."""
        q = self._cam_poses
        while len(q) > 1 and q[1][0] <= t + 1e-9:
            q.popleft()
        return q[0][1]

    def _target_rate(self, t: float, e: np.ndarray, base_T_cam: np.ndarray) -> np.ndarray | None:
        """Fold this frame (exposed at ``t``, the camera at ``base_T_cam``) into the rate
        filter; the feed-forward term (None: proportional)."""
        if self.cfg.law == "proportional":
            return None
        if self._track is None:  # first frame of a track: no camera motion to account for yet
            self._rate.reset()
            self._rate.update(t, e, np.zeros_like(e))
            self._acquired_at = t
            return np.zeros_like(e)
        t_prev, base_T_cam_prev, L_prev = self._track
        # the camera's measured motion since the last frame: its twist in that frame's axes
        cam_twist = log6(inv_T(base_T_cam_prev) @ base_T_cam) / (t - t_prev)
        rate = self._rate.update(t, e, L_prev @ cam_twist)
        ramp = self.cfg.feedforward_ramp_s
        weight = 1.0 if ramp <= 0.0 else min(1.0, (t - self._acquired_at) / ramp)
        # scheduled on the part's speed: fed forward while it moves, not while it rests (where
        # the rate is the filter's noise and the proportional law converges on its own)
        r0 = self.cfg.feedforward_min_rate
        if r0 > 0.0:
            weight *= min(1.0, max(0.0, float(np.linalg.norm(rate)) / r0 - 1.0))
        return weight * rate

    def _tool_inertia(self) -> ToolInertia | None:
        """The estimator of the tool's inertial load, when wanted and the payload is known."""
        payload = getattr(self.robot, "payload", None)
        if not (self.cfg.yield_on_contact and self.cfg.yield_inertia and callable(payload)):
            return None
        mass, com_flange = payload()
        r = self.robot
        com_tcp = inv_T(r.kinematics.flange_T_tcp) @ np.r_[np.asarray(com_flange, float), 1.0]
        return ToolInertia(mass, com_tcp[:3], r.period)

    def _give_way(self, qd: np.ndarray) -> np.ndarray:
        """One control period's joint velocity with the arm giving way to a push on the tool:
        the IBVS motion plus the admittance velocity along the external force, through the
        constrained step (limits and Q_c have the last word)."""
        r = self.robot
        T = r.tcp_pose()
        f_ext = -T[:3, :3] @ r.wrench()[:3]  # the push on the tool, base axes
        if self._inertia is not None:  # the tool's own inertia reads as -m a: no push
            q = r.joint_positions()
            f_ext = f_ext + self._inertia.update(r.kinematics, q, r.joint_velocities(), r.time)
        cfg = self.cfg.yield_admittance
        prev, self._f_prev = self._f_prev, (r.time, f_ext)
        lead = self.cfg.yield_lead_s
        if (
            lead > 0.0
            and prev is not None
            and r.time > prev[0]
            and float(np.linalg.norm(f_ext)) > self.cfg.yield_lead_gate * cfg.breakaway_n
        ):
            # the reading lags the contact by the wrist filter's delay: react on the force
            # predicted that far ahead from its rate of change (only once it is clearly more
            # than the tool's own inertia, which a lead would amplify into false pushes)
            f_ext = f_ext + lead * (f_ext - prev[1]) / (r.time - prev[0])
        push = float(np.linalg.norm(f_ext))
        self.max_push_n = max(self.max_push_n, push)
        if push <= cfg.breakaway_n:
            if push < 0.5 * cfg.breakaway_n:  # hysteresis: one push, one report
                self.yielding = False
            return qd
        if not self.yielding:
            self.yielding = True
            self._tell(r.time, op.YIELDING)
        flange = r.kinematics.fk(self._q_cmd, "flange")
        v = freedrive_velocity(f_ext, reach_of(flange[:3, 3]), cfg)
        twist = r.kinematics.jacobian(self._q_cmd) @ qd
        twist[:3] += v
        _, qd_out, info = constrained_joint_step(
            r.kinematics, self._q_cmd, twist, r.period, self.cfg.qd_scale
        )
        self.bounds.update(info.bounds)
        return qd_out

    def step(self) -> Status:
        r = self.robot
        if self._keep_poses:
            self._cam_poses.append((r.time, r.tcp_pose() @ r.tcp_T_cam()))
        if r.time + 1e-9 >= self._next_frame:
            self._next_frame += 1.0 / self.cfg.camera_rate_hz
            reason = self._frame()
            if reason:
                return self.fail(reason)
        qd = self._qd
        if self.cfg.yield_on_contact:
            qd = self._give_way(qd)
        self._q_cmd = self._q_cmd + qd * r.period
        r.servo_joints(self._q_cmd)
        if self._settled:
            if (
                not self.cfg.wait_for_operator
                or self._operator is None
                or self.operator.done(op.DEMONSTRATE)
            ):
                self._qd = np.zeros(6)
                return Status.SUCCESS
        if self.elapsed > self.cfg.timeout_s:
            return self.fail(
                f"did not converge within {self.cfg.timeout_s:.0f} s "
                f"(last error {self._rms:.2f} px)"
            )
        return Status.RUNNING

    def finish(self, new_status: Status) -> None:
        self.bb.set(keys.IBVS_HISTORY, list(self._history))
        self.bb.set(keys.IBVS_EVENTS, list(self.events))
