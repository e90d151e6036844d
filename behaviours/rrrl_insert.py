"""RRRLInsert: the region-limited residual RL insertion as a leaf of the tending tree.

An :class:`~tendtree.behaviours.insertion.InsertionLeaf`: it keeps the insertion contract of
:mod:`tendtree.behaviours.insertion` (start tolerance, F/T tare, seal check, the INSERTION record,
force mode left on every end) and adds one STEP_LOG record per decision (state, action, α,
wrench, time) and the search's figures to INSERTION (``decisions``, ``rl_decisions``,
``capped_decisions`` (those in which the force ceiling acted), ``relieved_decisions``,
``tabu_overrides``, ``exit_turns``, ``cycles_broken`` and ``pushes_broken`` (the limit-cycle
breakers' counts),
``lateral_error_m``, ``policy``).

Each tick is one control period of :class:`~tendtree.skills.rrrl.insertion.RRRLInsertion`: every
100 ms of robot time the greedy policy picks an action for the sampled wrench and the α guard
lets it act (inside the region of radius D around the DFP) or runs π_H (outside it). The search
succeeds as soon as the depth threshold is reached, as in training (no settle time: further
decisions would push the part against the bore's wall), and fails once its decision budget is
spent (:data:`MAX_DECISIONS`, more than training's k_max; see below).

**The force ceiling.** Once the part has dropped into the bore the paper's actions keep
pressing 10 N on each lateral axis against the bore's wall: force mode drifts the TCP sideways,
bending the cup, until the measured force equals the command (norm 17.3 N); the holder then
carries 15-16 N in the last decisions before success (measured: every search of the
machine-tending bench above 15 N peaked so, with the part 12-14 mm deep). The leaf therefore
runs with ``RRRLConfig.force_limit_n`` = :data:`FORCE_LIMIT_N`: once the measured force at the
TCP reaches it, the action's force is scaled down to that norm until the next decision. The
search on the holder's top, where the force stays lower, runs as trained.

**The limit-cycle breakers** (:mod:`tendtree.skills.rrrl.breakers`, :func:`leaf_search_config`):
the leaf also runs with stall relief, the exit tabu, the cycle tabu, the exit rotation and π_H's
return to the DFP's axis, execution settings that end the searches a greedy policy would loop in
until k_max. With them a search keeps moving after k_max = 50 decisions (the training search's
length), so the leaf gives it :data:`MAX_DECISIONS` (``RRRLConfig.max_decisions``): on the 19
drawn cells of populations 24680 and 9797 where RRRL had failed a trial (tree level, 5 trials
each), all 24 searches cut at k_max seated within 200 decisions (5.4-17.1 s, at most 12.3 N;
23 within 150, 18 within 100), the trials seated within 50 unchanged to the last digit.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.insertion import InsertionConfig, InsertionLeaf
from tendtree.skills.errors import TendtreeError
from tendtree.skills.rrrl.checkpoint import Policy
from tendtree.skills.rrrl.insertion import RRRLConfig, RRRLInsertion
from tendtree.skills.rrrl.shipped import default_policy_file, load_default_policy

#: The leaf's contact-force ceiling (``RRRLConfig.force_limit_n``) [N]. With the shipped policy,
#: greedy, env level, 120 searches at 2-4 mm on 40 drawn cells (population seed 3003): 12 N
#: 115/120 seated, holder force p95 13.0 N; 11 N 116/120, p95 12.1 N; 10.5 N 113/120, p95
#: 11.7 N (the holder's force overshoots the ceiling by about 1 N before the scaling acts).
#: With the limit-cycle breakers on, tree level, 220 searches on 44 cells of population seed 5151
#: (14 of them the cells that had failed): 11 N 208/220, max 14.0 N, p95 12.3 N; 10.5 N
#: 211/220, max 12.4 N, p95 11.9 N.
FORCE_LIMIT_N = 10.5
#: The leaf's limit-cycle breakers (:mod:`tendtree.skills.rrrl.breakers`): stall relief judged
#: over this many decisions (``RRRLConfig.stall_window``) ...
STALL_WINDOW = 5
#: ... the exit tabu's length (``RRRLConfig.tabu_decisions``) [decisions] ...
TABU_DECISIONS = 6
#: ... pi_H's return to the DFP's axis after an exit (``RRRLConfig.home_return_m``) [m] ...
HOME_RETURN_M = 0.0005
#: ... the exit rotation (``RRRLConfig.exit_rotation``) ...
EXIT_ROTATION = True
#: ... and the cycle tabu's longest period (``RRRLConfig.cycle_period``).
CYCLE_PERIOD = 4
#: The push tabu (``RRRLConfig.push_reliefs``): an action barred after 4 stalls in a row under
#: it (see docs/architecture.md).
PUSH_RELIEFS = 4
#: The leaf's decision budget (``RRRLConfig.max_decisions``): the paper's k_max = 50 is the
#: training search's length; at execution the breakers keep a long search moving (see above).
MAX_DECISIONS = 200


def leaf_search_config(**overrides: Any) -> RRRLConfig:
    """The leaf's execution settings: :data:`FORCE_LIMIT_N`, :data:`STALL_WINDOW`,
    :data:`TABU_DECISIONS`, :data:`HOME_RETURN_M`, :data:`EXIT_ROTATION`, :data:`CYCLE_PERIOD`
    (policy fields at their defaults; ``setup`` takes the checkpoint's)."""
    fields = {
        "force_limit_n": FORCE_LIMIT_N,
        "stall_window": STALL_WINDOW,
        "tabu_decisions": TABU_DECISIONS,
        "home_return_m": HOME_RETURN_M,
        "exit_rotation": EXIT_ROTATION,
        "cycle_period": CYCLE_PERIOD,
        "max_decisions": MAX_DECISIONS,
        "push_reliefs": PUSH_RELIEFS,
    }
    return RRRLConfig(**{**fields, **overrides})


class RRRLInsert(InsertionLeaf):
    """Insert the held part with the RRRL policy (force actions at 10 Hz under the α guard).

    Args:
        config: the shared insertion parameters; its bore depth, success fraction, approach
            speed, rotation limit, damping and gain scaling are also the search's. Without it,
            they come from ``rrrl``.
        rrrl: the rest of the search's parameters; if given, its policy fields must match the
            checkpoint's (``RRRLConfig.from_checkpoint`` builds a matching one) and its
            execution fields are used as given: ``force_limit_n`` and the limit-cycle
            breakers, which ``RRRLConfig``'s defaults leave off (``leaf_search_config(...)``
            builds one with the leaf's); if None, the policy fields are taken from the
            checkpoint (amplitude, D, k_max, state layout; the action set must be the default
            config's) and the execution settings are :func:`leaf_search_config`'s (force
            ceiling, limit-cycle breakers).
        policy_path: the policy checkpoint; None for the shipped default. Loaded in ``setup``.
        name: the leaf's name in the tree.
        namespace: the episode's blackboard namespace.
    """

    leaf_name = "rrrl"

    def __init__(
        self,
        config: InsertionConfig | None = None,
        *,
        rrrl: RRRLConfig | None = None,
        policy_path: str | Path | None = None,
        name: str = "RRRL insert",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        search = rrrl if rrrl is not None else leaf_search_config()
        if config is None:
            config = InsertionConfig(
                bore_depth_m=search.bore_depth_m, success_fraction=search.success_fraction
            )
        else:
            search = search.replace(
                bore_depth_m=config.bore_depth_m,
                success_fraction=config.success_fraction,
                axial_speed_m_s=config.approach_speed,
                rot_deviation_rad=config.rotation_limit_rad,
                damping=config.damping,
                gain_scaling=config.gain_scaling,
            )
        super().__init__(config, name=name, namespace=namespace)
        self.search = search
        self._policy_fields_given = rrrl is not None
        self.policy_path = None if policy_path is None else Path(policy_path)
        self.writes(keys.STEP_LOG)
        self.policy: Policy | None = None
        self._ctrl: RRRLInsertion | None = None
        self._log: list[dict[str, Any]] = []
        self._rl_decisions = 0

    # --- py_trees hooks ----------------------------------------------------------------------
    def setup(self, **kwargs: Any) -> None:
        """Receive the robot; load and check the policy (ArtefactError / ConfigError if bad)."""
        super().setup(**kwargs)
        if self.policy is None:
            actions = self.search.actions
            policy = (
                load_default_policy(expected_action_set=actions)
                if self.policy_path is None
                else Policy.from_file(self.policy_path, expected_action_set=actions)
            )
            if not self._policy_fields_given:
                self.search = self.search.with_policy_of(policy.checkpoint)
            self.search.check_matches(policy.checkpoint)
            self.policy = policy

    # --- the insertion contract's hooks ------------------------------------------------------
    def prepare(self) -> None:
        if self.policy is None:
            raise TendtreeError("no policy loaded (call tree.setup(robot=...) first)")
        self._log = []
        self._rl_decisions = 0
        self.bb.set(keys.STEP_LOG, self._log)
        self._ctrl = RRRLInsertion(self.search, self.dfp)

    def begin(self) -> None:
        assert self._ctrl is not None
        self._ctrl.start(self.robot, tare=False)  # the contract has tared the F/T already

    def depth(self) -> float:
        if self._ctrl is None:
            return super().depth()
        return self._ctrl.depth_m(self.robot)

    def settle_s(self) -> float:
        return 0.0

    def budget_s(self) -> float:
        return math.inf  # the search ends after its decision budget

    def control(self) -> str | None:
        robot, ctrl, policy = self.robot, self._ctrl, self.policy
        assert ctrl is not None and policy is not None
        if ctrl.decision_due(robot):
            if ctrl.exhausted:
                c = ctrl.config
                return f"no insertion after {c.decision_budget} decisions (k_max = {c.k_max})"
            state = ctrl.state(robot)
            q = ctrl.q_values(policy, state)
            decision = ctrl.decide(robot, int(np.argmax(q)), state, q_values=q)
            self._rl_decisions += decision.alpha
            record = decision.to_dict()
            record["wrench"] = record["state"][:6]
            record["robot_time_s"] = robot.time
            self._log.append(record)
            self.bb.set(keys.STEP_LOG, self._log)
            self.feedback_message = (
                f"k={decision.k} alpha={decision.alpha} action={decision.action} "
                f"lateral={decision.lateral_error_m * 1e3:.1f} mm"
            )
        ctrl.control(robot)
        return None

    def stop_motion(self) -> None:
        if self._ctrl is not None and self._ctrl.started:
            self._ctrl.stop(self.robot)  # leave force mode on every end, pre-emption included

    def _record(self, success: bool, reason: str) -> dict[str, Any]:
        rec = super()._record(success, reason)
        ctrl = self._ctrl
        rec["decisions"] = 0 if ctrl is None else int(ctrl.k)
        rec["rl_decisions"] = int(self._rl_decisions)
        rec["capped_decisions"] = 0 if ctrl is None else int(ctrl.capped_decisions)
        rec["relieved_decisions"] = 0 if ctrl is None else int(ctrl.relieved_decisions)
        rec["tabu_overrides"] = 0 if ctrl is None else int(ctrl.tabu_overrides)
        rec["exit_turns"] = 0 if ctrl is None else int(ctrl.exit_turns)
        rec["cycles_broken"] = 0 if ctrl is None else int(ctrl.cycles_broken)
        rec["pushes_broken"] = 0 if ctrl is None else int(ctrl.pushes_broken)
        rec["lateral_error_m"] = (
            math.nan
            if ctrl is None
            else float(np.linalg.norm(ctrl.lateral_error(self.robot.tcp_pose())))
        )
        rec["policy"] = str(self.policy_path or default_policy_file())
        return rec
