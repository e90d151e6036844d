"""SimCell: the MuJoCo tending cell's physics, its ground truth and the world around the robot.

The cell owns the model and data, steps physics, runs the suction seal, the holder-side F/T
sensor and the simulated demonstrator. The robot's side (servo, force mode, wrist sensor, camera)
is :class:`tendtree.sim.sim_robot.SimRobot`. Ground-truth queries (true holder pose, seated depth)
are for tests, benches and training rewards only; a leaf never sees them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from operator import add, sub
from typing import Any

import mujoco
import numpy as np

from tendtree.sim.bore_contacts import BoreContacts
from tendtree.sim.config import CellConfig
from tendtree.sim.demonstrator import Demonstrator
from tendtree.sim.layout import Station
from tendtree.sim.scene import ENV, FAR_FROM_PART, ROBOT, build
from tendtree.sim.stations import PRIMARY_STATION
from tendtree.skills import ur5e
from tendtree.skills.errors import ConfigError, KinematicsError
from tendtree.skills.filters import FT_CUTOFF_HZ, LowPass
from tendtree.skills.transforms import inv_T, make_T, rot_x

#: Seal geometry tolerances: the lip must sit on the part's top face.
_SEAL_GAP = 0.0005  # [m] lip-to-face distance (the lip touches the face)
_SEAL_LATERAL = 0.004  # [m] lip centre to face centre
#: Control periods of holder-sensor noise drawn at once (see :attr:`SimCell.rng`).
HOLDER_NOISE_BLOCK = 512


def _span(index: list[int]) -> slice | np.ndarray:
    """The indices as a slice when they are consecutive (slicing is cheaper than indexing)."""
    if list(index) == list(range(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return np.array(index)


def _wrench_slice(m: mujoco.MjModel, force: str, torque: str) -> slice:
    """Where a force sensor and the torque sensor after it sit in ``sensordata``: (6,)."""
    a, b = m.sensor_adr[m.sensor(force).id], m.sensor_adr[m.sensor(torque).id]
    assert b == a + 3, "the scene declares each torque sensor right after its force sensor"
    return slice(int(a), int(a) + 6)


class SimCell:
    """The simulated cell for one configuration. Deterministic for ``cfg.seed``.

    Args:
        cfg: the cell configuration.
        q0: initial joint positions (6,) [rad]; default: above the pick place.
    """

    def __init__(self, cfg: CellConfig | None = None, q0: np.ndarray | None = None) -> None:
        self.cfg = cfg or CellConfig()
        self.model, self.geometry = build(self.cfg)
        self.data = mujoco.MjData(self.model)
        self.bore_contacts = BoreContacts(self.model, self.geometry)
        self.stations = {st.name: st for st in self.geometry.stations}
        #: The other stations' holders: (station, its bore contacts, its sensor's slice).
        self._extra = [
            (
                st,
                BoreContacts(self.model, self.geometry, st.body, st.prefix),
                _wrench_slice(self.model, f"{st.prefix}holder_force", f"{st.prefix}holder_torque"),
            )
            for st in self.geometry.stations[1:]
        ]
        self.dt = float(self.model.opt.timestep)
        self._rng = np.random.default_rng(self.cfg.seed)
        self._holder_block: list[list[float]] = []  # noise rows drawn ahead (see rng)
        self._holder_row = 0  # the next unused row of the block
        # the generator's state before the block
        self._holder_block_state: Mapping[str, Any] | None = None
        m = self.model
        self._jnt_qpos = _span([m.jnt_qposadr[m.joint(n).id] for n in ur5e.JOINT_NAMES])
        self._jnt_dof = _span([m.jnt_dofadr[m.joint(n).id] for n in ur5e.JOINT_NAMES])
        self._part_qpos = m.jnt_qposadr[m.joint("part_free").id]
        self._part_body = m.body("part").id
        self._part_geom = m.geom("part").id
        self._cup_body = m.body("cup").id
        self._hand_mocap = m.body_mocapid[m.body("hand").id]
        self._eq_suction = m.equality("suction").id
        self._eq_hand = m.equality("hand_grip").id
        self._hand_solref: np.ndarray | None = None
        self._site_lip = m.site("cup_lip").id
        self._site_top = m.site("part_top").id
        self._site_tcp = m.site("tcp").id
        self._site_flange = m.site("flange").id
        self._cup_geoms = np.nonzero(m.geom_bodyid == self._cup_body)[0]
        self._cup_contype = m.geom_contype[self._cup_geoms].copy()
        self._cup_conaffinity = m.geom_conaffinity[self._cup_geoms].copy()
        self._s_wrist = _wrench_slice(m, "wrist_force", "wrist_torque")
        self._s_holder = _wrench_slice(m, "holder_force", "holder_torque")
        self.suction_cmd = False
        self.sealed = False
        self.seal_lost_reason = ""
        self._seal_checks = 0
        self._seal_tilt = np.radians(self.cfg.cup.seal_tilt_deg)  # [rad]
        self.demonstrator: Demonstrator | None = None
        self._marker_hidden_by_hand = False
        self._holder_lp = LowPass(FT_CUTOFF_HZ, self.dt, 6)
        self._holder_bias = [0.0] * 6  # the holder's own weight, tared at the reset
        self._holder_noise = self.cfg.ft.holder_noise_n * np.array([1, 1, 1, 0.01, 0.01, 0.01])
        self._holder_noisy = self.cfg.ft.holder_noise_n > 0
        # another station's noise is drawn from the same stream in the same period: rows
        # drawn ahead would interleave differently, so only a one-holder cell draws blocks
        self._holder_blocks = self._holder_noisy and not self._extra
        self._holder_filtered = [0.0] * 6
        self.max_holder_force = 0.0
        k = len(self._extra)
        self._extra_lp = LowPass(FT_CUTOFF_HZ, self.dt, 6 * k) if k else None
        self._extra_bias = np.zeros(6 * k)
        self._extra_filtered = np.zeros(6 * k)
        self._max_primary = 0.0  # the first station's, kept apart from max_holder_force
        self._max_extra = {st.name: 0.0 for st in self.geometry.stations[1:]}
        self.time = 0.0
        self.reset(q0)

    # --- set-up ---------------------------------------------------------------------------
    def default_q0(self) -> np.ndarray:
        """A configuration with the TCP 15 cm above the part at the pick place, tool down."""
        from tendtree.skills.kinematics import Kinematics

        kin = Kinematics(self.geometry.flange_T_tcp)
        target = self.geometry.base_T_part_pick @ self.part_T_grasp @ make_T(p=[0.0, 0.0, -0.15])
        try:
            return kin.ik(target, ur5e.HOME_Q)
        except KinematicsError:
            # far round from home the solver may leave the joint range: start it turned toward
            # the part about the base axis
            home = kin.fk(ur5e.HOME_Q)[:2, 3]
            turn = math.atan2(target[1, 3], target[0, 3]) - math.atan2(home[1], home[0])
            seed = ur5e.HOME_Q.copy()
            seed[0] += (turn + math.pi) % (2 * math.pi) - math.pi
            return kin.ik(target, seed)

    def reset(self, q0: np.ndarray | None = None) -> None:
        """Put robot, part and hand back to the start; clear sensors and the seal."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        q0 = self.default_q0() if q0 is None else np.asarray(q0, float)
        d.qpos[self._jnt_qpos] = q0
        d.ctrl[:] = q0
        pick = self.geometry.base_T_part_pick
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, pick[:3, :3].reshape(-1))
        d.qpos[self._part_qpos : self._part_qpos + 3] = pick[:3, 3] + np.array([0, 0, 1e-4])
        d.qpos[self._part_qpos + 3 : self._part_qpos + 7] = quat
        d.mocap_pos[self._hand_mocap] = pick[:3, 3]
        self._show_hand(False)
        d.eq_active[self._eq_suction] = 0
        d.eq_active[self._eq_hand] = 0
        self._cup_touches_part(True)
        self.suction_cmd = False
        self.sealed = False
        self.demonstrator = None
        if self._marker_hidden_by_hand:
            self._marker_hidden_by_hand = False
            self.set_marker_visible(True)
        self.time = 0.0
        self.bore_contacts.reset()
        for _, contacts, _ in self._extra:
            contacts.reset()
        mujoco.mj_forward(m, d)
        # let the part settle on the table, robot held by its servo
        for _ in range(50):
            mujoco.mj_step(m, d)
        self.time = 0.0
        self._holder_bias = self._holder_raw().tolist()  # tare: the holder's own weight
        self._holder_lp.reset(np.zeros(6))
        self._holder_filtered = [0.0] * 6
        self.max_holder_force = 0.0
        if self._extra_lp is not None:
            self._extra_bias = self._extra_raw()
            self._extra_lp.reset(np.zeros(len(self._extra_bias)))
            self._extra_filtered[:] = 0.0
        self.reset_station_forces()

    # --- stepping -------------------------------------------------------------------------
    def step(self) -> None:
        """Advance physics by one period and update the cell's own processes."""
        m, d = self.model, self.data
        if self.demonstrator is not None:
            T = self.demonstrator.advance(self.time + self.dt)
            hidden = self.demonstrator.occluded(self.time + self.dt)
            if hidden != self._marker_hidden_by_hand:
                self._marker_hidden_by_hand = hidden
                self.set_marker_visible(not hidden)
            d.mocap_pos[self._hand_mocap] = T[:3, 3]
            q = np.zeros(4)
            mujoco.mju_mat2Quat(q, T[:3, :3].reshape(-1))
            d.mocap_quat[self._hand_mocap] = q
        self.bore_contacts.update(d)
        for _, contacts, _ in self._extra:
            contacts.update(d)
        mujoco.mj_step(m, d)
        self.time += self.dt
        self._update_seal()
        # on Python floats: the same IEEE operations as the array expressions, without a numpy
        # dispatch per 6-vector (this runs every period)
        raw = self.data.sensordata[self._s_holder].tolist()
        w = list(map(sub, raw, self._holder_bias))  # 6 − 6: map(sub) is half a zip's cost
        if self._holder_blocks:
            if self._holder_row == len(self._holder_block):
                self._draw_holder_block()
            w = list(map(add, w, self._holder_block[self._holder_row]))
            self._holder_row += 1
        elif self._holder_noisy:
            w = list(map(add, w, (self._rng.standard_normal(6) * self._holder_noise).tolist()))
        self._holder_filtered = fw = self._holder_lp.step(w)
        f = math.sqrt(fw[0] * fw[0] + fw[1] * fw[1] + fw[2] * fw[2])  # what np.linalg.norm gives
        if f > self.max_holder_force:
            self.max_holder_force = f
        if f > self._max_primary:
            self._max_primary = f
        if self._extra_lp is not None:
            self._step_extra_holders()

    @property
    def rng(self) -> np.random.Generator:
        """The cell's random stream (holder-sensor noise, the demonstrator's tremor).

        The holder's noise is drawn :data:`HOLDER_NOISE_BLOCK` periods at a time (one numpy
        call instead of one per period); whoever asks for the stream gets it as if every period
        had drawn its own six values: the generator goes back to its state before the block and
        draws only the rows used (numpy's normals of one (k, 6) draw are those of k draws of 6,
        in order), so the stream and every value drawn from it are the per-period ones. Draw
        from it at once: a generator kept across periods would skip the rows drawn ahead.
        """
        self._rewind_holder_block()
        return self._rng

    @rng.setter
    def rng(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._holder_block, self._holder_row, self._holder_block_state = [], 0, None

    def _draw_holder_block(self) -> None:
        self._holder_block_state = self._rng.bit_generator.state
        block = self._rng.standard_normal((HOLDER_NOISE_BLOCK, 6)) * self._holder_noise
        self._holder_block, self._holder_row = block.tolist(), 0

    def _rewind_holder_block(self) -> None:
        if self._holder_block_state is None:
            return
        used = self._holder_row
        if used < len(self._holder_block):
            self._rng.bit_generator.state = self._holder_block_state
            self._rng.standard_normal((used, 6))  # the used rows' draws, discarded
        self._holder_block, self._holder_row, self._holder_block_state = [], 0, None

    @property
    def holder_wrench_filtered(self) -> np.ndarray:
        """The holder-side sensor's wrench, tared and low-passed (6,) [N, N·m] (a new array)."""
        return np.array(self._holder_filtered)

    @property
    def max_station_force(self) -> dict[str, float]:
        """Largest filtered holder-side force of every station since the reset or
        :meth:`reset_station_forces` [N] (a copy)."""
        return {PRIMARY_STATION: self._max_primary, **self._max_extra}

    def reset_station_forces(self) -> None:
        """Start the stations' force maxima again (e.g. at the start of a step)."""
        self._max_primary = 0.0
        self._max_extra = dict.fromkeys(self._max_extra, 0.0)

    def _extra_raw(self) -> np.ndarray:
        return np.concatenate([self.data.sensordata[sl] for _, _, sl in self._extra])

    def _step_extra_holders(self) -> None:
        """The other stations' holder-side sensors: filtered, noisy like the first, maxima."""
        assert self._extra_lp is not None
        w = self._extra_raw() - self._extra_bias
        if self._holder_noisy:
            noise = np.tile(self._holder_noise, len(self._extra))
            w = w + self._rng.standard_normal(len(w)) * noise
        self._extra_filtered = self._extra_lp(w)
        for i, (st, _, _) in enumerate(self._extra):
            f = float(np.linalg.norm(self._extra_filtered[6 * i : 6 * i + 3]))
            if f > self._max_extra[st.name]:
                self._max_extra[st.name] = f

    def _holder_raw(self) -> np.ndarray:
        return self.data.sensordata[self._s_holder].copy()

    def wrist_raw(self) -> np.ndarray:
        """Raw wrist sensor reading (6,) in the flange frame (MuJoCo's sign: child on parent):
        a view of MjData's sensor data, valid until the next step (copy it to keep it)."""
        return self.data.sensordata[self._s_wrist]

    # --- suction --------------------------------------------------------------------------
    def set_suction(self, on: bool) -> None:
        self.suction_cmd = bool(on)
        if not on and self.sealed:
            self._release("suction off")
            self.seal_lost_reason = ""

    def _release(self, reason: str) -> None:
        self.data.eq_active[self._eq_suction] = 0
        self.sealed = False
        self.seal_lost_reason = reason
        self._cup_touches_part(True)

    def _cup_touches_part(self, on: bool) -> None:
        """While sealed the weld alone joins cup and part: their contact would fight it."""
        m = self.model
        if on:
            m.geom_contype[self._cup_geoms] = self._cup_contype
            m.geom_conaffinity[self._cup_geoms] = self._cup_conaffinity
        else:
            m.geom_contype[self._cup_geoms] = 0
            m.geom_conaffinity[self._cup_geoms] = ENV | FAR_FROM_PART  # the environment only

    def _lip_vs_top(self) -> tuple[float, float, float]:
        """(axial gap [m], lateral offset [m], tilt [rad]) of the cup lip against the part's top."""
        # on floats: a dozen numpy calls on 3-vectors cost more than the arithmetic (every period)
        d = self.data
        n = d.site_xmat[self._site_top, 2::3].tolist()  # z axes: column 2 of the row-major 3x3
        dp = (d.site_xpos[self._site_lip] - d.site_xpos[self._site_top]).tolist()
        gap = dp[0] * n[0] + dp[1] * n[1] + dp[2] * n[2]
        lateral = math.hypot(dp[0] - gap * n[0], dp[1] - gap * n[1], dp[2] - gap * n[2])
        return gap, lateral, self._cup_tilt(n)

    def _cup_tilt(self, n: list[float] | None = None) -> float:
        """Angle between the cup's axis and the part top's normal ``n`` (read when None) [rad]."""
        d = self.data
        zl = d.site_xmat[self._site_lip, 2::3].tolist()
        if n is None:
            n = d.site_xmat[self._site_top, 2::3].tolist()
        cos_tilt = -(zl[0] * n[0] + zl[1] * n[1] + zl[2] * n[2])
        return math.acos(min(max(cos_tilt, -1.0), 1.0))

    def _update_seal(self) -> None:
        if not self.suction_cmd:
            return
        if not self.sealed:
            gap, lateral, tilt = self._lip_vs_top()
            if abs(gap) < _SEAL_GAP and lateral < _SEAL_LATERAL and tilt < self._seal_tilt:
                self._engage(gap)
            return
        tilt = self._cup_tilt()  # sealed, only the tilt can break the seal every period
        if tilt > self._seal_tilt:
            self._release(f"seal broke: cup tilted {np.degrees(tilt):.1f} deg on the part")
            return
        self._seal_checks += 1
        if self._seal_checks % 5:
            return  # the pull-off force is read every 10 ms (reading it costs a scan of all rows)
        pull = self._suction_pull()
        if pull > self.cfg.cup.seal_force_n:
            self._release(f"seal broke: pull-off force {pull:.1f} N")

    def _engage(self, gap: float) -> None:
        m, d = self.model, self.data
        # weld at the current relative pose, face flush with the lip (the vacuum pulls it there)
        T_cup = make_T(d.xmat[self._cup_body].reshape(3, 3), d.xpos[self._cup_body])
        T_part = make_T(d.xmat[self._part_body].reshape(3, 3), d.xpos[self._part_body])
        T_part[:3, 3] += gap * T_part[:3, 2]
        rel = inv_T(T_cup) @ T_part
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, rel[:3, :3].reshape(-1))
        # weld data: anchor (3), relpose pos (3), relpose quat (4), torquescale (1)
        m.eq_data[self._eq_suction, 0:3] = 0.0
        m.eq_data[self._eq_suction, 3:6] = rel[:3, 3]
        m.eq_data[self._eq_suction, 6:10] = q
        m.eq_data[self._eq_suction, 10] = 1.0
        d.eq_active[self._eq_suction] = 1
        self._cup_touches_part(False)
        self.sealed = True
        self.seal_lost_reason = ""

    def _suction_pull(self) -> float:
        """Force of the suction weld pulling the part along the cup axis [N] (0 when pushing)."""
        d = self.data
        # equality rows come first in efc (MuJoCo's order), the weld's three translational first
        ids = d.efc_id[: d.ne].tolist()
        if self._eq_suction not in ids:
            return 0.0
        k = ids.index(self._eq_suction)
        fx, fy, fz = d.efc_force[k : k + 3].tolist()  # weld force, world frame, on body1
        ax, ay, az = d.xmat[self._cup_body, 2::3].tolist()
        return max(0.0, fx * ax + fy * ay + fz * az)

    # --- the demonstrator -----------------------------------------------------------------
    def start_demonstration(self, goal_part: np.ndarray | None = None) -> Demonstrator:
        """The hand takes the part where it lies and carries it into the holder (true pose).

        Via points: lift 12 cm, over the box, 1 cm above the bore, seated 0.2 mm above the floor.
        """
        g = self.geometry
        d = self.data
        T_part = self.part_pose()
        seated = self.seated_part_pose() if goal_part is None else goal_part
        over = seated[:3, 3] + np.array(
            [0.0, 0.0, self.cfg.holder.box_height_mm / 1e3 + 0.06 - g.holder_top_z]
        )
        above = seated[:3, 3] + np.array([0.0, 0.0, g.bore_depth + 0.012])
        lift = T_part[:3, 3] + np.array([0.0, 0.0, 0.12])
        lift_hi = np.array([lift[0], lift[1], max(lift[2], over[2])])
        via = np.array(
            [T_part[:3, 3], lift_hi, over, above, seated[:3, 3] + np.array([0, 0, 2e-4])]
        )
        yaw0 = float(np.arctan2(T_part[1, 0], T_part[0, 0]))
        yaw1 = float(np.arctan2(seated[1, 0], seated[0, 0]))
        yaws = np.array([yaw0, yaw0, yaw1, yaw1, yaw1])
        demo = Demonstrator(self.cfg.demonstrator, via, yaws, self.time, self.rng, careful_last=1)
        # grip the part where it is: mocap at the part, weld at identity relative pose
        self.model.eq_data[self._eq_hand, 3:6] = 0.0
        self.model.eq_data[self._eq_hand, 6:10] = np.array([1.0, 0, 0, 0])
        d.mocap_pos[self._hand_mocap] = T_part[:3, 3]
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, T_part[:3, :3].reshape(-1))
        d.mocap_quat[self._hand_mocap] = q
        d.eq_active[self._eq_hand] = 1
        self._show_hand(True)
        self.demonstrator = demo
        return demo

    def put_part(self, base_T_part: np.ndarray) -> None:
        """Set the part down at ``base_T_part`` (bottom centre, z along its axis), at rest: a
        test's or a bench's starting state (the cup must not hold it)."""
        if self.sealed:
            raise ConfigError("put_part: the cup holds the part; release it first")
        T = np.asarray(base_T_part, float)
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, T[:3, :3].reshape(-1))
        adr = self._part_qpos
        self.data.qpos[adr : adr + 3] = T[:3, 3]
        self.data.qpos[adr + 3 : adr + 7] = q
        dof = self.model.jnt_dofadr[self.model.joint("part_free").id]
        self.data.qvel[dof : dof + 6] = 0.0
        self.bore_contacts.reset()
        for _, contacts, _ in self._extra:
            contacts.reset()
        mujoco.mj_forward(self.model, self.data)

    def clamp_part(self, on: bool = True) -> None:
        """A clamp (the demonstrator's hand, invisible) holds the part where it is now: it
        cannot be pulled away (a seized part); ``on=False`` lets go."""
        d = self.data
        if on:
            T = self.part_pose()
            self.model.eq_data[self._eq_hand, 3:6] = 0.0
            self.model.eq_data[self._eq_hand, 6:10] = np.array([1.0, 0, 0, 0])
            d.mocap_pos[self._hand_mocap] = T[:3, 3]
            q = np.zeros(4)
            mujoco.mju_mat2Quat(q, T[:3, :3].reshape(-1))
            d.mocap_quat[self._hand_mocap] = q
            if self._hand_solref is None:
                self._hand_solref = self.model.eq_solref[self._eq_hand].copy()
            self.model.eq_solref[self._eq_hand] = (0.004, 1.0)  # as stiff as the contacts
        elif self._hand_solref is not None:
            self.model.eq_solref[self._eq_hand] = self._hand_solref
        d.eq_active[self._eq_hand] = 1 if on else 0

    def end_demonstration(self) -> None:
        """The hand lets go of the part."""
        self.data.eq_active[self._eq_hand] = 0
        self._show_hand(False)
        self.demonstrator = None
        if self._marker_hidden_by_hand:
            self._marker_hidden_by_hand = False
            self.set_marker_visible(True)

    def _show_hand(self, visible: bool) -> None:
        self.model.geom_rgba[self.model.geom("hand").id, 3] = 1.0 if visible else 0.0

    def set_marker_visible(self, visible: bool) -> None:
        """Show or hide the part's marker (an occlusion in the camera's view)."""
        g = self.model.geom("marker").id
        self.model.geom_rgba[g, 3] = 1.0 if visible else 0.0

    # --- ground truth ---------------------------------------------------------------------
    def part_pose(self) -> np.ndarray:
        """True base_T_part (4, 4): bottom centre, z along the part's axis."""
        d = self.data
        return make_T(d.xmat[self._part_body].reshape(3, 3).copy(), d.xpos[self._part_body].copy())

    def station(self, name: str | None = None) -> Station:
        """The station called ``name`` (default: the first, the ``[holder]``)."""
        if name is None:
            return self.geometry.stations[0]
        try:
            return self.stations[name]
        except KeyError:
            raise ConfigError(
                f"the cell has no station {name!r} (stations: {', '.join(self.stations)})"
            ) from None

    def seated_part_pose(self, station: str | None = None) -> np.ndarray:
        """True pose of a fully seated part (bottom on the bore floor, on the bore axis) in
        ``station`` (default: the first)."""
        return self.station(station).seated_part_pose()

    @property
    def part_T_grasp(self) -> np.ndarray:
        """TCP pose on the part for a centred grasp: on the top face, tool z into the part."""
        return make_T(rot_x(np.pi), [0.0, 0.0, self.geometry.part_height])

    def grasp_pose_true(self) -> np.ndarray:
        """base_T_tcp of a centred grasp of the part where it is now."""
        return self.part_pose() @ self.part_T_grasp

    def grasp_pose_taught(self) -> np.ndarray:
        """The user's grasp-pose definition (DGP): the true grasp plus the human error
        (``pick.grasp_error_mm``, drawn once per cell from its seed)."""
        err = np.random.default_rng(self.cfg.seed + 7919).normal(
            0.0, self.cfg.pick.grasp_error_mm * 1e-3, 2
        )
        return self.grasp_pose_true() @ make_T(p=[err[0], err[1], 0.0])

    def seated_depth(self, station: str | None = None) -> float:
        """How deep the part's bottom is below the holder's top face [m] (negative: above) of
        ``station`` (default: the first)."""
        st = self.station(station)
        p = inv_T(st.base_T_true) @ np.append(self.part_pose()[:3, 3], 1.0)
        return float(st.top_z - p[2])

    def part_offset_from_bore(self, station: str | None = None) -> float:
        """Horizontal distance of the part's bottom centre from the bore axis of ``station``
        [m] (default: the first)."""
        p = inv_T(self.station(station).base_T_true) @ np.append(self.part_pose()[:3, 3], 1.0)
        return float(np.hypot(p[0], p[1]))

    def holder_force(self, station: str | None = None) -> float:
        """Magnitude of the filtered holder-side contact force [N] (the paper's ATI Axia80) of
        ``station`` (default: the first)."""
        if station is None or station == PRIMARY_STATION:
            return float(np.linalg.norm(self._holder_filtered[:3]))
        self.station(station)  # a clear error for an unknown name
        i = [st.name for st, _, _ in self._extra].index(station)
        return float(np.linalg.norm(self._extra_filtered[6 * i : 6 * i + 3]))

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._jnt_qpos].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._jnt_dof].copy()

    def site_pose(self, site_id: int) -> np.ndarray:
        d = self.data
        return make_T(d.site_xmat[site_id].reshape(3, 3), d.site_xpos[site_id])  # copies both

    def robot_contact_force(self) -> float:
        """Total normal force of all contacts on the robot's links and tool [N] (ground truth)."""
        m, d = self.model, self.data
        if d.ncon == 0:
            return 0.0
        geoms = d.contact.geom  # (ncon, 2), read at once: a contact's wrapper costs a microsecond
        robot = (m.geom_contype[geoms] & ROBOT).any(axis=1)
        robot |= (m.geom_bodyid[geoms] == self._cup_body).any(axis=1)  # the sealed cup too
        total = 0.0
        f = np.zeros(6)
        for i in np.flatnonzero(robot).tolist():
            mujoco.mj_contactForce(m, d, i, f)
            total += abs(f[0])
        return total

    def penetration(self) -> float:
        """Deepest penetration of any contact of the part (holder, table, cup) [m] (0 when none)."""
        d = self.data
        if d.ncon == 0:
            return 0.0
        part = (d.contact.geom == self._part_geom).any(axis=1)
        return max(0.0, -float(d.contact.dist[part].min())) if part.any() else 0.0
