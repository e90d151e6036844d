"""The simulated demonstrator: a human hand carrying the part along a smooth, slightly shaky path.

The path is a chain of minimum-jerk legs between via points (pick place, lift, over the box,
above the bore, seated). Each leg has the bell-shaped speed profile of a reaching human hand
(Flash & Hogan 1985) with its peak at ``speed_m_s``; the hand may pause at every via point
(``via_pause_s``), slows to ``careful_fraction`` of its speed on the last leg into the bore, and
trembles: band-limited noise around ``tremor_hz`` that fades out at the via points and on the
last leg (the bore guides a careful hand). The hand holds the part through a soft weld to a
mocap body (see :mod:`tendtree.sim.cell`), never as a bare mocap body.

The demonstration runs on its own clock ``τ``, which advances at ``pace`` times the robot clock:
a person told to slow down or to stop (:class:`tendtree.sim.operator.SimOperator`) lowers their
pace, which follows its target with the time constant :data:`PACE_TIME_CONSTANT_S` (people do
not stop dead). Independently of the pace, a hand may cross the camera's view
(``occlusion_start_s``, ``occlusion_s``, on the robot clock): :meth:`Demonstrator.occluded`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendtree.sim.config import DemonstratorConfig
from tendtree.skills.transforms import make_T, rot_z

#: Shortest leg [s]: a short hop is still a deliberate movement.
MIN_LEG_S = 0.6
#: Time constant with which the person's pace follows its target [s].
PACE_TIME_CONSTANT_S = 0.25
#: Peak speed of a minimum-jerk profile over its mean speed.
MIN_JERK_PEAK_OVER_MEAN = 1.875


def min_jerk(s: np.ndarray | float) -> np.ndarray | float:
    """Minimum-jerk profile 10s³ − 15s⁴ + 6s⁵ for s in [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 + s * (-15.0 + 6.0 * s))


@dataclass
class _Segment:
    t0: float
    t1: float
    p0: np.ndarray
    p1: np.ndarray
    yaw0: float
    yaw1: float
    tremor: float  # tremor scale on this segment [0, 1]


class Demonstrator:
    """A planned demonstration: part poses over the demonstration's own clock.

    Args:
        cfg: demonstrator parameters.
        via: part positions (k, 3) [m] (the part frame: bottom centre, z up), first = current.
        yaws: part yaw at each via point [rad].
        t0: start time on the robot clock [s] (the demonstration clock starts there too).
        rng: randomness for the tremor.
        careful_last: number of final legs at ``careful_fraction`` of the speed, without tremor.
    """

    def __init__(
        self,
        cfg: DemonstratorConfig,
        via: np.ndarray,
        yaws: np.ndarray,
        t0: float,
        rng: np.random.Generator,
        careful_last: int = 1,
    ) -> None:
        self.cfg = cfg
        self.segments: list[_Segment] = []
        self.t0 = float(t0)
        t = self.t0
        n = len(via) - 1
        for k in range(n):
            careful = k >= n - careful_last
            dist = float(np.linalg.norm(via[k + 1] - via[k]))
            speed = cfg.speed_m_s * (cfg.careful_fraction if careful else 1.0)  # peak [m/s]
            dur = max(MIN_LEG_S, MIN_JERK_PEAK_OVER_MEAN * dist / speed)
            self.segments.append(
                _Segment(
                    t,
                    t + dur,
                    via[k].copy(),
                    via[k + 1].copy(),
                    float(yaws[k]),
                    float(yaws[k + 1]),
                    0.0 if careful else 1.0,
                )
            )
            t += dur
            if cfg.via_pause_s > 0.0 and k < n - 1:
                p, yaw = via[k + 1].copy(), float(yaws[k + 1])
                self.segments.append(_Segment(t, t + cfg.via_pause_s, p, p, yaw, yaw, 0.0))
                t += cfg.via_pause_s
        self.t_end_motion = t
        self.t_end = t + cfg.pause_s
        # tremor: sum of sinusoids around the centre frequency, random phases, per axis
        nf = 6
        self._freqs = cfg.tremor_hz * rng.uniform(0.6, 1.4, size=(3, nf))
        self._phases = rng.uniform(0, 2 * np.pi, size=(3, nf))
        self._amp = cfg.tremor_mm * 1e-3 * np.sqrt(2.0 / nf)
        # the demonstration clock
        self.pace = 1.0
        self.pace_target = 1.0
        self._tau = self.t0
        self._t = self.t0

    def _tremor(self, t: float) -> np.ndarray:
        return self._amp * np.sin(2 * np.pi * self._freqs * t + self._phases).sum(axis=1)

    # --- the demonstration clock ----------------------------------------------------------
    def tau(self, t: float) -> float:
        """The demonstration clock at robot time t [s] (without advancing it)."""
        return self._tau + max(0.0, t - self._t) * self.pace

    def advance(self, t: float) -> np.ndarray:
        """Advance the demonstration clock to robot time t [s] at the person's pace and return
        the pose the hand aims at then (base_T_part (4, 4))."""
        dt = t - self._t
        if dt > 0.0:
            self.pace += (self.pace_target - self.pace) * min(1.0, dt / PACE_TIME_CONSTANT_S)
            self._tau += dt * self.pace
            self._t = t
        return self.pose(self._tau)

    # --- the plan -------------------------------------------------------------------------
    def pose(self, tau: float) -> np.ndarray:
        """base_T_part (4, 4) the hand aims at, at demonstration time tau [s]."""
        seg = self.segments[-1]
        for s in self.segments:
            if tau < s.t1:
                seg = s
                break
        u = float(min_jerk((tau - seg.t0) / (seg.t1 - seg.t0)))
        p = seg.p0 + (seg.p1 - seg.p0) * u
        yaw = seg.yaw0 + (seg.yaw1 - seg.yaw0) * u
        if tau < self.t_end_motion:
            # the tremor fades in and out with the segment so that via points stay exact
            fade = np.sin(np.pi * np.clip((tau - seg.t0) / (seg.t1 - seg.t0), 0, 1)) ** 2
            p = p + seg.tremor * fade * self._tremor(tau)
        return make_T(rot_z(yaw), p)

    def planned_peak_speed(self) -> float:
        """The fastest the plan moves the part (tremor aside) [m/s]."""
        return max(
            MIN_JERK_PEAK_OVER_MEAN * float(np.linalg.norm(s.p1 - s.p0)) / (s.t1 - s.t0)
            for s in self.segments
        )

    def moving(self, t: float) -> bool:
        """Whether the hand is still moving at robot time t (the plan is not at its end)."""
        return self.tau(t) < self.t_end_motion

    def finished(self, t: float) -> bool:
        """Whether the demonstration (motion and final pause) is over at robot time t."""
        return self.tau(t) >= self.t_end

    def occluded(self, t: float) -> bool:
        """Whether a hand hides the marker from the camera at robot time t."""
        c = self.cfg
        start = self.t0 + c.occlusion_start_s
        return c.occlusion_s > 0.0 and start <= t < start + c.occlusion_s
