"""SimRobot: the Robot protocol over the simulated cell, emulating a UR e-series controller.

- Joint servo: stiff PD position servo with gravity compensation at 500 Hz; targets are clipped
  to joint limits and to the joint speed limit (the command actually sent is returned).
- Force mode (UR ``force_mode``): on compliant axes of the task frame, an admittance
  v = gain_scaling · K · (F* − F), clipped to the speed limits and smoothed by a first-order lag
  whose time constant grows with the damping factor (τ = 2 ms + 0.2 s · damping); on the other axes
  the reference pose is held (or follows servo targets given during force mode, as UR's program
  motion does). Deviation beyond the limits on a held axis is a protective stop.
- Wrist F/T: MuJoCo force/torque sensor between flange and tool, payload-compensated with the
  tool's mass model (like UR's configured payload), expressed at the TCP in the TCP frame with the
  protocol's sign, plus a constant bias and white noise, then the 9.37 Hz low-pass.
- Camera: the eye-in-hand camera rendered offscreen at most once per frame period (30 Hz); with
  ``camera.latency_frames`` = N it gives the frame rendered N frame periods earlier (a real delay:
  the image shows the scene as it was then).
- Transfer effects of a real cell (all off in the default cell): the joint command reaches the
  servo ``control.latency_ms`` late, the controller sees the wrist reading ``ft.latency_ms``
  late (both in whole control periods), and the sensor's bias drifts at ``ft.drift_n_per_s`` in
  a random fixed direction until the next tare.
"""

from __future__ import annotations

import math
from collections import deque
from operator import add

import mujoco
import numpy as np

from tendtree.sim.cell import SimCell
from tendtree.sim.pixel_noise import PixelNoise
from tendtree.sim.scene import SERVO_KP, SERVO_KV
from tendtree.skills.errors import ForceLimitError, SensorError
from tendtree.skills.filters import FT_CUTOFF_HZ, LowPass
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.robot import CameraIntrinsics, Fault, ForceModeCommand
from tendtree.skills.transforms import R_to_rotvec, inv_T, rotvec_to_R, skew, wrench_matrix

#: Multisampling of the wrist camera's offscreen buffer. It smooths geometry edges only; the
#: marker is a texture, which it leaves alone (its pixels and detected corners are the same with
#: MuJoCo's default of 4 samples), and on the CPU renderer it doubled the cost of a frame.
WRIST_CAMERA_SAMPLES = 0


def wrist_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """An offscreen renderer for the wrist camera (``WRIST_CAMERA_SAMPLES``); the model's other
    renderers (videos) keep its multisampling (the context reads the samples when made)."""
    quality = model.vis.quality
    samples, quality.offsamples = quality.offsamples, WRIST_CAMERA_SAMPLES
    try:
        return mujoco.Renderer(model, height, width)
    finally:
        quality.offsamples = samples


def tool_payload(model: mujoco.MjModel) -> tuple[float, np.ndarray]:
    """The tool's mass [kg] and its centre of mass in the flange frame at rest (cup undeflected)
    (3,) [m]: what UR's payload setting holds."""
    tool = model.body("tool").id
    d0 = mujoco.MjData(model)
    mujoco.mj_forward(model, d0)
    R_f = d0.xmat[tool].reshape(3, 3)
    return float(model.body_subtreemass[tool]), R_f.T @ (d0.subtree_com[tool] - d0.xpos[tool])


#: Control periods of F/T noise drawn at once.
_NOISE_BLOCK = 512

#: Admittance gains of the emulated force mode at gain_scaling 1 [m/(s·N)], [rad/(s·N·m)].
FORCE_MODE_K_LIN = 0.004
FORCE_MODE_K_ROT = 0.4


def latency_periods(latency_ms: float, dt: float) -> int:
    """A latency [ms] in whole control periods of ``dt`` [s] (rounded to the nearest)."""
    return int(round(latency_ms * 1e-3 / dt))


class SimRobot:
    """A UR5e in the simulated cell, implementing :class:`tendtree.skills.robot.Robot`.

    Args:
        cell: the simulated cell (owns physics); a new default cell when omitted.
    """

    def __init__(self, cell: SimCell | None = None) -> None:
        self.cell = cell or SimCell()
        g = self.cell.geometry
        self._kin = Kinematics(g.flange_T_tcp, g.tool_capsules, g.obstacles)
        self._dt = self.cell.dt
        m = self.cell.model
        cfg = self.cell.cfg
        self._rng = np.random.default_rng(cfg.seed + 1)  # F/T noise
        # pixel noise from its own generator: reading the camera must not change the physics
        self._pixel_noise = PixelNoise(cfg.camera.noise_px, np.random.default_rng(cfg.seed + 2))
        self._bias = np.concatenate(
            [self._rng.normal(0, cfg.ft.bias_n, 3), self._rng.normal(0, cfg.ft.bias_n * 0.01, 3)]
        )
        self._noise = np.r_[np.full(3, cfg.ft.noise_n), np.full(3, cfg.ft.noise_n * 0.01)]
        # the drift's direction from its own generator: the noise stream stays as it was
        self._drift_step = np.zeros(6)
        self._drifting = cfg.ft.drift_n_per_s > 0
        if self._drifting:
            u = np.random.default_rng(cfg.seed + 3).standard_normal(6)
            u[:3] /= np.linalg.norm(u[:3])
            u[3:] /= np.linalg.norm(u[3:]) * 100.0
            self._drift_step = u * cfg.ft.drift_n_per_s * self._dt  # per period
        self._drift = np.zeros(6)  # the bias's drift so far
        self._ft_delay = latency_periods(cfg.ft.latency_ms, self._dt)
        self._ft_fifo: deque[list[float]] = deque()  # readings not yet seen by the controller
        self._ctrl_delay = latency_periods(cfg.control.latency_ms, self._dt)
        self._ctrl_fifo: deque[list[float]] = deque()  # joint commands not yet at the servo
        # the reading's noise drawn a block of periods at a time: the generator gives the same
        # numbers in one draw as in many, and nothing else draws from it after the bias
        self._noise_block: list[list[float]] = []
        self._noise_row = 0
        self._tare = np.zeros(6)
        # what the reading adds to the true wrench; the period's arithmetic after the sensor's
        # matrix products runs on Python floats (a numpy call on a 6-vector costs more than its
        # six IEEE operations, which are the same either way)
        self._ft_offset = (self._bias - self._tare).tolist()
        self._lp = LowPass(FT_CUTOFF_HZ, self._dt, 6)
        self._lp_ctrl = LowPass(60.0, self._dt, 6)  # the controller's own, faster F/T filter
        self._payload_mass, self._payload_com = tool_payload(m)
        self._payload_weight = m.opt.gravity * self._payload_mass  # base frame [N]
        self._flange_site = m.site("flange").id
        # The sensor (at the flange origin) reads the flange on the tool; the tool on the world
        # is that plus the payload's weight g_f (flange frame) acting at its centre of mass, and
        # the protocol wants it at the TCP: w_tcp = W·(raw + [g_f; com × g_f]) = W·raw + C·g_f.
        self._site_to_tcp = wrench_matrix(inv_T(g.flange_T_tcp))  # W (6, 6)
        self._weight_to_tcp = self._site_to_tcp @ np.vstack([np.eye(3), skew(self._payload_com)])
        self._q_cmd = self.cell.joint_positions()
        self._q_cmd_prev = self._q_cmd.copy()
        self._fm: ForceModeCommand | None = None
        # force mode's state per task-frame axis as floats (see _force_mode_step)
        self._fm_offset = [0.0] * 6  # compliant displacement [m, rad]
        self._fm_v = [0.0] * 6  # lagged admittance velocity [m/s, rad/s]
        self._fm_axes: tuple[tuple[float, float, float, float, float], ...] = ()
        self._fm_program = np.eye(4)
        self._fm_steps = 0
        self._fm_gain = np.r_[np.full(3, FORCE_MODE_K_LIN), np.full(3, FORCE_MODE_K_ROT)]
        self._tare_avg = [0.0] * 6  # 0.1 s running mean of the reading, what zero_ft tares
        self._tare_rate = self._dt / 0.1
        self._step_max = self._kin.qd_max * self._dt  # joint speed limit per period [rad]
        # per joint: limits and step limits (−, +) [rad], for _clip_step
        self._clip_bounds = tuple(
            zip(
                self._kin.q_min.tolist(),
                self._kin.q_max.tolist(),
                (-self._step_max).tolist(),
                self._step_max.tolist(),
                strict=True,
            )
        )
        self._ff_gain = self._kv_over_kp / self._dt  # (6,) [s]
        self._ff_gain_list = self._ff_gain.tolist()
        self._ctrl_tmp = np.empty(6)  # sync's scratch: the feed-forward term
        self._fault = Fault.NONE
        self._fault_reason = ""
        self._raw_tcp = [0.0] * 6  # the compensated reading at the TCP, before noise
        self._wrench = [0.0] * 6  # filtered (9.37 Hz), what wrench() gives
        self._wrench_ctrl = [0.0] * 6  # filtered (60 Hz), what force mode acts on
        self._renderer: mujoco.Renderer | None = None
        self._render_buffer = np.empty((0, 0, 3), np.uint8)
        self._frame_index = -1
        self._frame: np.ndarray | None = None
        self._delayed: deque[tuple[int, np.ndarray]] = deque()  # (frame index, frame) rendered
        self._update_wrench()
        raw = np.array(self._raw_tcp)
        self._lp.reset(raw)
        self._tare_avg = list(self._raw_tcp)
        self._lp_ctrl.reset(raw)
        self._wrench = list(self._raw_tcp)
        self._wrench_ctrl = list(self._raw_tcp)
        w, h = cfg.camera.width, cfg.camera.height
        fy = (h / 2.0) / np.tan(np.radians(cfg.camera.fovy_deg) / 2.0)
        self._intr = CameraIntrinsics(w, h, fy, fy, w / 2.0 - 0.5, h / 2.0 - 0.5)

    # --- clock ----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self.cell.time

    @property
    def period(self) -> float:
        return self._dt

    def sync(self) -> None:
        if self._fm is not None and self._fault is Fault.NONE:
            self._force_mode_step()
        # ctrl = q* + (kv/kp)·qd* makes the affine servo kp(q* − q) + kv(qd* − qd), with the
        # feed-forward qd* = (q* − q*_prev)/dt
        # (on floats: the array expression's operations, joint by joint; this period's zips over
        # six joints or axes have their lengths fixed by construction, so they run with
        # strict=False: the check costs a third of such a loop)
        if self._ctrl_delay:
            ctrl = [
                q + k * (q - p)
                for q, p, k in zip(
                    self._q_cmd.tolist(),
                    self._q_cmd_prev.tolist(),
                    self._ff_gain_list,
                    strict=False,
                )
            ]
            if not self._ctrl_fifo:  # the servo held the start pose before the first command
                self._ctrl_fifo.extend([self.cell.data.ctrl.tolist()] * self._ctrl_delay)
            self._ctrl_fifo.append(ctrl)
            self.cell.data.ctrl[:] = self._ctrl_fifo.popleft()
        else:
            # the same three IEEE operations per joint as the floats above, written straight
            # into MjData (three ufunc calls instead of two tolist, a zip and a list assignment)
            ctrl_now = self.cell.data.ctrl
            np.subtract(self._q_cmd, self._q_cmd_prev, out=self._ctrl_tmp)
            np.multiply(self._ff_gain, self._ctrl_tmp, out=self._ctrl_tmp)
            np.add(self._q_cmd, self._ctrl_tmp, out=ctrl_now)
        self._q_cmd_prev = self._q_cmd  # never changed in place: every update rebinds it
        self.cell.step()
        self._update_wrench()

    _kv_over_kp = np.asarray(SERVO_KV) / np.asarray(SERVO_KP)

    # --- state ----------------------------------------------------------------------------
    @property
    def kinematics(self) -> Kinematics:
        return self._kin

    def joint_positions(self) -> np.ndarray:
        return self.cell.joint_positions()

    def joint_velocities(self) -> np.ndarray:
        return self.cell.joint_velocities()

    def tcp_pose(self) -> np.ndarray:
        """Actual base_T_tcp from the joint positions (the rigid nominal TCP, as UR reports it)."""
        return self.cell.site_pose(self.cell._site_tcp)

    def wrench(self) -> np.ndarray:
        return np.array(self._wrench)

    def raw_tcp_wrench_base(self) -> np.ndarray:
        """Unfiltered compensated wrench at the TCP (6,), base-frame orientation, protocol sign."""
        R = self.tcp_pose()[:3, :3]
        raw = np.array(self._raw_tcp)
        return np.concatenate([R @ raw[:3], R @ raw[3:]])

    def fault(self) -> Fault:
        return self._fault

    def fault_reason(self) -> str:
        return self._fault_reason

    def inject_fault(self, fault: Fault, reason: str) -> None:
        """Put the robot into a fault state (as a safety system would): motion stops at once."""
        self._fault = fault
        self._fault_reason = reason
        self.stop()

    def clear_fault(self) -> None:
        """Clear a fault (the user's explicit unlock; never called automatically)."""
        self._fault = Fault.NONE
        self._fault_reason = ""

    # --- sensors --------------------------------------------------------------------------
    def _update_wrench(self) -> None:
        R_f = self.cell.data.site_xmat[self._flange_site].reshape(3, 3)
        # ndarray.dot: the same BLAS gemv as `@` on these C-contiguous operands (the same bits,
        # tests/test_sim_robot_arithmetic.py) at half its dispatch cost
        g_f = self._payload_weight.dot(R_f)  # R_fᵀ g: the payload's weight in the flange frame
        w_site = self._site_to_tcp.dot(self.cell.wrist_raw())  # a view: nothing copied out
        w_tcp = (w_site + self._weight_to_tcp.dot(g_f)).tolist()
        if not math.isfinite(sum(w_tcp)):  # a NaN or an infinity anywhere
            raise SensorError("wrist F/T reading is not finite (simulation diverged)")
        if self._drifting:
            self._drift += self._drift_step
            self._ft_offset = (self._bias + self._drift - self._tare).tolist()
        raw = list(map(add, w_tcp, self._ft_offset))  # 6 + 6: map(add) is half a zip's cost
        self._raw_tcp = raw
        if self._noise_row == len(self._noise_block):
            block = self._rng.standard_normal((_NOISE_BLOCK, 6)) * self._noise
            self._noise_block = block.tolist()
            self._noise_row = 0
        noise = self._noise_block[self._noise_row]
        noisy = list(map(add, raw, noise))
        self._noise_row += 1
        if self._ft_delay:
            self._ft_fifo.append(noisy)
            # until the line is full the controller sees the first reading
            fifo = self._ft_fifo
            noisy = fifo.popleft() if len(fifo) > self._ft_delay else fifo[0]
        self._wrench = self._lp.step(noisy)
        self._wrench_ctrl = self._lp_ctrl.step(noisy)
        rate = self._tare_rate
        self._tare_avg = [t + rate * (x - t) for t, x in zip(self._tare_avg, noisy, strict=False)]

    def zero_ft(self) -> None:
        """Tare the sensor at the current load (the mean reading of the last ~0.1 s)."""
        offset = np.array(self._tare_avg)
        self._tare = self._tare + offset
        self._ft_offset = (self._bias + self._drift - self._tare).tolist()
        # the tare acts on the sensor's output, late or not
        self._ft_fifo = deque((np.array(r) - offset).tolist() for r in self._ft_fifo)
        self._tare_avg = (np.array(self._tare_avg) - offset).tolist()
        wrench = np.array(self._wrench) - offset
        wrench_ctrl = np.array(self._wrench_ctrl) - offset
        self._wrench, self._wrench_ctrl = wrench.tolist(), wrench_ctrl.tolist()
        self._lp.reset(wrench)
        self._lp_ctrl.reset(wrench_ctrl)

    # --- motion ---------------------------------------------------------------------------
    def _clip_step(self, q: np.ndarray | list[float]) -> np.ndarray:
        """q clipped to the joint limits, then to one period's speed limit from the command
        (per joint on floats, with comparisons: np.clip's values at half the cost of its four
        numpy calls, and a third of builtin min/max's)."""
        out = []
        bounds = self._clip_bounds
        xs = q.tolist() if isinstance(q, np.ndarray) else q
        for x, c, (lo, hi, neg, pos) in zip(xs, self._q_cmd.tolist(), bounds, strict=False):
            if x < lo:
                x = lo
            elif x > hi:
                x = hi
            step = x - c
            if step < neg:
                step = neg
            elif step > pos:
                step = pos
            out.append(c + step)
        return np.array(out)

    def servo_joints(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, float)
        qs = q.tolist() if q.shape == (6,) else []
        if not qs or not all(map(math.isfinite, qs)):
            raise ValueError(f"servo_joints needs 6 finite joint positions, got {q!r}")
        if self._fault is not Fault.NONE:
            return self._q_cmd.copy()
        if self._fm is not None:
            self._fm_program = self._kin.fk(q)
            return self._q_cmd.copy()
        self._q_cmd = self._clip_step(qs)
        return self._q_cmd.copy()

    def servo_tcp(self, base_T_tcp: np.ndarray) -> np.ndarray:
        target = np.asarray(base_T_tcp, float)
        # checked first, as servo_joints does, so a bad pose is refused in force mode too (it
        # would become the program pose and the compliant reference NaN)
        # a finite sum proves every entry finite (a third of np.isfinite(...).all()'s cost); a
        # NaN or infinite sum (a bad entry, or huge ones overflowing) is checked entry by entry
        if target.shape != (4, 4) or not (
            math.isfinite(sum(target.ravel().tolist())) or np.isfinite(target).all()
        ):
            raise ValueError(f"servo_tcp needs a finite 4x4 pose, got {target!r}")
        if self._fault is not Fault.NONE:
            return self._q_cmd.copy()
        if self._fm is not None:
            self._fm_program = target.copy()
            return self._q_cmd.copy()
        return self.servo_joints(self._kin.track(target, self._q_cmd))

    def force_mode(self, command: ForceModeCommand) -> None:
        if self._fault is not Fault.NONE:
            return
        sel = np.asarray(command.selection, float)
        fm = ForceModeCommand(
            np.array(command.task_frame, float),
            sel,
            np.array(command.wrench, float),
            np.array(command.limits, float),
            float(command.damping),
            float(command.gain_scaling),
        )
        # one sum: finite only if every entry is (a NaN would compare False with every limit
        # and drive the admittance); refused before anything of the running command changes
        total = fm.task_frame.sum() + sel.sum() + fm.wrench.sum() + fm.limits.sum()
        if not math.isfinite(float(total) + fm.damping + fm.gain_scaling):
            raise ForceLimitError(
                f"force-mode command must be finite: task frame {fm.task_frame.tolist()}, "
                f"selection {sel.tolist()}, wrench {fm.wrench.tolist()}, limits "
                f"{fm.limits.tolist()}, damping {fm.damping}, gain scaling {fm.gain_scaling}"
            )
        if self._fm is None:
            self._fm_program = self._kin.fk(self._q_cmd)
            self._fm_offset = [0.0] * 6
            self._fm_v = [0.0] * 6
        elif not np.array_equal(sel, self._fm.selection):
            # axes that stop being compliant drop their offset
            self._fm_offset = [o * s for o, s in zip(self._fm_offset, sel.tolist(), strict=True)]
        self._fm = fm
        # what the controller derives from the command once, not every period
        self._fm_R = fm.task_frame[:3, :3].copy()
        self._fm_Rt = self._fm_R.T.copy()
        tau = 0.002 + 0.2 * fm.damping
        self._fm_lag = self._dt / (tau + self._dt)
        self._fm_held = fm.selection < 0.5
        # per axis: gain, wrench target, speed limits (−, +) and selection
        self._fm_axes = tuple(
            zip(
                (self._fm_gain * fm.gain_scaling).tolist(),
                fm.wrench.tolist(),
                (-fm.limits).tolist(),
                fm.limits.tolist(),
                fm.selection.tolist(),
                strict=True,
            )
        )

    def force_mode_stop(self) -> None:
        if self._fm is not None:
            self._fm = None
            self.stop()

    def _force_mode_step(self) -> None:
        fm = self._fm
        assert fm is not None
        R_task, R_task_t = self._fm_R, self._fm_Rt
        T_tcp, J = self._kin.pose_and_jacobian(self._q_cmd)
        # measured wrench (tool on environment) expressed in the task frame at the TCP
        R = R_task_t.dot(T_tcp[:3, :3])  # .dot: @'s BLAS call, the same bits, half the cost
        w_task = np.array(self._wrench_ctrl).reshape(2, 3).dot(R.T).reshape(6)  # [R f; R m]
        # the admittance per axis on floats: v = k (F* − F) clipped to the limits and selected,
        # through the first-order lag, integrated into the offset (the array form's IEEE
        # operations in its order, without a numpy call per 6-vector)
        lag, dt = self._fm_lag, self._dt
        v_lagged, offset = [], []
        for (k, target, lo, hi, sel), w, v_i, o_i in zip(
            self._fm_axes, w_task.tolist(), self._fm_v, self._fm_offset, strict=False
        ):
            v = k * (target - w)
            if v < lo:
                v = lo
            elif v > hi:
                v = hi
            v_i = v_i + lag * (v * sel - v_i)
            v_lagged.append(v_i)
            offset.append(o_i + v_i * dt)
        self._fm_v, self._fm_offset = v_lagged, offset
        # reference = program pose displaced by the compliant offset (task-frame axes)
        p_ref = self._fm_program[:3, 3] + R_task.dot(np.array(offset[:3]))
        R_ref = self._fm_program[:3, :3]
        if any(offset[3:]):
            R_ref = rotvec_to_R(R_task @ np.array(offset[3:])) @ R_ref
        self._fm_steps += 1
        if self._fm_steps % 10 == 0:
            # held axes: protective stop beyond the deviation limits (checked every 20 ms)
            actual = self.tcp_pose()
            dev = np.concatenate(
                [
                    R_task_t @ (actual[:3, 3] - p_ref),
                    R_task_t @ R_to_rotvec(R_ref @ actual[:3, :3].T),
                ]
            )
            over = self._fm_held & (np.abs(dev) > fm.limits)
            if over.any():
                ax = int(np.argmax(over))
                self.inject_fault(
                    Fault.PROTECTIVE_STOP,
                    f"force mode: deviation {abs(dev[ax]):.4f} on held axis "
                    f"{'xyz'[ax % 3]}{'' if ax < 3 else ' (rot)'} exceeds the limit "
                    f"{fm.limits[ax]:.4f}",
                )
                return
        # one damped least-squares step toward the reference (first-order pose error, base frame)
        err = np.empty(6)  # filled in place: no concatenation of two fresh 3-vectors
        np.subtract(p_ref, T_tcp[:3, 3], out=err[:3])
        err[3:] = R_to_rotvec(R_ref.dot(T_tcp[:3, :3].T))
        q_new = self._q_cmd + self._kin.dls(self._q_cmd, err, 1e-3, J)
        self._q_cmd = self._clip_step(q_new)

    def stop(self) -> None:
        """Leave force mode and hold the measured joint positions."""
        self._fm = None
        self._q_cmd = self.cell.joint_positions()
        self._q_cmd_prev = self._q_cmd.copy()

    # --- tool -----------------------------------------------------------------------------
    def set_suction(self, on: bool) -> None:
        if self._fault is not Fault.NONE and on:
            return
        self.cell.set_suction(on)

    def suction_on(self) -> bool:
        return bool(self.cell.suction_cmd)

    def suction_sealed(self) -> bool:
        return bool(self.cell.sealed)

    # --- camera ---------------------------------------------------------------------------
    def camera_intrinsics(self) -> CameraIntrinsics:
        return self._intr

    def tcp_T_cam(self) -> np.ndarray:
        return self.cell.geometry.tcp_T_cam.copy()

    def payload(self) -> tuple[float, np.ndarray]:
        """The tool's mass [kg] and centre of mass in the flange frame (3,) [m] (the payload
        the wrist reading is compensated for, as UR's payload setting)."""
        return self._payload_mass, self._payload_com.copy()

    def camera_image(self) -> np.ndarray:
        cfg = self.cell.cfg.camera
        idx = int(np.floor(self.time * cfg.rate_hz + 1e-9))
        if idx != self._frame_index or self._frame is None:
            if self._renderer is None:
                self._renderer = self._wrist_renderer()
            self._renderer.update_scene(self.cell.data, camera="wrist_cam")
            self._frame = self._pixel_noise(self._renderer.render(out=self._render_buffer))
            self._frame_index = idx
            if cfg.latency_frames > 0:
                self._frame = self._delay(idx, self._frame, cfg.latency_frames)
        return self._frame.copy()

    def _delay(self, idx: int, frame: np.ndarray, n: int) -> np.ndarray:
        """The newest rendered frame at least ``n`` frame periods older than frame ``idx`` (the
        oldest one kept until there is one that old: at the start the delay is shorter).
        Frames are rendered when asked for, so the delay is exact while the camera is read
        every frame period."""
        q = self._delayed
        q.append((idx, frame))
        while len(q) > 1 and q[1][0] <= idx - n:
            q.popleft()
        return q[0][1]

    def latest_camera_frame(self) -> np.ndarray | None:
        """A copy of the frame :meth:`camera_image` last gave, None before the first. Renders
        nothing and draws no noise, so a viewer that shows it leaves the run unchanged."""
        return None if self._frame is None else self._frame.copy()

    def _wrist_renderer(self) -> mujoco.Renderer:
        """The wrist camera's renderer, made once."""
        cfg = self.cell.cfg.camera
        self._render_buffer = np.empty((cfg.height, cfg.width, 3), np.uint8)
        return wrist_renderer(self.cell.model, cfg.width, cfg.height)

    def close(self) -> None:
        """Free the offscreen renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> SimRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
        self.close()
