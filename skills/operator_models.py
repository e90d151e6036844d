"""Models of the two baseline teaching methods of the paper: teach-pendant jogging and
hand-guiding (freedrive), and the operator-side interface their leaves talk to.

Three kinds of things live here, none of them knows py_trees or a simulator:

- **The operator side** of the baseline leaves (what a person, or a simulated person, provides):
  the request names :data:`PENDANT_TEACH` and :data:`HAND_GUIDE`, a :class:`JogCommand` (one
  pressed jog button), and the :class:`JogOperator` protocol (an
  :class:`~tendtree.skills.operator.Operator` that also reports the pressed button). The
  operator confirms the final pose by completing the request (``done(task)`` turns True).
- **The robot's freedrive** (:class:`FreedriveConfig`, :func:`freedrive_velocity`): the
  admittance that turns the external force on the tool into TCP velocity, with a breakaway
  dead band and a resistance that rises near the edge of the arm's reach.
- **The person** (:class:`PendantOperatorConfig`, :class:`HandGuideOperatorConfig` and the pure
  functions below): reaction times, visual alignment error, jog speeds, observe–move cycles,
  the hand's force law. Every parameter has a source or a stated assumption in
  ``docs/operator-models.md``; none is fitted to the paper's results.

All quantities are SI ([m], [s], [N]); random draws take a ``numpy.random.Generator`` so that a
seed fixes an operator's whole behaviour.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from tendtree.skills.config_io import Config, field
from tendtree.skills.errors import ConfigError

#: Request: jog the held part to its final place with the pendant, confirm there.
PENDANT_TEACH = "pendant_teach"
#: Request: guide the arm by hand (freedrive) to the final place, confirm there.
HAND_GUIDE = "hand_guide"

#: UR5e reach, shoulder axis to the flange [m] (UR5e technical specification: 850 mm).
UR5E_REACH_M = 0.85
#: Height of the UR5e shoulder axis above the base [m] (DH d1).
UR5E_SHOULDER_Z = 0.1625


# --- the operator side ------------------------------------------------------------------------
@dataclass(frozen=True)
class JogCommand:
    """One pressed jog button (PolyScope's Move tab: one axis at a time, constant speed).

    Attributes:
        axis: 0, 1, 2 = base x, y, z translation; 3, 4, 5 = rotation about base x, y, z.
        direction: +1 or -1.
        speed: TCP speed while the button is held [m/s] (translation) or [rad/s] (rotation).
    """

    axis: int
    direction: int
    speed: float

    def __post_init__(self) -> None:
        if self.axis not in range(6):
            raise ConfigError(f"JogCommand.axis must be 0..5, got {self.axis!r}")
        if self.direction not in (-1, 1):
            raise ConfigError(f"JogCommand.direction must be +1 or -1, got {self.direction!r}")
        if not (np.isfinite(self.speed) and self.speed > 0.0):
            raise ConfigError(f"JogCommand.speed must be > 0, got {self.speed!r}")

    def twist(self) -> np.ndarray:
        """The commanded TCP twist (6,) in base axes [m/s, rad/s] (linear first)."""
        v = np.zeros(6)
        v[self.axis] = self.direction * self.speed
        return v


@runtime_checkable
class JogOperator(Protocol):
    """The person at the teach pendant, as the pendant leaf sees them.

    On a real cell an implementation maps a jog device (the pendant GUI, a keyboard, a 3-D mouse)
    to :meth:`jog_command` and a confirm key to completing :data:`PENDANT_TEACH`; in simulation
    :class:`tendtree.sim.operators.SimPendantOperator` plays the person.
    """

    def request(self, task: str) -> None:
        """Ask the operator for ``task``. Returns at once."""

    def done(self, task: str) -> bool:
        """Whether the operator has completed (confirmed) ``task``."""

    def grasp_pose(self) -> np.ndarray | None:
        """The grasp pose the operator showed, else None."""

    def jog_command(self) -> JogCommand | None:
        """The jog button held now, or None when no button is pressed."""


# --- the robot's freedrive --------------------------------------------------------------------
@dataclass(frozen=True)
class FreedriveConfig(Config):
    """The arm's admittance in freedrive (hand-guiding), translation only."""

    gain: float = field(
        0.002,
        "TCP speed per newton of external force away from the boundary [m/(s·N)].",
        unit="m/(s·N)",
        bounds=(1e-05, 0.05),
    )
    breakaway_n: float = field(
        2.0,
        "external forces below this move nothing (joint friction, and the dead band that keeps "
        "sensor noise from drifting the arm) [N].",
        unit="N",
        bounds=(0.0, 30.0),
    )
    max_speed: float = field(0.25, "TCP speed limit [m/s].", unit="m/s", bounds=(0.001, 1.0))
    boundary_start_m: float = field(
        0.70,
        "the resistance starts rising at this shoulder–flange distance [m].",
        unit="m",
        bounds=(0.1, None),
    )
    reach_m: float = field(
        UR5E_REACH_M,
        "the arm's reach, shoulder axis to flange [m]; the gain is lowest there.",
        unit="m",
        bounds=(0.3, 2.0),
    )
    boundary_gain: float = field(
        0.15,
        "fraction of ``gain`` left at ``reach_m`` (0 < f <= 1).",
        bounds=(0.001, 1.0),
    )

    def check(self) -> None:
        if self.boundary_start_m > self.reach_m - 1e-3:
            raise self.error(
                "boundary_start_m",
                f"= {self.boundary_start_m!r} must be below reach_m = {self.reach_m!r} m",
            )


def reach_of(base_p_flange: np.ndarray) -> float:
    """Distance from the UR5e shoulder axis origin to the flange [m]."""
    p = np.asarray(base_p_flange, float)
    return float(np.linalg.norm(p - np.array([0.0, 0.0, UR5E_SHOULDER_Z])))


def boundary_factor(reach: float, cfg: FreedriveConfig) -> float:
    """Fraction of the freedrive gain left at shoulder–flange distance ``reach`` [m]: 1 inside
    ``boundary_start_m``, falling linearly to ``boundary_gain`` at ``reach_m`` and beyond (the arm
    stretches towards its singular configuration: more force for the same motion)."""
    s = (reach - cfg.boundary_start_m) / (cfg.reach_m - cfg.boundary_start_m)
    s = min(max(s, 0.0), 1.0)
    return float(1.0 - s * (1.0 - cfg.boundary_gain))


def freedrive_velocity(f_ext: np.ndarray, reach: float, cfg: FreedriveConfig) -> np.ndarray:
    """TCP velocity (3,) [m/s] of the arm in freedrive under external force ``f_ext`` (3,) [N]
    (base axes; the force the hand and the environment exert on the tool).

    The force beyond the breakaway dead band drives a viscous admittance
    ``v = gain · boundary_factor(reach) · (|f| − f0) · f/|f|``, clipped to ``max_speed``.
    """
    f = np.asarray(f_ext, float)
    n = float(np.linalg.norm(f))
    if n <= cfg.breakaway_n:
        return np.zeros(3)
    v = cfg.gain * boundary_factor(reach, cfg) * (n - cfg.breakaway_n) * f / n
    s = float(np.linalg.norm(v))
    return v if s <= cfg.max_speed else v * (cfg.max_speed / s)


# --- the person -------------------------------------------------------------------------------
@dataclass(frozen=True)
class HumanTiming(Config):
    """Timing of a person's reactions (shared by both baseline operators)."""

    reaction_s: float = field(
        0.25,
        "mean simple visual reaction time [s].",
        unit="s",
        bounds=(0.05, 2.0),
    )
    reaction_sd_s: float = field(0.05, "its standard deviation [s].", unit="s", bounds=(0.0, 1.0))
    notice_stop_s: float = field(
        0.5,
        "mean time to notice that the part has stopped moving (contact), seen through the awkward "
        "view into the box [s].",
        unit="s",
        bounds=(0.05, 5.0),
    )
    notice_stop_sd_s: float = field(
        0.15,
        "its standard deviation [s].",
        unit="s",
        bounds=(0.0, 2.0),
    )
    check_s: float = field(
        2.0,
        "time spent looking whether the part went in after a contact [s] (the robot holds its "
        "pose meanwhile).",
        unit="s",
        bounds=(0.0, 20.0),
    )


@dataclass(frozen=True)
class VisualJudgement(Config):
    """How well a person aligns the held part over the bore by eye (shared by both baseline
    operators): a bias per attempt, a fresh error per look, the coarse placement's error, and the
    perceived error below which the person goes on to insert."""

    align_sd_m: float = field(
        1.5e-3,
        "visual alignment error of the part over the bore, per horizontal axis, drawn once per "
        "insertion attempt (a bias the person does not see) [m].",
        unit="m",
        bounds=(0.0, 0.02),
    )
    look_sd_m: float = field(
        0.3e-3,
        "fresh error of each look, per horizontal axis [m].",
        unit="m",
        bounds=(0.0, 0.02),
    )
    coarse_sd_m: float = field(
        5e-3,
        "error of the coarse placement over the holder, per axis [m].",
        unit="m",
        bounds=(0.0, 0.02),
    )
    align_tol_m: float = field(
        0.5e-3,
        "the person goes on to insert when the perceived error is below this [m].",
        unit="m",
        bounds=(1e-05, 0.01),
    )


@dataclass(frozen=True)
class PendantOperatorConfig(Config):
    """A person jogging the robot with the PolyScope jog buttons, aligning the held part with
    the holder by eye (observe–move).
    """

    timing: HumanTiming = field(HumanTiming(), "reaction and checking times.")
    judgement: VisualJudgement = field(
        VisualJudgement(),
        "how well the person judges the part over the bore by eye; lowers once it looks centred.",
    )
    observe_s: float = field(
        1.5,
        "mean time of one observe step of an observe–move cycle: look, judge, choose and press "
        "the next button [s].",
        unit="s",
        bounds=(0.1, 10.0),
    )
    observe_sd_s: float = field(0.4, "its standard deviation [s].", unit="s", bounds=(0.0, 5.0))
    coarse_speed: float = field(
        0.05,
        "jog speed for the long moves (lift, transfer) [m/s].",
        unit="m/s",
        bounds=(0.0001, 0.25),
    )
    descend_speed: float = field(
        0.01,
        "jog speed while lowering the part onto the holder [m/s].",
        unit="m/s",
        bounds=(0.0001, 0.25),
    )
    fine_speed: float = field(
        0.005,
        "jog speed for the alignment presses [m/s].",
        unit="m/s",
        bounds=(0.0001, 0.25),
    )
    fine_below_m: float = field(
        0.01,
        "perceived errors smaller than this are corrected at ``fine_speed`` [m].",
        unit="m",
        bounds=(0.0, 0.1),
    )
    press_sd_s: float = field(
        0.05,
        "standard deviation of the moment a press is released against the planned one [s] (timing "
        "error of the finger).",
        unit="s",
        bounds=(0.0, 1.0),
    )
    min_press_s: float = field(
        0.1,
        "shortest press [s] (a tap on the touch screen).",
        unit="s",
        bounds=(0.0, 1.0),
    )
    hover_m: float = field(
        0.01,
        "intended height of the part's bottom over the holder top before the fine alignment [m].",
        unit="m",
        bounds=(0.002, 0.05),
    )
    safe_height_m: float = field(
        0.06,
        "transfer height of the part's bottom above the box rim [m].",
        unit="m",
        bounds=(0.01, 0.3),
    )
    retry_lift_m: float = field(
        0.003,
        "after a failed attempt the part is jogged up until its bottom is this far above the "
        "holder top [m].",
        unit="m",
        bounds=(0.0005, 0.02),
    )
    max_attempts: int = field(
        12,
        "the person gives up after this many insertion attempts.",
        bounds=(1, 100),
    )


@dataclass(frozen=True)
class HandGuideOperatorConfig(Config):
    """A person dragging the arm in freedrive by the tool and pushing the part into the holder.

    The hand is a force source with a PI law on the perceived position error (the person pushes
    harder the longer the part stays off target), limited to ``max_force_n``; while inserting it
    adds a steady downward ``push_force_n``.
    """

    timing: HumanTiming = field(
        HumanTiming(notice_stop_s=0.35, notice_stop_sd_s=0.1, check_s=1.0),
        "reaction and checking times.",
    )
    judgement: VisualJudgement = field(
        VisualJudgement(align_sd_m=1.0e-3, align_tol_m=0.6e-3),
        "how well the person judges the part over the bore by eye; pushes down once it looks "
        "centred and has slowed below ``settle_speed``.",
    )
    stiffness: float = field(
        300.0,
        "proportional gain of the hand's force law [N/m] (arm endpoint stiffness).",
        unit="N/m",
        bounds=(10.0, 5000.0),
    )
    integral: float = field(300.0, "integral gain [N/(m·s)].", unit="N/(m·s)", bounds=(0.0, 5000.0))
    max_force_n: float = field(
        40.0,
        "largest hand force while guiding [N].",
        unit="N",
        bounds=(5.0, 150.0),
    )
    push_force_n: float = field(
        20.0,
        "downward force while pushing the part into the holder [N].",
        unit="N",
        bounds=(0.0, None),
    )
    observe_s: float = field(
        0.3,
        "how often the person refreshes the perceived target [s].",
        unit="s",
        bounds=(0.01, 5.0),
    )
    settle_speed: float = field(
        0.003,
        "the part must have slowed below this before the push (with ``judgement.align_tol_m``) "
        "[m/s].",
        unit="m/s",
        bounds=(0.0001, 0.1),
    )
    hover_m: float = field(
        0.008,
        "intended height of the part's bottom over the holder top before pushing [m].",
        unit="m",
        bounds=(0.002, 0.05),
    )
    safe_height_m: float = field(
        0.06,
        "transfer height of the part's bottom above the box rim [m].",
        unit="m",
        bounds=(0.01, 0.3),
    )
    via_tol_m: float = field(
        0.01,
        "a transfer via point counts as reached within this distance [m].",
        unit="m",
        bounds=(0.001, 0.05),
    )
    retry_lift_m: float = field(
        0.005,
        "after a failed attempt the part is lifted this far [m].",
        unit="m",
        bounds=(0.0005, 0.02),
    )
    confirm_s: float = field(
        0.5,
        "time from noticing that the part is in to pressing the confirm button [s].",
        unit="s",
        bounds=(0.0, 5.0),
    )
    max_attempts: int = field(
        12,
        "the person gives up after this many insertion attempts.",
        bounds=(1, 100),
    )

    def check(self) -> None:
        if self.push_force_n > self.max_force_n:
            raise self.error(
                "push_force_n",
                f"= {self.push_force_n!r} is more than max_force_n = {self.max_force_n!r} N",
            )


def draw_time(rng: np.random.Generator, mean: float, sd: float, floor: float = 0.0) -> float:
    """A human duration [s]: normal(mean, sd), never below ``floor`` nor below a fifth of the
    mean (a person is never infinitely fast)."""
    return float(max(rng.normal(mean, sd), floor, 0.2 * mean))


def alignment_bias(rng: np.random.Generator, sd: float) -> np.ndarray:
    """The visual alignment error of one insertion attempt (3,) [m]: horizontal, normal with
    ``sd`` per axis, clipped to 3 sd; no vertical component (heights are judged separately)."""
    e = np.clip(rng.normal(0.0, sd, 2), -3.0 * sd, 3.0 * sd) if sd > 0 else np.zeros(2)
    return np.array([e[0], e[1], 0.0])


def perceive(
    true_offset: np.ndarray, bias: np.ndarray, rng: np.random.Generator, look_sd: float
) -> np.ndarray:
    """What the person believes the part-to-target offset (3,) [m] is: the truth plus the
    attempt's bias plus a fresh horizontal error of this look."""
    look = np.zeros(3)
    if look_sd > 0:
        look[:2] = rng.normal(0.0, look_sd, 2)
    return np.asarray(true_offset, float) + bias + look


def plan_press(
    perceived: np.ndarray,
    cfg: PendantOperatorConfig,
    rng: np.random.Generator,
    axes: tuple[int, ...] = (0, 1, 2),
    tol: float | None = None,
) -> tuple[JogCommand, float] | None:
    """One move of an observe–move cycle: the button for the axis (among ``axes``) with the
    largest perceived error and how long to hold it [s], or None when every error on ``axes``
    is within ``tol`` [m] (default ``judgement.align_tol_m``).

    The speed is ``coarse_speed`` for errors beyond ``fine_below_m``, else ``fine_speed``; the
    hold time is the distance over the speed plus the finger's timing error, at least
    ``min_press_s``.
    """
    e = np.asarray(perceived, float)
    ax = max(axes, key=lambda a: abs(e[a]))
    dist = abs(float(e[ax]))
    if dist < (cfg.judgement.align_tol_m if tol is None else tol):
        return None
    speed = cfg.coarse_speed if dist > cfg.fine_below_m else cfg.fine_speed
    hold = max(cfg.min_press_s, dist / speed + rng.normal(0.0, cfg.press_sd_s))
    return JogCommand(ax, 1 if e[ax] > 0 else -1, speed), float(hold)


def hand_force(
    error: np.ndarray, integral: np.ndarray, cfg: HandGuideOperatorConfig, push_down_n: float = 0.0
) -> np.ndarray:
    """The hand's force on the tool (3,) [N], base axes: ``stiffness · error + integral_gain ·
    ∫error`` plus ``push_down_n`` along −z. The push keeps priority: the guiding part is
    limited to ``max_force_n − push_down_n``, so the total never exceeds ``max_force_n``.

    Args:
        error: perceived target minus part position (3,) [m].
        integral: the time integral of ``error`` (3,) [m·s].
        cfg: the hand's parameters.
        push_down_n: steady downward push [N].
    """
    guide = cfg.stiffness * np.asarray(error, float) + cfg.integral * np.asarray(integral, float)
    push = np.array([0.0, 0.0, -push_down_n])
    room = max(cfg.max_force_n - push_down_n, 0.0)
    g = float(np.linalg.norm(guide))
    if g > room:
        guide = guide * (room / g)
    return guide + push
