"""A Gymnasium environment of one RRRL search in the simulated cell (training and evaluation).

An episode: the robot holds the part ``pre_insert_clearance_m`` above the holder, displaced by
δP from the bore axis; it believes the bore is right below (the taught DFP is off by δP). Each
``step(a)`` is one 100 ms decision of :class:`~tendtree.skills.rrrl.insertion.RRRLInsertion`
under the α guard; the observation is the raw RRRL state of ``rrrl.state_layout`` (the 6-D
wrench at the TCP [N, N·m], then e.g. the TCP's lateral displacement since the search's start
[m]), exactly what the controller computes on any robot (the trainer's normaliser scales
it). The reward is eq. (9) against the *true* seated pose (ground truth,
known here only): ``1 − k/k_max`` on success, else ``−‖CP − DFP_true‖`` in mm (scaled by
``failure_reward_scale`` at a failed end: the seal lost or a robot fault).

δP is emulated by displacing the believed DFP rather than the holder: the relative geometry is
the same and the model is compiled once. Resets are fast: the state after the grasp and the
carry over the bore (MuJoCo data, the cell's and the robot's own state) is captured once per
env and restored with ``mj_copyData``; only the final 2-4 mm lateral move is simulated anew.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from tendtree.sim.bore_contacts import BoreContacts
from tendtree.sim.cell import SimCell
from tendtree.sim.config import BaseErrorConfig, CellConfig
from tendtree.sim.population import apply_values, draw_values, ranges_summary
from tendtree.sim.scenarios import carry_above_holder, grasp_part, true_dfp
from tendtree.sim.scene import CellGeometry
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills.config_io import Config, field
from tendtree.skills.errors import ConfigError
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.robot import CameraIntrinsics, Fault
from tendtree.skills.rrrl.actions import reward as eq9_reward
from tendtree.skills.rrrl.insertion import Decision, RRRLConfig, RRRLInsertion
from tendtree.skills.scripted import move_tcp_linear

#: The paper's execution "uncertainty" group: δP in [2, 4] mm in a random direction [mm].
UNCERTAINTY_MM = (2.0, 4.0)
#: The "perfect" group: no displacement [mm].
PERFECT_MM = (0.0, 0.0)


@dataclass(frozen=True)
class InsertionEnvConfig(Config):
    """Parameters of the environment (the cell and the RRRL search are separate configs)."""

    offset_mm: tuple[float, float] = field(
        UNCERTAINTY_MM,
        "range of |δP|, drawn uniformly, in a uniform random direction [mm] (low <= high)",
        unit="mm",
        bounds=(0.0, 10.0),
    )
    pre_insert_clearance_m: float = field(
        0.003,
        "gap between the part's bottom and the holder's top at the start [m]",
        unit="m",
        bounds=(0.0005, 0.02),
    )
    offset_move_s: float = field(
        0.3, "duration of the move from the bore axis to δP [s]", unit="s", bounds=(0.05, 5.0)
    )
    settle_s: float = field(
        0.2,
        "hold before the search starts (the part stops swinging) [s]",
        unit="s",
        bounds=(0.0, 5.0),
    )
    randomise: bool = field(
        False,
        "domain randomisation: draw a new cell from the population ranges "
        "(tendtree.sim.population.RANGES) every cell_every episodes, from the env's seeded "
        "stream; the given cell supplies every key the ranges leave alone",
    )
    cell_every: int = field(
        10,
        "episodes in one drawn cell before the next is drawn (a new cell costs a build, a "
        "grasp and a carry) [episodes]",
        bounds=(1, 100_000),
    )
    failure_reward_scale: float = field(
        5.0,
        "a search that ends in failure (seal lost, robot fault) is charged this many times "
        "eq. (9)'s -|CP - DFP|; any continuation costs at most 1/(1 - gamma) = 2 times the "
        "largest distance (gamma 0.5), so losing the part never pays [1]",
        bounds=(1.0, 100.0),
    )

    def check(self) -> None:
        lo, hi = self.offset_mm
        if hi < lo:
            raise self.error(
                "offset_mm", f"= {list(self.offset_mm)!r}: the high end is below the low"
            )


class _SimState:
    """A snapshot of a SimRobot and its SimCell: MuJoCo data, mutable model fields, and the
    Python-side state of both (filters, tare, force mode, seal, clock).

    Heavy shared objects (model, geometry, kinematics, renderer, config) are referenced, not
    copied: they do not change during an episode. The bore's contact filter holds the model it
    switches, so it is shared too and reset on restore (every piece collides until its next
    update narrows them again: always correct).
    """

    _SHARED = (
        BoreContacts,
        mujoco.MjModel,
        mujoco.MjData,
        mujoco.Renderer,
        SimCell,
        CellConfig,
        CellGeometry,
        Kinematics,
        CameraIntrinsics,
    )
    _MODEL_FIELDS = ("eq_data", "eq_active0", "geom_contype", "geom_conaffinity", "geom_friction")

    def __init__(self, robot: SimRobot) -> None:
        cell = robot.cell
        self.data = mujoco.MjData(cell.model)
        mujoco.mj_copyData(self.data, cell.model, cell.data)
        self.model_fields = {n: getattr(cell.model, n).copy() for n in self._MODEL_FIELDS}
        self.cell_vars = self._plain_vars(cell)
        self.robot_vars = self._plain_vars(robot)

    @classmethod
    def _plain_vars(cls, obj: object) -> dict[str, Any]:
        out = {}
        for name, value in vars(obj).items():
            if isinstance(value, cls._SHARED):
                continue
            out[name] = copy.deepcopy(value)
        return out

    def restore(self, robot: SimRobot) -> None:
        cell = robot.cell
        mujoco.mj_copyData(cell.data, cell.model, self.data)
        for name, value in self.model_fields.items():
            getattr(cell.model, name)[...] = value
        for name, value in self.cell_vars.items():
            setattr(cell, name, copy.deepcopy(value))
        for name, value in self.robot_vars.items():
            setattr(robot, name, copy.deepcopy(value))
        cell.bore_contacts.reset()


class InsertionEnv(gym.Env[np.ndarray, np.int64]):
    """One RRRL insertion search per episode in the simulated cell.

    Observation: ``Box(n)`` float32, :meth:`RRRLInsertion.state` of ``rrrl.state_layout``: the
    wrench ``[Fx, Fy, Fz, Mx, My, Mz]`` at the TCP in the TCP frame [N, N·m] (n = 6), then for
    ``'wrench+lateral'`` the TCP's displacement since the search's start in the hole plane [m].
    Action: ``Discrete(n)`` of ``rrrl.action_set`` (4 for the paper's set).
    ``info`` of every step: ``alpha``, ``success``, ``k``, ``depth_m`` (controller's TCP-based
    estimate), ``true_depth_m`` (part bottom below the holder's top), ``lateral_error_m`` (to
    the taught DFP), ``true_error_m`` (part to bore axis), ``holder_force_n`` (holder-side
    force now), ``max_holder_force_n`` (episode maximum), ``reason`` (why it ended, '' if not).
    Episodes end with ``terminated`` on success, robot fault or seal loss, ``truncated`` at
    ``k_max`` decisions.

    Args:
        cell: the simulated cell's configuration; ``base_error`` is ignored (δP is drawn here).
        rrrl: the RRRL search parameters (action set, amplitude, D, k_max, force mode).
        env: the environment's own parameters (δP range, start pose).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        cell: CellConfig | None = None,
        rrrl: RRRLConfig | None = None,
        env: InsertionEnvConfig | None = None,
    ) -> None:
        super().__init__()
        cfg = cell if cell is not None else CellConfig()
        self.cell_config = cfg.replace(base_error=BaseErrorConfig())
        self.base_cell_config = self.cell_config  # what a drawn cell leaves alone
        self.episodes = 0  # episodes started (counts the drawn cells' turns)
        self.cells_drawn = 0
        self.rrrl = rrrl if rrrl is not None else RRRLConfig()
        self.rrrl.check_training_length("the insertion env")
        self.env_config = env if env is not None else InsertionEnvConfig()
        self.k_max = self.rrrl.k_max
        n = self.rrrl.actions.n_actions
        self.action_space = gym.spaces.Discrete(n)
        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, shape=(self.rrrl.state_size,), dtype=np.float32
        )
        self.robot: SimRobot | None = None
        self._snapshot: _SimState | None = None
        self._above: np.ndarray | None = None  # TCP above the bore axis, at the start height
        self._true_dfp = np.eye(4)
        self._holder_R = np.eye(3)
        self.base_T_dfp = np.eye(4)  # the believed (taught) DFP of the current episode
        self.base_T_pre_insert = np.eye(4)
        self.base_T_task = np.eye(4)  # the search's task frame: the TCP at its start
        self.offset_m = np.zeros(2)  # δP of the current episode, holder plane [m]
        self.controller: RRRLInsertion | None = None
        self.decisions: list[Decision] = []
        self.reset_time_s = 0.0  # wall time of the last reset (reporting only) [s]
        self.build_time_s = 0.0  # wall time of the cell build, grasp and carry [s]
        self._done = True

    # --- set-up ----------------------------------------------------------------------------
    def _build(self) -> None:
        t0 = time.perf_counter()
        robot = SimRobot(SimCell(self.cell_config))
        part_T_tcp = grasp_part(robot)
        self._above = carry_above_holder(
            robot, part_T_tcp, (0.0, 0.0), self.env_config.pre_insert_clearance_m
        )
        self._true_dfp = true_dfp(robot, part_T_tcp)
        self._holder_R = robot.cell.geometry.base_T_holder_true[:3, :3].copy()
        self._snapshot = _SimState(robot)
        self.robot = robot
        self.build_time_s = time.perf_counter() - t0

    def _draw_cell(self) -> None:
        """Replace the cell by one drawn from the population ranges (built at first use)."""
        values = draw_values(self.np_random)
        seed = int(self.np_random.integers(0, 2**31 - 1))
        self.cell_config = apply_values(self.base_cell_config, values, seed)
        if self.robot is not None:
            self.robot.close()
        self.robot = None
        self._snapshot = None
        self.cells_drawn += 1

    def _draw_offset(self, options: dict[str, Any] | None) -> np.ndarray:
        if options and "offset_m" in options:
            off = np.asarray(options["offset_m"], dtype=np.float64)
            if off.shape != (2,) or not np.all(np.isfinite(off)) or np.linalg.norm(off) > 0.01:
                raise ConfigError(f"options['offset_m'] must be (2,) finite, <= 10 mm; got {off}")
            return off
        lo, hi = self.env_config.offset_mm
        r = self.np_random.uniform(lo, hi) * 1e-3
        angle = self.np_random.uniform(-math.pi, math.pi)
        return np.array([r * math.cos(angle), r * math.sin(angle)])

    # --- gymnasium API ---------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: restore the hovering part, move it to δP, start the search.

        Args:
            seed: seeds the env's RNG (δP and sensor noise) as in gymnasium.
            options: ``{"offset_m": (dx, dy)}`` forces δP in the holder plane [m].
        """
        super().reset(seed=seed)
        t0 = time.perf_counter()
        if self.env_config.randomise and self.episodes % self.env_config.cell_every == 0:
            self._draw_cell()
        self.episodes += 1
        if self.robot is None:
            self._build()
        robot = self.robot
        assert robot is not None and self._snapshot is not None and self._above is not None
        self._snapshot.restore(robot)
        # fresh sensor noise for this episode, drawn from the env's seeded stream
        noise_seeds = self.np_random.integers(0, 2**63 - 1, size=2)
        robot._rng = np.random.default_rng(int(noise_seeds[0]))
        robot.cell.rng = np.random.default_rng(int(noise_seeds[1]))

        self.offset_m = self._draw_offset(options)
        shift = self._holder_R @ np.r_[self.offset_m, 0.0]
        start = self._above.copy()
        start[:3, 3] += shift
        move_tcp_linear(robot, start, self.env_config.offset_move_s, self.env_config.settle_s)
        self.base_T_pre_insert = start
        self.base_T_dfp = self._true_dfp.copy()
        self.base_T_dfp[:3, 3] += shift  # the robot believes the bore is right below it

        robot.cell.max_holder_force = 0.0
        self.controller = RRRLInsertion(self.rrrl, self.base_T_dfp)
        self.base_T_task = robot.tcp_pose()  # what start() takes as the force-mode task frame
        self.controller.start(robot)
        while self.controller.approaching:  # the approach to contact, part of every search
            self.controller.control(robot)
            if self.controller.approaching:
                robot.sync()
        self.decisions = []
        self._done = False
        obs = self._observe()
        self.reset_time_s = time.perf_counter() - t0
        return obs, self._info(alpha=1, success=False, reason="")

    def step(
        self, action: int | np.integer
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One decision: 100 ms of the RL action (α = 1) or of π_H (α = 0)."""
        if self._done or self.controller is None or self.robot is None:
            raise ConfigError("step() called on a finished episode; call reset() first")
        a = int(action)
        if not self.action_space.contains(a):
            raise ConfigError(f"action {action!r} is not in {self.action_space}")
        robot, ctrl = self.robot, self.controller
        decision = ctrl.decide(robot, a)
        self.decisions.append(decision)
        success, reason = False, ""
        n = max(1, int(round(self.rrrl.decision_period_s / robot.period)))
        for _ in range(n):
            ctrl.control(robot)
            robot.sync()
            if ctrl.inserted(robot):
                success, reason = True, "inserted"
                break
            if robot.fault() is not Fault.NONE:
                reason = f"robot fault {robot.fault().value}: {robot.fault_reason()}"
                break
            if not robot.suction_sealed():
                reason = f"seal lost: {robot.cell.seal_lost_reason or 'no vacuum'}"
                break
        terminated = bool(reason)
        truncated = not terminated and ctrl.exhausted
        if truncated:
            reason = f"no insertion after k_max = {self.rrrl.k_max} decisions"
        r = eq9_reward(
            success, ctrl.k, self.rrrl.k_max, robot.tcp_pose()[:3, 3], self._true_dfp[:3, 3]
        )
        if terminated and not success:
            r *= self.env_config.failure_reward_scale
        self._done = terminated or truncated
        if self._done:
            ctrl.stop(robot)
        obs = self._observe()
        return obs, float(r), terminated, truncated, self._info(decision.alpha, success, reason)

    def oracle_action(self) -> int:
        """The action whose lateral force points most nearly from the TCP towards the true
        seated pose, in the search's task frame: a demonstrator that knows the bore's position
        (simulator truth; :mod:`tendtree.sim.oracle_demos`)."""
        if self.robot is None:
            raise ConfigError("oracle_action() needs an episode; call reset() first")
        d = self._true_dfp[:3, 3] - self.robot.tcp_pose()[:3, 3]
        d_task = self.base_T_task[:3, :3].T @ d
        return int(np.argmax(self.rrrl.actions.wrenches[:, :2] @ d_task[:2]))

    # --- helpers ---------------------------------------------------------------------------
    def _observe(self) -> np.ndarray:
        assert self.robot is not None and self.controller is not None
        return self.controller.state(self.robot).astype(np.float32)

    def _info(self, alpha: int, success: bool, reason: str) -> dict[str, Any]:
        robot, ctrl = self.robot, self.controller
        assert robot is not None and ctrl is not None
        T = robot.tcp_pose()
        return {
            "alpha": int(alpha),
            "success": bool(success),
            "k": ctrl.k,
            "depth_m": ctrl.depth_of(T),
            "true_depth_m": robot.cell.seated_depth(),
            "lateral_error_m": float(np.linalg.norm(ctrl.lateral_error(T))),
            "true_error_m": robot.cell.part_offset_from_bore(),
            "holder_force_n": robot.cell.holder_force(),
            "max_holder_force_n": float(robot.cell.max_holder_force),
            "offset_m": self.offset_m.copy(),
            "time_s": robot.time - ctrl._t0,
            "reason": reason,
        }

    def cell_summary(self) -> dict[str, Any]:
        """Plain-data summary of the cell and the δP range (for checkpoints and reports)."""
        c = self.base_cell_config
        out: dict[str, Any] = {
            "clearance_mm": c.hole.clearance_mm,
            "bore_depth_mm": c.hole.depth_mm,
            "hole_chamfer_mm": c.hole.chamfer_mm,
            "part_diameter_mm": c.part.diameter_mm,
            "part_chamfer_mm": c.part.chamfer_mm,
            "cup_axial_stiffness": c.cup.axial_stiffness,
            "cup_bending_stiffness": c.cup.bending_stiffness,
            "hole_friction": c.hole.friction,
            "cup_friction": c.cup.friction,
            "offset_mm": list(self.env_config.offset_mm),
            "pre_insert_clearance_m": self.env_config.pre_insert_clearance_m,
            "cell_seed": c.seed,
        }
        if self.env_config.randomise:
            out["randomised"] = {
                "ranges": ranges_summary(),
                "cell_every": self.env_config.cell_every,
                "cells_drawn": self.cells_drawn,
            }
        return out
