"""IbvsFollowConfig: the parameters of IBVS following (:mod:`tendtree.behaviours.ibvs_follow`):
the law and its gains, the rate filter, loss and re-acquisition, feedback to the person, and
yield on contact."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from tendtree.skills.config_io import Config, field
from tendtree.skills.feature_rate import FeatureRateConfig
from tendtree.skills.ibvs import IbvsConfig
from tendtree.skills.operator_models import FreedriveConfig

#: The IBVS laws a follower can use.
LAWS = ("feedforward", "proportional")


def _yield_admittance() -> FreedriveConfig:
    # 2.5 N dead band above the tool's inertia while following (~1.5 N at 0.4 m/s); a hand that
    # pushes at 0.1 m/s meets 2.5 + 0.1/0.04 = 5 N while the arm gives way
    return FreedriveConfig(gain=0.04, breakaway_n=2.5, max_speed=0.4)


def _following_gains() -> IbvsConfig:
    # following a moving part needs a higher gain than ViSP's static-target defaults (lag ∝ 1/λ)
    # and speed limits above a person's 0.5 m/s
    return IbvsConfig(
        gain_zero=6.0, gain_inf=2.5, gain_slope=60.0, max_linear_speed=0.6, max_angular_speed=1.5
    )


@dataclass(frozen=True)
class IbvsFollowConfig(Config):
    """Parameters of IBVS following."""

    SECTION: ClassVar[str] = "follow"

    ibvs: IbvsConfig = field(
        default_factory=_following_gains, doc="the control law's parameters (following gains)"
    )
    law: str = field(
        "feedforward",
        "'feedforward' (tracking: the target's error rate fed forward) or 'proportional' "
        "(v = −λ L⁺ e only, lags a moving part by v/λ)",
        choices=LAWS,
    )
    feature_rate: FeatureRateConfig = field(
        default_factory=FeatureRateConfig, doc="the filter that estimates the target's motion"
    )
    feedforward_ramp_s: float = field(
        0.2,
        "the feed-forward term ramps in over this long after the marker is acquired [s]",
        unit="s",
        bounds=(0.0, 5.0),
    )
    feedforward_min_rate: float = field(
        0.3,
        "the feed-forward fades in between this and twice this norm of the estimated target "
        "rate (normalised units; about 0.01 m/s of the part at the DVSP), off below it [1/s]",
        unit="1/s",
        bounds=(0.0, 100.0),
    )
    latency_s: float = field(
        0.0,
        "camera latency the law predicts over: the camera motion between frames is taken at "
        "the exposures and the error predicted to now (0 for the default simulated camera; "
        "0.03-0.1 s for a USB camera) [s]",
        unit="s",
        bounds=(0.0, 0.5),
    )
    latency_from_camera: bool = field(
        True,
        "when the robot reports each frame's age (``camera_frame_age()``: a camera stream "
        "stamped with the controller's clock) the law predicts over that age instead of "
        "latency_s (a robot that does not report it: latency_s)",
    )
    camera_rate_hz: float = field(
        30.0, "rate at which frames are processed [Hz]", unit="Hz", bounds=(1.0, 120.0)
    )
    qdd_max: float = field(
        8.0,
        "largest joint acceleration IBVS commands [rad/s²]",
        unit="rad/s²",
        positive=True,
        bounds=(0.0, 100.0),
    )
    settle_error_px: float = field(
        0.05,
        "mean RMS feature error over settle_time_s counted as converged [px] (a small marker's "
        "tilt shows as a fraction of a pixel: settled at 0.1-0.4 px, taught poses were up to "
        "1.5° off)",
        unit="px",
        positive=True,
    )
    settle_time_s: float = field(
        1.0, "how long the error must stay converged [s]", unit="s", bounds=(0.0, None)
    )
    lost_grace_s: float = field(
        3.0,
        "how long the robot waits for a lost marker to come back before the leaf fails [s]",
        unit="s",
        bounds=(0.0, 600.0),
    )
    predict_s: float = field(
        0.75,
        "after a loss the robot moves on with the part's last estimated motion this long (a "
        "person told after lost_notice_s stops about 0.5 s later), then holds [s]",
        unit="s",
        bounds=(0.0, 5.0),
    )
    search_backoff_m: float = field(
        0.06,
        "after the prediction the camera backs away along its optical axis this far, widening "
        "its view for a part that ended up near the image edge (0: hold where it is) [m]",
        unit="m",
        bounds=(0.0, 0.3),
    )
    search_speed: float = field(
        0.05, "speed of that back-off [m/s]", unit="m/s", positive=True, bounds=(0.0, 0.25)
    )
    lost_notice_s: float = field(
        0.2,
        "the person is told the part is lost once it has been missing this long [s]",
        unit="s",
        bounds=(0.0, 10.0),
    )
    slow_down_px: float = field(
        30.0,
        "the person is asked to slow down when the RMS feature error exceeds this [px]",
        unit="px",
        positive=True,
    )
    feedback_interval_s: float = field(
        2.0, "shortest interval between two 'slow down's [s]", unit="s", bounds=(0.0, 60.0)
    )
    qd_scale: float = field(
        0.5, "fraction of the joint speed limits IBVS may use", positive=True, bounds=(0.0, 1.0)
    )
    yield_on_contact: bool = field(
        True,
        "a push on the tool beyond yield_admittance.breakaway_n makes the arm give way "
        "(admittance along the push) instead of holding stiff",
    )
    yield_admittance: FreedriveConfig = field(
        default_factory=_yield_admittance,
        doc="how the arm gives way to a push while following (the freedrive admittance)",
    )
    yield_lead_s: float = field(
        0.04,
        "the push is predicted this far ahead from its rate of change (the 9.37 Hz wrist "
        "filter delays the reading by ~24 ms; 0: react on the reading) [s]",
        unit="s",
        bounds=(0.0, 0.2),
    )
    yield_lead_gate: float = field(
        0.7,
        "the prediction acts only while the reading exceeds this fraction of the breakaway "
        "force (below it the tool's own inertia, up to 1.4 N at 0.4 m/s, would read as pushes)",
        bounds=(0.0, 1.0),
    )
    yield_inertia: bool = field(
        True,
        "the tool's inertial load (its mass times the acceleration of its centre of mass, from "
        "the reported joint motion: skills.tool_inertia) is taken out of the reading before "
        "it is compared with the breakaway force, when the robot reports its payload",
    )
    timeout_s: float = field(180.0, "longest demonstration accepted [s]", unit="s", positive=True)
    wait_for_operator: bool = field(
        True, "also require the operator to report the demonstration done"
    )

    def check(self) -> None:
        # the sampled loop ε_{k+1} = (1 − λT) ε_k: no overshoot needs λ0 · T < 1 (skills.ibvs)
        if self.ibvs.gain_zero >= self.camera_rate_hz:
            raise self.error(
                "ibvs.gain_zero",
                f"(λ0 = {self.ibvs.gain_zero} 1/s) must be below camera_rate_hz "
                f"({self.camera_rate_hz} Hz): λ0 · T >= 1 overshoots at every frame",
            )
