"""Simulated people for the baseline teaching leaves: a pendant user and a hand-guider.

Both implement the Operator protocol the trees poll (``request``/``done``/``grasp_pose``; the
pendant user also ``jog_command``) and act in the world once per control period through
:meth:`step`, which the runner calls after every tick (the person lives on the robot clock but
outside the tree). They see the cell's ground truth (where the part and the bore really are)
through their own imperfect eyes: the models and parameters are
:mod:`tendtree.skills.operator_models`, documented in ``docs/operator-models.md``.

- :class:`SimPendantOperator` presses PolyScope-style jog buttons with an observe–move strategy:
  lift, transfer over the box, lower near the holder, align by eye (an alignment error drawn per
  attempt), lower until it notices the part has stopped (the robot keeps pressing for the
  reaction time), look whether it went in while the robot holds the pressed pose, lift and
  re-align if not, confirm when it is in.
- :class:`SimHandGuideOperator` drags the arm in freedrive with a force on the tool (the cell's
  ``xfrc_applied`` on the tool body, so the wrist sensor, the cup and the holder all feel it):
  lift, transfer, descend, align, push the part down, lift and retry if it did not go in, and
  confirm while still pushing when it did.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tendtree.sim.cell import SimCell
from tendtree.skills import operator as op
from tendtree.skills import operator_models as om


@dataclass
class OperatorLog:
    """What a simulated person did (for reports and tests).

    Attributes:
        attempts: insertion attempts (lowerings onto the holder).
        presses: jog presses (pendant) or guidance phases (hand-guiding).
        phases: (time [s], phase name) at each phase change.
        gave_up: the person gave up after ``max_attempts``.
        confirm_time: robot time of the confirm [s], or None.
    """

    attempts: int = 0
    presses: int = 0
    phases: list[tuple[float, str]] = field(default_factory=list)
    gave_up: bool = False
    confirm_time: float | None = None


#: Lowerings (pendant) or pushes (hand) per attempt while the part is seen entering the bore.
_MAX_PUSHES = 3


class _SimPerson:
    """Shared part of the simulated operators: grasp definition, requests, ground truth."""

    task: str = ""

    def __init__(self, cell: SimCell, seed: int) -> None:
        self.cell = cell
        self.rng = np.random.default_rng(seed)
        self.log = OperatorLog()
        self.requests: list[tuple[float, str]] = []
        self.notes: list[tuple[float, str]] = []
        self._done: set[str] = set()
        self._grasp: np.ndarray | None = None
        self._active = False
        self.phase = "idle"
        g = cell.geometry
        seated = cell.seated_part_pose()
        self.bore_xy = seated[:2, 3].copy()
        self.mouth_z = float(seated[2, 3] + g.bore_depth)  # part bottom at the bore mouth
        self.bore_depth = float(g.bore_depth)
        hc = cell.cfg.holder
        self.rim_z = float(
            hc.position_m[2] + (hc.box_height_mm / 1e3 if hc.box else hc.height_mm / 1e3)
        )
        self._p_prev: np.ndarray | None = None
        self.part_v = np.zeros(3)

    # --- Operator protocol --------------------------------------------------------------------
    def request(self, task: str) -> None:
        self.requests.append((self.cell.time, task))
        if task == op.DEFINE_GRASP:
            self._grasp = self.cell.grasp_pose_taught()
            self._done.add(task)
        elif task == op.RELEASE:
            self._done.add(task)
        elif task == self.task:
            self._active = True
            self._begin_task()
        else:
            raise ValueError(f"{type(self).__name__}: unknown request {task!r}")

    def done(self, task: str) -> bool:
        return task in self._done

    def grasp_pose(self) -> np.ndarray | None:
        return None if self._grasp is None else self._grasp.copy()

    def notify(self, message: str) -> None:
        """Feedback is for the IBVS demonstrator; the guiding person only keeps it."""
        self.notes.append((self.cell.time, message))

    # --- helpers ------------------------------------------------------------------------------
    def _begin_task(self) -> None:
        raise NotImplementedError

    def _set_phase(self, name: str) -> None:
        self.phase = name
        self.log.phases.append((self.cell.time, name))

    def part(self) -> np.ndarray:
        """True position of the part's bottom centre (3,) [m]."""
        return self.cell.part_pose()[:3, 3]

    def _track(self) -> np.ndarray:
        p = self.part()
        if self._p_prev is not None:
            v = (p - self._p_prev) / self.cell.dt
            self.part_v += 0.1 * (v - self.part_v)  # ~20 ms smoothing: what the eye follows
        self._p_prev = p
        return p

    def part_in(self) -> bool:
        """Whether the person sees the part fully in the bore (its top where a seated part's
        is, within a tenth of the bore depth; on the bore's axis)."""
        return (
            self.cell.seated_depth() > 0.9 * self.bore_depth
            and self.cell.part_offset_from_bore() < 1e-3
        )

    def part_entering(self) -> bool:
        """Whether the person sees the part started into the bore (over 1 mm deep, on axis)."""
        return self.cell.seated_depth() > 1e-3 and self.cell.part_offset_from_bore() < 1e-3

    def _confirm(self) -> None:
        self._done.add(self.task)
        self.log.confirm_time = self.cell.time
        self._set_phase("confirmed")


class SimPendantOperator(_SimPerson):
    """A person at the teach pendant (see the module docstring).

    Args:
        cell: the simulated cell.
        seed: seeds every draw of this person.
        config: the person's model.
    """

    task = om.PENDANT_TEACH

    def __init__(
        self, cell: SimCell, seed: int = 0, config: om.PendantOperatorConfig | None = None
    ) -> None:
        super().__init__(cell, seed)
        self.cfg = config or om.PendantOperatorConfig()
        self._cmd: om.JogCommand | None = None
        self._until = 0.0
        self._bias = np.zeros(3)
        self._coarse = np.zeros(3)
        self._release_at: float | None = None
        self._pushes = 0

    def jog_command(self) -> om.JogCommand | None:
        return self._cmd

    def _begin_task(self) -> None:
        c = self.cfg
        self._coarse = np.r_[
            self.rng.normal(0.0, c.judgement.coarse_sd_m, 2),
            np.clip(self.rng.normal(0.0, c.hover_m / 4), -c.hover_m / 2, c.hover_m / 2),
        ]
        self._observe("lift")

    def _observe(self, phase: str) -> None:
        """No button for one observe step, then decide in ``phase``."""
        if phase != self.phase:
            self._set_phase(phase)
        self._cmd = None
        self._until = self.cell.time + om.draw_time(
            self.rng, self.cfg.observe_s, self.cfg.observe_sd_s
        )

    def _press(self, cmd: om.JogCommand, hold: float) -> None:
        self._cmd = cmd
        self._until = self.cell.time + hold
        self.log.presses += 1

    def _goal(self) -> np.ndarray | None:
        """Perceived target of the part's bottom in the current phase, or None (not a move)."""
        c = self.cfg
        transfer_z = self.rim_z + c.safe_height_m
        hover_z = self.mouth_z + c.hover_m + self._coarse[2]
        p = self.part()
        if self.phase == "lift":
            return np.array([p[0], p[1], transfer_z])
        if self.phase == "transfer":
            return np.r_[self.bore_xy + self._coarse[:2], transfer_z]
        if self.phase == "descend":
            return np.r_[self.bore_xy + self._coarse[:2], hover_z]
        if self.phase == "align":
            return np.r_[self.bore_xy, p[2]]
        return None

    def _decide(self) -> None:
        c = self.cfg
        p = self.part()
        nxt = {"lift": "transfer", "transfer": "descend", "descend": "align"}
        if self.phase in nxt:
            goal = self._goal()
            assert goal is not None
            axes: tuple[int, ...] = (2,) if self.phase in ("lift", "descend") else (0, 1)
            tol = 2e-3 if self.phase == "descend" else 5e-3
            e = om.perceive(goal - p, np.zeros(3), self.rng, c.judgement.look_sd_m)
            plan = om.plan_press(e, c, self.rng, axes=axes, tol=tol)
            if plan is None:
                if self.phase == "descend":
                    self._new_attempt()
                self._observe(nxt[self.phase])
            else:
                self._press(*plan)
            return
        if self.phase == "align":
            goal = self._goal()
            assert goal is not None
            e = om.perceive(goal - p, self._bias, self.rng, c.judgement.look_sd_m)
            plan = om.plan_press(e, c, self.rng, axes=(0, 1))
            if plan is None:  # looks aligned: lower until it stops
                self.log.attempts += 1
                self._pushes = 0
                self._lower()
            else:
                self._press(*plan)
            return
        if self.phase == "check":
            if self.part_in():
                self._cmd = None
                self._confirm()
                return
            if self.part_entering() and self._pushes < _MAX_PUSHES:
                self._lower()  # it has started into the bore: keep lowering
                return
            if self.log.attempts >= c.max_attempts:
                self.log.gave_up = True
                self._set_phase("gave up")
                self._cmd = None
                return
            self._set_phase("retry")
            self._decide()
            return
        if self.phase == "retry":
            # jog up until the part's bottom is visibly clear of the holder (the cup relaxes
            # first: the part rises only after the robot has taken up the compression)
            clear = self.mouth_z + c.retry_lift_m - p[2]
            if clear > 0.0:
                hold = max(c.min_press_s, clear / c.fine_speed + self.rng.normal(0.0, c.press_sd_s))
                self._press(om.JogCommand(2, 1, c.fine_speed), hold)
                return
            self._new_attempt()
            self._observe("align")

    def _new_attempt(self) -> None:
        self._bias = om.alignment_bias(self.rng, self.cfg.judgement.align_sd_m)

    def _lower(self) -> None:
        """Hold the jog-down button until the part is seen to stop."""
        self._set_phase("lower")
        self._cmd = om.JogCommand(2, -1, self.cfg.descend_speed)
        self._until = np.inf
        self._release_at = None
        self._pushes += 1
        self.log.presses += 1

    def step(self) -> None:
        """Act for one control period (called by the runner after each tick)."""
        p = self._track()
        if not self._active or self.phase in ("confirmed", "gave up"):
            self._cmd = None
            return
        t = self.cell.time
        c = self.cfg
        if self.phase == "lower":
            moving = abs(self.part_v[2]) > 0.2 * c.descend_speed
            started = t - self.log.phases[-1][0] > 0.3
            if self._release_at is None and started and not moving:
                self._release_at = t + om.draw_time(
                    self.rng, c.timing.notice_stop_s, c.timing.notice_stop_sd_s
                )
            if self._release_at is not None and t >= self._release_at:
                self._cmd = None
                self._set_phase("check")
                self._until = t + c.timing.check_s
            elif p[2] < self.mouth_z - self.bore_depth - 0.01:  # far below the floor: impossible
                self._cmd = None
            return
        if t < self._until:
            return
        if self._cmd is not None:  # a press ended: observe what it did
            self._observe(self.phase)
            return
        self._decide()


class SimHandGuideOperator(_SimPerson):
    """A person guiding the arm in freedrive (see the module docstring).

    Args:
        cell: the simulated cell.
        seed: seeds every draw of this person.
        config: the person's model.
    """

    task = om.HAND_GUIDE

    def __init__(
        self, cell: SimCell, seed: int = 0, config: om.HandGuideOperatorConfig | None = None
    ) -> None:
        super().__init__(cell, seed)
        self.cfg = config or om.HandGuideOperatorConfig()
        self._tool = cell.model.body("tool").id
        self._bias = np.zeros(3)
        self._coarse = np.zeros(3)
        self._look = np.zeros(3)
        self._next_look = 0.0
        self._integral = np.zeros(3)
        self._t_event: float | None = None
        self._retry_z = 0.0
        self._pushes = 0
        self.force = np.zeros(3)
        self.max_hand_force_n = 0.0

    def _begin_task(self) -> None:
        c = self.cfg
        self._coarse = np.r_[self.rng.normal(0.0, c.judgement.coarse_sd_m, 2), 0.0]
        self._goto("lift")

    def _goto(self, phase: str) -> None:
        self._set_phase(phase)
        self._integral = np.zeros(3)
        self._t_event = None
        self.log.presses += 1

    def _new_attempt(self) -> None:
        self._bias = om.alignment_bias(self.rng, self.cfg.judgement.align_sd_m)

    def _apply(self, f: np.ndarray) -> None:
        self.force = f
        self.max_hand_force_n = max(self.max_hand_force_n, float(np.linalg.norm(f)))
        self.cell.data.xfrc_applied[self._tool, :3] = f
        self.cell.data.xfrc_applied[self._tool, 3:] = 0.0

    def release_hand(self) -> None:
        """The hand lets go of the tool."""
        self._apply(np.zeros(3))

    def step(self) -> None:
        """Act for one control period (called by the runner after each tick)."""
        p = self._track()
        if not self._active:
            return
        if self.phase in ("confirmed", "gave up"):
            if np.any(self.force):
                self.release_hand()
            return
        c, t, dt = self.cfg, self.cell.time, self.cell.dt
        if t >= self._next_look:
            self._look = (
                np.r_[self.rng.normal(0.0, c.judgement.look_sd_m, 2), 0.0]
                if c.judgement.look_sd_m > 0
                else np.zeros(3)
            )
            self._next_look = t + c.observe_s
        transfer_z = self.rim_z + c.safe_height_m
        hover_z = self.mouth_z + c.hover_m
        push = 0.0
        if self.phase == "lift":
            goal = np.array([p[0], p[1], transfer_z])
        elif self.phase == "transfer":
            goal = np.r_[self.bore_xy + self._coarse[:2], transfer_z]
        elif self.phase == "descend":
            goal = np.r_[self.bore_xy + self._coarse[:2], hover_z]
        elif self.phase == "align":
            goal = np.r_[self.bore_xy + self._bias[:2] + self._look[:2], hover_z]
        elif self.phase == "retry":
            goal = np.r_[self.bore_xy + self._bias[:2] + self._look[:2], self._retry_z]
        else:  # push, confirming: hold the perceived alignment, push down
            goal = np.r_[self.bore_xy + self._bias[:2] + self._look[:2], p[2]]
            push = c.push_force_n
        e = goal - p
        self._integral = np.clip(
            self._integral + e * dt,
            -c.max_force_n / max(c.integral, 1e-9),
            c.max_force_n / max(c.integral, 1e-9),
        )
        if push:
            self._integral[2] = 0.0
        self._apply(om.hand_force(e, self._integral, c, push))
        speed = float(np.linalg.norm(self.part_v))
        if self.phase in ("lift", "transfer", "descend"):
            if np.linalg.norm(e) < c.via_tol_m or (self.phase == "descend" and abs(e[2]) < 2e-3):
                nxt = {"lift": "transfer", "transfer": "descend", "descend": "align"}[self.phase]
                if nxt == "align":
                    self._new_attempt()
                self._goto(nxt)
        elif self.phase in ("align", "retry"):
            if (
                np.linalg.norm(e[:2]) < c.judgement.align_tol_m
                and speed < c.settle_speed
                and (self.phase == "align" or abs(e[2]) < 1e-3)
            ):
                self.log.attempts += 1
                self._pushes = 1
                self._goto("push")
        elif self.phase == "push":
            stopped = speed < 0.1 * c.settle_speed and t - self.log.phases[-1][0] > 0.3
            if self._t_event is None and stopped:
                self._t_event = t + om.draw_time(
                    self.rng, c.timing.notice_stop_s, c.timing.notice_stop_sd_s
                )
            if self._t_event is not None and t >= self._t_event:
                if not self.part_in() and self.part_entering() and self._pushes < _MAX_PUSHES:
                    self._pushes += 1  # it has started in: push on
                    self._t_event = None
                    self.log.phases.append((t, "push on"))
                elif self.part_in():
                    self._set_phase("confirming")
                    self._t_event = t + om.draw_time(self.rng, c.confirm_s, c.timing.reaction_sd_s)
                elif self.log.attempts >= c.max_attempts:
                    self.log.gave_up = True
                    self._set_phase("gave up")
                    self.release_hand()
                else:
                    self._retry_z = p[2] + c.retry_lift_m
                    self._new_attempt()
                    self._goto("retry")
        elif self.phase == "confirming":  # still pushing while the other hand confirms
            if self._t_event is not None and t >= self._t_event:
                self._confirm()
