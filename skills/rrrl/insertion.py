"""The RRRL insertion controller: eq. (7)'s switch between π_H and π_θ on any Robot.

One search starts with the robot holding the part above the taught DFP. It first approaches:
force mode pushing ``+Fz`` only, until the part touches (``contact_force_n``); the first state
is then a contact wrench, as in the paper, whose search starts at the taught pose. Then, every
decision period
(100 ms, the paper's 10 Hz state sampling) the controller

1. samples the state, the 6-D wrench at the TCP in the TCP frame (and, with the
   ``'wrench+lateral'`` layout, the TCP's lateral displacement since the start);
2. evaluates the α guard of eq. (8) with CP = the current TCP position and DFP = the taught
   desired final pose;
3. if α = 1, executes the RL action for one period: UR force mode in the task frame fixed at the
   search's start (the TCP frame), selection ``[1, 1, 1, 0, 0, 0]``: forces on x, y, z, torques 0,
   orientation held in position mode so the suction cup's bellows can comply; with a
   ``force_limit_n`` below the action's force, once the measured force at the TCP reaches that
   ceiling the action's force is scaled down to it until the next decision (an execution
   setting, see the field);
4. if α = 0, runs π_H for one period: it leaves force mode and moves the TCP in a straight line
   toward the DFP in the tool plane at ``home_speed_m_s``, holding height and orientation.

Both the training environment (:mod:`tendtree.sim.insertion_env`) and the behaviour-tree leaf
(:mod:`tendtree.behaviours.rrrl_insert`) drive this class, so training and execution run the
same control law. Nothing here blocks: :meth:`RRRLInsertion.control` does one control period.

**The distance in eq. (8).** ``‖CP − DFP‖`` is measured in the DFP's tool plane (perpendicular to
the insertion axis). The search starts ``bore depth + clearance`` (≈ 23 mm) above the DFP and
ends at it; a 3-D distance would put every start pose outside any region that is only about twice
the lateral uncertainty, and the α guard would never let the learned policy act. The axial
coordinate is the insertion progress, measured by :meth:`RRRLInsertion.depth_m`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tendtree.skills.config_io import Config, field
from tendtree.skills.errors import CheckpointError, ConfigError, RobotFaultError, SensorError
from tendtree.skills.robot import Fault, ForceModeCommand, Robot
from tendtree.skills.rrrl.actions import (
    DEFAULT_AMPLITUDE_N,
    DEFAULT_K_MAX,
    ActionSet,
    WrenchNormaliser,
    alpha,
    get_action_set,
)
from tendtree.skills.rrrl.breakers import (
    CycleDetector,
    ExitRotation,
    ExitTabu,
    PushTabu,
    StallRelief,
)
from tendtree.skills.rrrl.state import (
    STATE_LAYOUTS,
    WRENCH,
    WRENCH_LATERAL,
    lateral_displacement,
    layout_size,
)

#: Selection vector of the RL actions: forces on x, y, z of the task frame, orientation held.
SELECTION_FORCE_XYZ = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class RRRLConfig(Config):
    """Everything that defines one RRRL search besides the network weights.

    The fields marked *policy* must equal the values the policy was trained with (they define
    what the network's inputs and outputs mean); :meth:`from_checkpoint` builds a matching config.
    Validated on construction; a bad value raises ConfigError naming the field.
    """

    action_set: str = field("paper_4", "policy: name of the discrete action set (eq. 10).")
    amplitude_n: float = field(
        DEFAULT_AMPLITUDE_N,
        "policy: force on every commanded axis of an action [N].",
        unit="N",
        positive=True,
        bounds=(0.0, 50.0),
    )
    radius_d_m: float = field(
        0.005,
        "policy: radius D of the α-guard region around the taught DFP, in the tool plane [m]. "
        "5 mm covers the 2-4 mm uncertainty with the 1.25 mm capture radius of the bore "
        "(chamfer + half clearance) and is > 2x pi_H's final error (< 0.5 mm, measured).",
        unit="m",
        positive=True,
        bounds=(0.0, 1.0),
    )
    k_max: int = field(
        DEFAULT_K_MAX, "policy: maximum decisions of one search (paper: 50).", positive=True
    )
    max_decisions: int = field(
        0,
        "execution: decisions one search may take, never fewer than k_max (0 = k_max, the "
        "trained search length, the law of training and of eq. 9's reward: a policy trained "
        "with a longer k_max keeps its length); more gives the policy and the limit-cycle "
        "breakers a longer search at execution (the RRRL leaf sets one, "
        "tendtree.behaviours.rrrl_insert). Not a policy field.",
        bounds=(0, 1000),
    )
    force_scale_n: float = field(
        10.0, "policy: state normalisation of the forces [N].", unit="N", positive=True
    )
    torque_scale_nm: float = field(
        0.05, "policy: state normalisation of the torques [N·m].", unit="N·m", positive=True
    )
    state_clip: float = field(
        5.0, "policy: bound of each normalised state channel [1].", positive=True
    )
    state_layout: str = field(
        WRENCH,
        "policy: what the network's input holds (tendtree.skills.rrrl.state): 'wrench' (the "
        "paper's 6-D wrench) or 'wrench+lateral' (plus the TCP's lateral displacement since "
        "the search's start in the hole frame, scaled by D).",
        choices=tuple(STATE_LAYOUTS),
    )
    force_limit_n: float = field(
        50.0,
        "execution: contact-force ceiling. Once the measured force at the TCP reaches it, the "
        "action's commanded force (Fx, Fy, Fz) is scaled down along its own direction to this "
        "norm until the decision ends, so force mode stops pressing harder [N]. Not a policy "
        "field. The default, 50 N, is never reached by the paper's 10 N actions: the law the "
        "shipped policy was trained with; the RRRL leaf sets a lower one "
        "(tendtree.behaviours.rrrl_insert).",
        unit="N",
        positive=True,
        bounds=(0.0, 100.0),
    )
    stall_window: int = field(
        0,
        "execution: stall relief (tendtree.skills.rrrl.breakers): decisions over which a stall "
        "is judged, 0 (off: the law the policies were trained with; the RRRL leaf turns it "
        "on) or >= 2.",
        bounds=(0, 50),
    )
    stall_move_m: float = field(
        0.0005,
        "execution: a stall moved less than this laterally and in depth over stall_window "
        "decisions [m].",
        unit="m",
        positive=True,
        bounds=(0.0, 0.01),
    )
    relief_fraction: float = field(
        0.3,
        "execution: factor of the action's lateral force while a stall is relieved [1].",
        bounds=(0.0, 1.0),
    )
    relief_decisions: int = field(
        3, "execution: decisions each stall relief lasts.", positive=True, bounds=(1, 50)
    )
    push_reliefs: int = field(
        0,
        "execution: push tabu (tendtree.skills.rrrl.breakers): once stall relief has been "
        "judged this many times in a row without a move while the RL action stayed the same, "
        "that action is barred for tabu_decisions decisions (the next-best Q-value's instead; "
        "needs the Q-values and stall relief on); 0 turns it off.",
        bounds=(0, 50),
    )
    tabu_decisions: int = field(
        0,
        "execution: exit tabu (tendtree.skills.rrrl.breakers): the RL action that left the "
        "region is not taken until this many decisions after pi_H's last one, that decision "
        "included (the next-best Q-value's instead; needs the Q-values, see "
        "RRRLInsertion.decide); 0 turns it off.",
        bounds=(0, 50),
    )
    cycle_period: int = field(
        0,
        "execution: cycle tabu (tendtree.skills.rrrl.breakers): the longest period of a "
        "repeating pattern of RL actions that is broken, 0 (off: the law the policies were "
        "trained with; the RRRL leaf turns it on) or >= 2.",
        bounds=(0, 8),
    )
    cycle_decisions: int = field(
        4,
        "execution: decisions for which a broken pattern's actions are barred (the "
        "next-best Q-value's instead; needs the Q-values, see RRRLInsertion.decide).",
        positive=True,
        bounds=(1, 50),
    )
    exit_rotation: bool = field(
        False,
        "execution: exit rotation (tendtree.skills.rrrl.breakers): each exit from the region "
        "turns the policy's view of the task frame by a quarter turn (RRRLInsertion.q_values); "
        "False turns it off.",
    )
    decision_period_s: float = field(
        0.1, "time each decision is held (10 Hz sampling) [s].", unit="s", positive=True
    )
    bore_depth_m: float = field(
        0.020, "depth of the bore below its mouth [m].", unit="m", positive=True
    )
    success_fraction: float = field(
        0.8,
        "success once the TCP is this fraction of the bore depth past the mouth [1].",
        bounds=(0.05, 1.0),
    )
    lateral_speed_m_s: float = field(
        0.01,
        "force-mode speed limit of the compliant x and y axes [m/s].",
        unit="m/s",
        positive=True,
        bounds=(0.0, 0.25),
    )
    axial_speed_m_s: float = field(
        0.02,
        "force-mode speed limit of the compliant z axis [m/s] (contact at <= 20 mm/s).",
        unit="m/s",
        positive=True,
        bounds=(0.0, 0.25),
    )
    rot_deviation_rad: float = field(
        0.1,
        "force-mode deviation limit of the held rotations [rad] (protective stop beyond).",
        unit="rad",
        positive=True,
    )
    damping: float = field(
        0.025, "force-mode damping in [0, 1] (set explicitly, as UR needs).", bounds=(0.0, 1.0)
    )
    gain_scaling: float = field(0.5, "force-mode gain scaling in [0, 2].", bounds=(0.0, 2.0))
    home_speed_m_s: float = field(
        0.02,
        "pi_H: lateral speed toward the taught DFP [m/s].",
        unit="m/s",
        positive=True,
        bounds=(0.0, 0.25),
    )
    home_return_m: float = field(
        0.0,
        "execution: once pi_H has taken over, it goes on until the TCP is this close to the "
        "DFP's axis in the tool plane (not only back inside D), so the policy starts again "
        "from the taught pose. 0: pi_H only while outside D (eq. 8, the trained law) [m].",
        unit="m",
        bounds=(0.0, 0.05),
    )
    contact_force_n: float = field(
        3.0,
        "approach: push +Fz only until the measured Fz reaches this, then decide [N]; before "
        "contact the wrench carries no information and lateral actions only drift the part.",
        unit="N",
        positive=True,
    )
    approach_timeout_s: float = field(
        1.0, "approach: start deciding after this at most [s].", unit="s", positive=True
    )

    def check(self) -> None:
        get_action_set(self.action_set)  # ConfigError names the known sets
        if self.stall_window == 1:
            # a stall is judged against the poses window and window - 1 decisions ago: with a
            # window of 1 the latter is the current pose, so every decision would be relieved
            raise self.error("stall_window", "must be 0 (off) or >= 2, got 1")
        if self.cycle_period == 1:
            # a period of 1 is one action repeated: a push, not a dither (stall relief's case)
            raise self.error("cycle_period", "must be 0 (off) or >= 2, got 1")

    @property
    def decision_budget(self) -> int:
        """Decisions one search may take: :attr:`max_decisions`, but never fewer than
        :attr:`k_max` (so 0 gives k_max)."""
        return max(self.max_decisions, self.k_max)

    def check_training_length(self, user: str) -> None:
        """Raise ConfigError if the search is longer than k_max: training (``user``) scores a
        search by eq. (9)'s ``1 - k/k_max``, so its episodes are k_max decisions long."""
        if self.decision_budget != self.k_max:
            raise self.error(
                "max_decisions",
                f"{user} runs searches of k_max = {self.k_max} decisions (eq. 9's reward); "
                f"max_decisions = {self.max_decisions} is an execution setting, leave it 0",
            )

    @property
    def actions(self) -> ActionSet:
        """The action set named by :attr:`action_set`."""
        return get_action_set(self.action_set)

    @property
    def state_size(self) -> int:
        """Number of channels of the state (6 for the wrench alone)."""
        return layout_size(self.state_layout)

    @property
    def normaliser(self) -> WrenchNormaliser:
        """Raw state → network state scaling (the lateral displacement by D)."""
        extra: tuple[float, ...] = ()
        if self.state_layout == WRENCH_LATERAL:
            extra = (self.radius_d_m, self.radius_d_m)
        return WrenchNormaliser.from_scales(
            self.force_scale_n, self.torque_scale_nm, self.state_clip, extra
        )

    def with_policy_of(self, checkpoint: Any) -> RRRLConfig:
        """This config with its policy fields replaced by ``checkpoint``'s (the rest kept)."""
        policy = RRRLConfig.from_checkpoint(checkpoint)
        names = (
            "action_set",
            "amplitude_n",
            "radius_d_m",
            "k_max",
            "force_scale_n",
            "torque_scale_nm",
            "state_clip",
            "state_layout",
        )
        return self.replace(**{n: getattr(policy, n) for n in names})

    @classmethod
    def from_checkpoint(cls, checkpoint: Any, **overrides: Any) -> RRRLConfig:
        """A config whose policy fields match ``checkpoint`` (a :class:`Checkpoint`).

        Args:
            checkpoint: the loaded policy checkpoint.
            **overrides: further (non-policy) fields to change.
        """
        scale = checkpoint.normaliser.scale
        policy = {
            "action_set": checkpoint.action_set.name,
            "amplitude_n": float(checkpoint.amplitude_n),
            "radius_d_m": float(checkpoint.radius_d_m),
            "k_max": int(checkpoint.k_max),
            "force_scale_n": float(scale[0]),
            "torque_scale_nm": float(scale[3]),
            "state_clip": float(checkpoint.normaliser.clip),
            "state_layout": str(getattr(checkpoint, "state_layout", WRENCH)),
        }
        return cls(**{**policy, **overrides})

    def check_matches(self, checkpoint: Any) -> None:
        """Raise CheckpointError (a ConfigError) if a policy field differs from what
        ``checkpoint`` was trained with."""
        layout = str(getattr(checkpoint, "state_layout", WRENCH))
        if layout != self.state_layout:
            raise CheckpointError(
                f"the policy was trained on the state layout '{layout}' "
                f"({checkpoint.state_size} inputs), the config asks for '{self.state_layout}' "
                f"({self.state_size}); set rrrl.state_layout = '{layout}' or use "
                "RRRLConfig.from_checkpoint(...)"
            )
        if checkpoint.action_set != self.actions:
            raise CheckpointError(
                f"the policy was trained with action set '{checkpoint.action_set.name}', the "
                f"config asks for '{self.action_set}'; use RRRLConfig.from_checkpoint(...)"
            )
        if checkpoint.normaliser != self.normaliser:
            raise CheckpointError(
                f"the policy's state normaliser {checkpoint.normaliser.to_dict()} differs from "
                f"the config's {self.normaliser.to_dict()}; use RRRLConfig.from_checkpoint(...)"
            )
        for name, trained in (
            ("amplitude_n", float(checkpoint.amplitude_n)),
            ("radius_d_m", float(checkpoint.radius_d_m)),
            ("k_max", int(checkpoint.k_max)),
        ):
            if not np.isclose(getattr(self, name), trained, rtol=1e-9, atol=0.0):
                raise CheckpointError(
                    f"{name} = {getattr(self, name)} but the policy was trained with {trained}; "
                    "use RRRLConfig.from_checkpoint(...)"
                )


@dataclass(frozen=True)
class Decision:
    """One decision of a search (what the leaf writes to STEP_LOG, one record per decision).

    Attributes:
        k: decision number, from 1.
        time_s: robot-clock time of the decision, relative to the search's start [s].
        state: the raw state sampled for the decision: the wrench (6,) [N, N·m], TCP frame,
            then the layout's further channels (lateral displacement [m]).
        alpha: 1 if the RL policy acted, 0 if π_H did.
        proposed: the RL policy's action index (also when π_H overrode it).
        action: the executed action index, or None when π_H acted.
        command: the force-mode wrench commanded at the decision (6,) [N, N·m] (zeros for
            π_H; already scaled when the measured force was at ``force_limit_n``).
        lateral_error_m: ‖CP − DFP‖ in the tool plane at the decision [m].
        depth_m: insertion depth estimate at the decision [m] (see ``depth_m``).
    """

    k: int
    time_s: float
    state: np.ndarray
    alpha: int
    proposed: int
    action: int | None
    command: np.ndarray
    lateral_error_m: float
    depth_m: float

    def to_dict(self) -> dict[str, Any]:
        """Plain-data record (lists, floats, ints)."""
        return {
            "k": self.k,
            "time_s": self.time_s,
            "state": [float(x) for x in self.state],
            "alpha": self.alpha,
            "proposed": self.proposed,
            "action": self.action,
            "wrench_cmd": [float(x) for x in self.command],
            "lateral_error_m": self.lateral_error_m,
            "depth_m": self.depth_m,
        }


class RRRLInsertion:
    """One RRRL search on a robot, advanced one control period at a time.

    Use: :meth:`start` once (the robot holds the part above the DFP); then every control period
    call :meth:`decision_due` and, when it is, :meth:`decide` with the policy's action for
    :meth:`state`; then :meth:`control`; then the robot's ``sync()``. Check :meth:`inserted`
    after each period and :meth:`stop` at the end.

    Args:
        config: the search's parameters.
        base_T_dfp: the taught desired final pose of the TCP (4, 4), base frame; its z axis is
            the insertion direction.
    """

    def __init__(self, config: RRRLConfig, base_T_dfp: np.ndarray) -> None:
        dfp = np.asarray(base_T_dfp, dtype=np.float64)
        if dfp.shape != (4, 4) or not np.all(np.isfinite(dfp)):
            raise ConfigError(f"base_T_dfp must be a finite (4, 4) pose, got shape {dfp.shape}")
        self.config = config
        self.base_T_dfp = dfp.copy()
        self._actions = config.actions
        self._axis = dfp[:3, 2] / np.linalg.norm(dfp[:3, 2])  # insertion direction (3,)
        self._t0 = 0.0
        self._t_next = 0.0
        self._base_T_start = np.eye(4)
        self._home: tuple[float, np.ndarray, np.ndarray] | None = None  # (t0, start xyz, goal xyz)
        self.k = 0
        self.started = False
        self.approaching = False
        self._t_first = 0.0
        self._action: np.ndarray | None = None  # the RL action being executed (6,) [N, N·m]
        self._capped = False  # whether force_limit_n scales it down
        self.capped_decisions = 0  # decisions in which the ceiling acted
        self._reset_breakers()

    def _reset_breakers(self) -> None:
        """Fresh limit-cycle breakers (tendtree.skills.rrrl.breakers) for a new search."""
        c = self.config
        self._relief = 1.0  # factor of the action's lateral force (stall relief)
        self.relieved_decisions = 0  # decisions whose lateral force stall relief scaled
        self._stall = StallRelief(
            c.stall_window, c.stall_move_m, c.relief_fraction, c.relief_decisions
        )
        self._tabu = ExitTabu(c.tabu_decisions, self._actions.n_actions)
        self._cycle = CycleDetector(c.cycle_period)
        lateral = (6, 7) if c.state_layout == WRENCH_LATERAL else ()
        self._rotation = ExitRotation(c.exit_rotation, self._actions.wrenches, lateral)
        self._returning = False  # pi_H returning to the DFP's axis (home_return_m)
        self._push = PushTabu(c.push_reliefs, c.relief_decisions)

    @property
    def pushes_broken(self) -> int:
        """Pushes through a stall the push tabu broke so far."""
        return self._push.pushes

    @property
    def exit_turns(self) -> int:
        """Quarter turns of the policy's view so far (exit rotation)."""
        return self._rotation.turns

    def q_values(self, policy: Any, state: np.ndarray) -> np.ndarray:
        """The policy's Q-values for the task frame's actions at ``state`` (n_actions,): with
        exit rotation, those of the state in the policy's turned view, turned back.

        Args:
            policy: anything with ``q_values(state) -> (n_actions,)`` (a Policy).
            state: the raw state (:meth:`state`).
        """
        return self._rotation.to_task(policy.q_values(self._rotation.view(state)))

    @property
    def cycles_broken(self) -> int:
        """Repeating action patterns the cycle tabu broke so far."""
        return self._cycle.cycles

    @property
    def tabu_overrides(self) -> int:
        """Decisions whose action a tabu changed (the exit tabu or the cycle tabu: both bar
        actions in the same :class:`~tendtree.skills.rrrl.breakers.ExitTabu`)."""
        return self._tabu.overrides

    # --- geometry --------------------------------------------------------------------------
    def lateral_error(self, base_T_tcp: np.ndarray) -> np.ndarray:
        """CP − DFP in the tool plane (3,) [m], base-frame coordinates."""
        d = np.asarray(base_T_tcp)[:3, 3] - self.base_T_dfp[:3, 3]
        return d - (d @ self._axis) * self._axis

    def alpha_of(self, base_T_tcp: np.ndarray) -> int:
        """The α guard of eq. (8) for a TCP pose: 1 inside the region of radius D, else 0."""
        lateral = self.lateral_error(base_T_tcp)
        return alpha(lateral, np.zeros(3), self.config.radius_d_m)

    def depth_of(self, base_T_tcp: np.ndarray) -> float:
        """How far the TCP is past the bore's mouth along the insertion axis [m].

        0 with the TCP ``bore_depth_m`` short of the DFP (the part's bottom at the mouth), equal
        to ``bore_depth_m`` at the DFP; negative above the mouth.
        """
        d = np.asarray(base_T_tcp)[:3, 3] - self.base_T_dfp[:3, 3]
        return float(self.config.bore_depth_m + d @ self._axis)

    def depth_m(self, robot: Robot) -> float:
        """Insertion depth estimate of the robot's current TCP [m] (see :meth:`depth_of`)."""
        return self.depth_of(robot.tcp_pose())

    def inserted(self, robot: Robot) -> bool:
        """Whether the TCP is ``success_fraction`` of the bore depth past the mouth."""
        return self.depth_m(robot) >= self.config.success_fraction * self.config.bore_depth_m

    # --- the search ------------------------------------------------------------------------
    def start(self, robot: Robot, *, tare: bool = True) -> None:
        """Begin the search at the robot's current pose: tare the F/T, first decision now.

        Args:
            robot: the robot, holding the part above the DFP.
            tare: zero the F/T sensor first (False: the caller has just done it).

        Raises:
            RobotFaultError: the robot is in a fault state.
        """
        _check_fault(robot)
        if tare:
            robot.zero_ft()
        self._base_T_start = robot.tcp_pose()
        self._t0 = robot.time
        self._t_next = robot.time
        self._home = None
        self._action = None
        self.capped_decisions = 0
        self._reset_breakers()
        self.k = 0
        self.started = True
        self.approaching = True
        push = np.zeros(6)
        push[2] = self.config.amplitude_n
        robot.force_mode(self._force_command(push))

    def decision_due(self, robot: Robot) -> bool:
        """Whether a decision is due: the approach is over and the last period has passed."""
        if self.approaching:
            return False
        return robot.time >= self._t_next - 0.25 * robot.period

    @property
    def exhausted(self) -> bool:
        """Whether the search's decision budget (``config.decision_budget``: k_max unless
        ``max_decisions`` says more) is spent."""
        return self.k >= self.config.decision_budget

    def state(self, robot: Robot) -> np.ndarray:
        """The raw RRRL state of the config's layout (:mod:`tendtree.skills.rrrl.state`).

        The 6-D wrench at the TCP in the TCP frame [N, N·m]; for ``'wrench+lateral'`` then the
        TCP's displacement since :meth:`start` in the DFP's tool plane [m] (from the TCP pose:
        the same on every robot).

        Raises:
            SensorError: the wrench or the TCP pose is not finite.
        """
        w = np.asarray(robot.wrench(), dtype=np.float64)
        if w.shape != (6,) or not np.all(np.isfinite(w)):
            raise SensorError(f"wrench must be 6 finite values, got {w!r}")
        if self.config.state_layout == WRENCH:
            return w
        T = np.asarray(robot.tcp_pose(), dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise SensorError(f"TCP pose must be a finite (4, 4) pose, got {T!r}")
        return np.r_[w, lateral_displacement(self._base_T_start, T, self.base_T_dfp)]

    def decide(
        self,
        robot: Robot,
        proposed: int,
        state: np.ndarray | None = None,
        q_values: np.ndarray | None = None,
    ) -> Decision:
        """Start the next decision period: the α guard picks π_θ's ``proposed`` action or π_H.

        With ``stall_window`` > 0 the action's lateral force may be relieved, with
        ``tabu_decisions`` > 0 (exit tabu) or ``cycle_period`` > 0 (cycle tabu) and
        ``q_values`` given, a tabu may replace ``proposed``
        (:mod:`tendtree.skills.rrrl.breakers`).

        Args:
            robot: the robot.
            proposed: the RL policy's action index for the current state; ignored (but
                recorded) when α = 0 and π_H acts.
            state: the state the action was chosen for, recorded (default: sampled now).
            q_values: the policy's Q-values for that state (n_actions,), for the exit tabu.

        Raises:
            RobotFaultError: the robot is in a fault state.
            ConfigError: called before :meth:`start` or after the decision budget.
        """
        if not self.started:
            raise ConfigError("RRRLInsertion.decide called before start()")
        if self.exhausted:
            c = self.config
            raise ConfigError(f"all {c.decision_budget} decisions were taken (k_max = {c.k_max})")
        _check_fault(robot)
        self.approaching = False  # deciding ends the approach
        if self.k == 0:
            self._t_first = robot.time  # the 10 Hz schedule starts at the first decision
        s = self.state(robot) if state is None else np.asarray(state, dtype=np.float64)
        T = robot.tcp_pose()
        a = self.alpha_of(T)
        offset = self.lateral_error(T)
        lateral = float(np.linalg.norm(offset))
        if a == 0 and self.config.home_return_m > 0.0:
            self._returning = True
        if self._returning:  # pi_H goes on until the TCP is back near the DFP's axis
            if lateral > self.config.home_return_m:
                a = 0
            else:
                self._returning = False
        self.k += 1
        now = robot.time
        self._t_next = self._t_first + self.k * self.config.decision_period_s
        self._relief = self._stall.update(offset, self.depth_of(T))
        if a == 1 and q_values is not None:
            pattern = self._cycle.pattern()
            if pattern is not None:  # all actions in it: bar the one it would take next
                barred = pattern if len(set(pattern)) < self._actions.n_actions else pattern[:1]
                self._tabu.bar(barred, self.k + self.config.cycle_decisions)
        if a == 1 and q_values is not None:
            pushed = self._push.pushed(self._stall)
            if pushed is not None:
                self._tabu.bar((pushed,), self.k + self.config.tabu_decisions)
        chosen = self._tabu.choose(self.k, a, q_values, int(proposed))
        self._push.record(chosen if a == 1 else None)
        self._cycle.record(chosen if a == 1 else None)
        self._rotation.observe(a)
        if a == 1:
            self.relieved_decisions += int(self._relief < 1.0)
            self._action = self._actions.wrench(chosen, self.config.amplitude_n)
            self._capped = self._force_reached(robot)
            self.capped_decisions += int(self._capped)
            command = self._commanded()
            self._home = None
            robot.force_mode(self._force_command(command))
            executed: int | None = chosen
        else:
            self._action = None
            command = np.zeros(6)
            robot.force_mode_stop()
            goal = T[:3, 3] - self.lateral_error(T)  # the DFP's axis, at the current height
            self._home = (now, T[:3, 3].copy(), goal)
            executed = None
        return Decision(
            k=self.k,
            time_s=now - self._t0,
            state=s.copy(),
            alpha=a,
            proposed=int(proposed),
            action=executed,
            command=command,
            lateral_error_m=lateral,
            depth_m=self.depth_of(T),
        )

    def control(self, robot: Robot) -> None:
        """One control period: ends the approach at contact; π_H streams its servo target."""
        if self.approaching:
            timeout = robot.time - self._t0 >= self.config.approach_timeout_s - 0.25 * robot.period
            if robot.wrench()[2] >= self.config.contact_force_n or timeout:
                self.approaching = False
                self._t_first = robot.time
                self._t_next = robot.time
            return
        if self._action is not None:
            if not self._capped and self._force_reached(robot):
                self._capped = True  # the ceiling holds until the next decision
                self.capped_decisions += 1
                robot.force_mode(self._force_command(self._commanded()))
            return
        if self._home is None:
            return
        t_start, p_start, p_goal = self._home
        travel = p_goal - p_start
        dist = float(np.linalg.norm(travel))
        s = 1.0
        if dist > 1e-9:
            s = min(1.0, self.config.home_speed_m_s * (robot.time + robot.period - t_start) / dist)
        target = self._base_T_start.copy()  # orientation held at the search's start
        target[:3, 3] = p_start + s * travel
        robot.servo_tcp(target)

    def stop(self, robot: Robot) -> None:
        """End the search: leave force mode and hold the current pose."""
        self._home = None
        self._action = None
        robot.force_mode_stop()
        self.started = False
        self.approaching = False

    def _force_reached(self, robot: Robot) -> bool:
        f = np.asarray(robot.wrench(), dtype=np.float64)[:3]
        return bool(f @ f >= self.config.force_limit_n**2)

    def _commanded(self) -> np.ndarray:
        """The executed action's wrench: its lateral force scaled by the stall relief, then
        scaled to norm ``force_limit_n`` when capped."""
        assert self._action is not None
        w = self._action.copy()
        w[:2] *= self._relief
        norm = float(np.linalg.norm(w[:3]))
        if self._capped and norm > self.config.force_limit_n:
            w[:3] *= self.config.force_limit_n / norm
        return w

    @property
    def elapsed_decisions(self) -> int:
        """Decisions taken so far."""
        return self.k

    def _force_command(self, wrench: np.ndarray) -> ForceModeCommand:
        c = self.config
        limits = np.r_[
            c.lateral_speed_m_s,
            c.lateral_speed_m_s,
            c.axial_speed_m_s,
            np.full(3, c.rot_deviation_rad),
        ]
        return ForceModeCommand(
            task_frame=self._base_T_start.copy(),
            selection=SELECTION_FORCE_XYZ.copy(),
            wrench=np.asarray(wrench, dtype=np.float64).copy(),
            limits=limits,
            damping=c.damping,
            gain_scaling=c.gain_scaling,
        )


def _check_fault(robot: Robot) -> None:
    fault = robot.fault()
    if fault is not Fault.NONE:
        raise RobotFaultError(f"robot fault {fault.value}: {robot.fault_reason()}")
