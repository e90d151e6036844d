"""Spiral search for a hole: the classic baseline (Park et al. 2020; ConnTact).

While the tool presses the peg onto the surface with a constant force along the task-frame z
axis, the TCP set point moves on an Archimedean spiral in the task frame's xy plane,

    r(θ) = r0 + b θ,   b = pitch / 2π,

until the peg drops into the bore (detected elsewhere, e.g. by the z position) or the budget is
used up. The spiral is a pure function of time on the **robot clock**: the caller passes
``t`` (seconds, e.g. ``robot.time``), nothing here reads a wall clock, and the same times give
the same offsets.

Constant linear speed. With a constant angular rate the set point would crawl near the centre
and race on the outer turns (speed r ω), so the force-controlled contact would either waste
time or slip and skip. Instead θ(t) is obtained from the arc length s(θ) so that the set point
moves at ``linear_speed`` along the spiral. Near the centre that would need an angular rate up
to linear_speed / b (62 rad/s with the defaults), which no force-mode loop follows, so the
angular rate is capped at ``max_angular_rate``: inside the radius ``linear_speed /
max_angular_rate`` the spiral turns at the capped rate, outside it at constant linear speed.

Why the pitch must stay below the capture width. A peg whose axis comes within
``ρ = c / 2 + w`` of the bore axis is caught (c the diametral clearance, w the radial width of
the bore's chamfer): its tip lands inside the bore or on the chamfer, which guides it in under
the press force. Neighbouring turns are ``pitch`` apart along every ray, so every point within
the searched disc is within ``pitch / 2`` of the path. The bore cannot be jumped over if
``pitch / 2 < ρ``, i.e. ``pitch < c + 2 w`` (:func:`max_pitch`). For the 0.5 mm clearance bore
with a 0.5 mm chamfer that is 1.5 mm. The default 0.5 mm/turn is a third of it: capture is then
guaranteed even without the chamfer's help (``pitch / 2 = c / 2``: a sharp edge, or a tilted
peg whose chamfer does not engage) and, with it, the force-controlled TCP may lag the set point
by up to 0.5 mm without a gap opening.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tendtree.skills.config_io import Config, field
from tendtree.skills.errors import ConfigError


def max_pitch(diametral_clearance: float, chamfer_width: float = 0.0) -> float:
    """Largest spiral pitch [m/turn] that cannot jump over a bore.

    Args:
        diametral_clearance: bore diameter minus peg diameter [m].
        chamfer_width: radial width of the bore's entry chamfer [m].

    Returns:
        ``diametral_clearance + 2 * chamfer_width`` [m/turn]: twice the capture radius.
    """
    if diametral_clearance < 0.0 or chamfer_width < 0.0:
        raise ConfigError(
            f"clearance and chamfer must be >= 0 [m], got {diametral_clearance}, {chamfer_width}"
        )
    return diametral_clearance + 2.0 * chamfer_width


@dataclass(frozen=True)
class SpiralConfig(Config):
    """Parameters of the spiral search, in the task frame (the defaults argued field by field)."""

    pitch: float = field(
        0.5e-3,
        "radial growth per turn [m/turn]. 0.5 mm: a third of the capture limit (max_pitch) of "
        "a 0.5 mm clearance bore with a 0.5 mm chamfer, see the module docstring.",
        unit="m",
        positive=True,
    )
    start_radius: float = field(
        0.0,
        "radius at t = 0 [m] (below max_radius). 0: the search starts at the taught pose, "
        "where the hole is most likely, without a jump of the set point.",
        unit="m",
        bounds=(0.0, None),
    )
    max_radius: float = field(
        5e-3,
        "the search ends at this radius [m]. 5 mm: the paper's execution uncertainty adds "
        "2-4 mm to the taught pose, plus ~1 mm of teaching and replay error. Ten turns at the "
        "default pitch (ConnTact's max_cycles is 10 too).",
        unit="m",
        positive=True,
    )
    linear_speed: float = field(
        5e-3,
        "speed of the set point along the spiral [m/s]. 5 mm/s, inside ConnTact's range "
        "(0.15 Hz on 2-12 mm radii is 1.9-11 mm/s): slow enough for the admittance loop to "
        "follow under 10 N of friction, and the 5 mm disc is covered in ~32 s.",
        unit="m/s",
        positive=True,
    )
    max_angular_rate: float = field(
        2.0 * math.pi,
        "cap on dθ/dt [rad/s]. 2π (one turn per second), reached inside r = 0.8 mm; "
        "ConnTact's 0.15 Hz is far slower on its large radii.",
        unit="rad/s",
        positive=True,
    )
    max_time: float = field(
        40.0,
        "time budget [s]. 40 s: the full 5 mm spiral takes ~32 s at the defaults, the rest is "
        "margin; a trial must not run forever.",
        unit="s",
        positive=True,
    )
    press_force: float = field(
        10.0,
        "force pressing the peg onto the surface along -z of the task frame [N] (positive "
        "number). 10 N: the amplitude of the RRRL actions, so the baseline and the learned "
        "policy push equally hard; ConnTact warns at 40 N and Shi et al.'s spiral baseline "
        "peaked at 35 N.",
        unit="N",
        bounds=(0.0, None),
    )
    phase: float = field(
        0.0, "start angle of the spiral in the task frame [rad].", unit="rad", bounds=(None, None)
    )

    def check(self) -> None:
        if self.start_radius >= self.max_radius:
            raise self.error(
                "start_radius",
                f"({self.start_radius}) must be below max_radius ({self.max_radius})",
            )


def _arc(u: np.ndarray | float) -> np.ndarray | float:
    """Arc length of the spiral from the pole, in units of b: ∫ sqrt(1 + u²) du."""
    return 0.5 * (u * np.sqrt(1.0 + u * u) + np.arcsinh(u))


class Spiral:
    """An Archimedean spiral parametrised on the robot clock.

    Args:
        config: spiral parameters.
        t_start: robot-clock time at which the search starts [s]; ``t`` before it gives the
            start point.
    """

    def __init__(self, config: SpiralConfig | None = None, t_start: float = 0.0) -> None:
        self.config = config if config is not None else SpiralConfig()
        if not math.isfinite(t_start):
            raise ConfigError(f"t_start must be finite [s], got {t_start!r}")
        self.t_start = float(t_start)
        c = self.config
        self._b = c.pitch / (2.0 * math.pi)  # [m/rad]
        u0 = c.start_radius / self._b
        self._u0 = u0
        # Radius inside which the angular rate cap is active: there v / sqrt(r² + b²) > ω_max.
        r_cap_sq = (c.linear_speed / c.max_angular_rate) ** 2 - self._b**2
        r_cap = math.sqrt(r_cap_sq) if r_cap_sq > 0.0 else 0.0
        r_cap = min(max(r_cap, c.start_radius), c.max_radius)
        self._u_cap = r_cap / self._b
        self._t_cap = (self._u_cap - u0) / c.max_angular_rate  # time spent at the capped rate
        self._s_cap = float(_arc(self._u_cap))
        u_max = c.max_radius / self._b
        t_to_max = self._t_cap + self._b * (float(_arc(u_max)) - self._s_cap) / c.linear_speed
        self._u_max = u_max
        self._t_to_max = t_to_max

    @property
    def duration(self) -> float:
        """Time from the start until the search ends [s]: the radius or the time budget."""
        return min(self._t_to_max, self.config.max_time)

    @property
    def time_to_max_radius(self) -> float:
        """Time the spiral needs to reach ``max_radius`` [s]."""
        return self._t_to_max

    def _u(self, t: np.ndarray) -> np.ndarray:
        """θ + u0 (= r / b) at robot times t, held at the end of the search."""
        tau = np.clip(t - self.t_start, 0.0, self.duration)
        c = self.config
        u = np.empty_like(tau)
        inner = tau <= self._t_cap
        u[inner] = self._u0 + c.max_angular_rate * tau[inner]
        outer = ~inner
        if np.any(outer):
            # Invert the arc length by Newton's method: s(u) is convex and increasing, and the
            # start u ≈ sqrt(2 s) is already within a few per cent except near the pole.
            s = self._s_cap + c.linear_speed * (tau[outer] - self._t_cap) / self._b
            x = np.maximum(np.sqrt(2.0 * s), self._u_cap)
            for _ in range(50):
                step = (_arc(x) - s) / np.sqrt(1.0 + x * x)
                x = x - step
                if np.all(np.abs(step) <= 1e-13 * np.maximum(x, 1.0)):
                    break
            u[outer] = x
        return np.minimum(u, self._u_max)

    def _u_scalar(self, t: float) -> float:
        """Scalar :meth:`_u` with math functions: a control loop calls it every period."""
        if not math.isfinite(t):
            raise ConfigError(f"spiral time must be finite [s], got {t!r}")
        tau = min(max(t - self.t_start, 0.0), self.duration)
        c = self.config
        if tau <= self._t_cap:
            return min(self._u0 + c.max_angular_rate * tau, self._u_max)
        s = self._s_cap + c.linear_speed * (tau - self._t_cap) / self._b
        x = max(math.sqrt(2.0 * s), self._u_cap)
        for _ in range(50):
            step = (0.5 * (x * math.sqrt(1.0 + x * x) + math.asinh(x)) - s) / math.sqrt(1.0 + x * x)
            x -= step
            if abs(step) <= 1e-13 * max(x, 1.0):
                break
        return min(x, self._u_max)

    def radius(self, t: float) -> float:
        """Radius of the set point at robot time t [s] -> [m]."""
        return self._b * self._u_scalar(float(t))

    def offset(self, t: float) -> tuple[float, float]:
        """Set-point offset (dx, dy) [m] in the task frame's xy plane at robot time t [s]."""
        u = self._u_scalar(float(t))
        r = self._b * u
        ang = u - self._u0 + self.config.phase
        return r * math.cos(ang), r * math.sin(ang)

    def offsets(self, t: np.ndarray) -> np.ndarray:
        """Offsets (K, 2) [m] at robot times t (K,) [s] (vectorised :meth:`offset`)."""
        arr = np.atleast_1d(np.asarray(t, dtype=float))
        if not np.all(np.isfinite(arr)):
            raise ConfigError("spiral time must be finite [s]")
        u = self._u(arr)
        r = self._b * u
        ang = u - self._u0 + self.config.phase
        return np.column_stack([r * np.cos(ang), r * np.sin(ang)])

    def finished(self, t: float) -> bool:
        """True once the radius reached ``max_radius`` or the time budget is used up."""
        return float(t) - self.t_start >= self.duration
