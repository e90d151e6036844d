"""The RRRL action sets, the α guard (eq. 8), the reward (eq. 9) and the state normaliser.

Actions are wrenches ``[Fx, Fy, Fz, Mx, My, Mz]`` in the TCP frame, in the robot protocol's sign
convention: a positive ``Fz`` is the tool pushing along its own z axis, i.e. into the hole. All
torques are 0: the orientation stays in position mode so the suction cup's bellows can comply
(paper, Action Design). Each set stores unit signs; :meth:`ActionSet.wrench` scales them by the
force amplitude (the paper's 10 N on every commanded axis).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from tendtree.skills.config_io import check_value
from tendtree.skills.errors import ConfigError

#: Force amplitude on every commanded axis (paper: 10 N, half of Inoue et al. 2017) [N].
DEFAULT_AMPLITUDE_N = 10.0
#: Maximum number of RRRL decision steps of one search (paper's k_max).
DEFAULT_K_MAX = 50
#: Size of the RRRL state, the 6-D wrench.
STATE_SIZE = 6


@dataclass(frozen=True, eq=False)
class ActionSet:
    """A named set of discrete wrench actions.

    Attributes:
        name: registry name, stored in checkpoints.
        wrenches: unit wrench of each action in the TCP frame, entries in {-1, 0, +1}
            (n_actions, 6); read-only.
        description: one line for reports.
    """

    name: str
    wrenches: np.ndarray
    description: str = ""

    def __post_init__(self) -> None:
        w = np.array(self.wrenches, dtype=np.float64)  # a private copy, frozen below
        if w.ndim != 2 or w.shape[1] != 6 or w.shape[0] < 2:
            raise ConfigError(
                f"action set '{self.name}': wrenches must be (n >= 2, 6), got {w.shape}"
            )
        if not np.all(np.isfinite(w)):
            raise ConfigError(f"action set '{self.name}': wrenches must be finite")
        if len({row.tobytes() for row in w}) != len(w):
            raise ConfigError(f"action set '{self.name}': two actions have the same wrench")
        w.flags.writeable = False
        object.__setattr__(self, "wrenches", w)

    @property
    def n_actions(self) -> int:
        """Number of discrete actions."""
        return int(self.wrenches.shape[0])

    def __len__(self) -> int:
        return self.n_actions

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ActionSet):
            return NotImplemented
        return self.name == other.name and np.array_equal(self.wrenches, other.wrenches)

    __hash__ = None  # type: ignore[assignment]  # holds an array; equal sets need not hash equal

    def wrench(self, index: int, amplitude: float = DEFAULT_AMPLITUDE_N) -> np.ndarray:
        """Commanded wrench of action ``index`` in the TCP frame [N, N·m] (6,), a new array.

        Args:
            index: action index in ``[0, n_actions)``.
            amplitude: force on every commanded axis [N], > 0.
        """
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise TypeError(f"action index must be an integer, got {index!r}")
        if not 0 <= index < self.n_actions:
            raise IndexError(
                f"action {index} out of range for '{self.name}' ({self.n_actions} actions)"
            )
        check_value("amplitude", amplitude, positive=True, unit="N")
        return self.wrenches[int(index)] * float(amplitude)


PAPER_4 = ActionSet(
    "paper_4",
    np.array(
        [
            [+1, +1, +1, 0, 0, 0],
            [+1, -1, +1, 0, 0, 0],
            [-1, +1, +1, 0, 0, 0],
            [-1, -1, +1, 0, 0, 0],
        ]
    ),
    "paper eq. (10): +Fz with both lateral forces (the best set, 69 % random-policy success)",
)

FZ_PLUS_ONE_AXIS = ActionSet(
    "fz_plus_one_axis",
    np.array(
        [
            [+1, 0, +1, 0, 0, 0],
            [-1, 0, +1, 0, 0, 0],
            [0, +1, +1, 0, 0, 0],
            [0, -1, +1, 0, 0, 0],
        ]
    ),
    "+Fz with one lateral force (Inoue et al. 2017; paper: 60 % random-policy success)",
)

# The paper's "operational space controller" set (Luo et al. 2019; 32 % random-policy success)
# is not listed. We read it as one signed force along one TCP axis at a time, torques 0 as in
# the other sets (orientation held in position mode), including -Fz which lifts the part: 6
# actions. It is the set that does not exploit the natural constraint of pushing into the hole.
OPERATIONAL_SPACE_6D = ActionSet(
    "operational_space_6d",
    np.array(
        [
            [+1, 0, 0, 0, 0, 0],
            [-1, 0, 0, 0, 0, 0],
            [0, +1, 0, 0, 0, 0],
            [0, -1, 0, 0, 0, 0],
            [0, 0, +1, 0, 0, 0],
            [0, 0, -1, 0, 0, 0],
        ]
    ),
    "one signed force along one TCP axis at a time (paper: 32 % random-policy success)",
)

_REGISTRY: dict[str, ActionSet] = {
    s.name: s for s in (PAPER_4, FZ_PLUS_ONE_AXIS, OPERATIONAL_SPACE_6D)
}

#: Read-only view of the registered action sets by name.
ACTION_SETS: Mapping[str, ActionSet] = MappingProxyType(_REGISTRY)


def get_action_set(name: str) -> ActionSet:
    """The registered action set called ``name``; ConfigError lists the known names."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ConfigError(
            f"unknown action set '{name}' (known: {', '.join(sorted(_REGISTRY))})"
        ) from None


def register_action_set(action_set: ActionSet) -> None:
    """Add a custom action set; re-registering the same wrenches under its name is a no-op."""
    known = _REGISTRY.get(action_set.name)
    if known is not None and known != action_set:
        raise ConfigError(
            f"action set '{action_set.name}' is already registered with other wrenches"
        )
    _REGISTRY[action_set.name] = action_set


def alpha(cp_xyz: np.ndarray, dfp_xyz: np.ndarray, radius_D: float) -> int:
    """The α guard of eq. (8): 1 (RL policy acts) if ``‖CP − DFP‖ < D``, else 0 (π_H acts).

    Args:
        cp_xyz: current position (3,) [m].
        dfp_xyz: desired final position, the taught (uncertain) DFP (3,) [m].
        radius_D: radius D of the region [m], > 0; the paper suggests at least twice the final
            positioning error of π_H.
    """
    check_value("radius_D", radius_D, positive=True, unit="m")
    distance = float(np.linalg.norm(_xyz("cp_xyz", cp_xyz) - _xyz("dfp_xyz", dfp_xyz)))
    return 1 if distance < radius_D else 0


def reward(
    success: bool,
    k: int,
    k_max: int,
    cp_xyz: np.ndarray,
    true_dfp_xyz: np.ndarray,
) -> float:
    """The reward of eq. (9): ``1 − k/k_max`` on success, else ``−‖CP − DFP‖`` in millimetres.

    The distance is taken in **millimetres**, not metres: the search starts 2–4 mm from the hole,
    and in metres the per-step penalty (about −0.003) would vanish next to the success reward,
    leaving the agent no signal about getting closer. In mm a step 3 mm away costs −3.

    Args:
        success: True if the part is inserted at this step.
        k: number of RRRL steps taken so far in the episode, in ``[0, k_max]``.
        k_max: maximum number of steps of one search, > 0.
        cp_xyz: current position (3,) [m].
        true_dfp_xyz: true position of the hole (known in training only) (3,) [m].

    Returns:
        The reward [1 on success, mm otherwise].
    """
    if isinstance(k_max, bool) or not isinstance(k_max, (int, np.integer)) or k_max < 1:
        raise ConfigError(f"k_max must be a positive integer, got {k_max!r}")
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k <= k_max:
        raise ConfigError(f"k must be an integer in [0, k_max={k_max}], got {k!r}")
    if success:
        return 1.0 - k / k_max
    distance_m = float(np.linalg.norm(_xyz("cp_xyz", cp_xyz) - _xyz("true_dfp_xyz", true_dfp_xyz)))
    return -1000.0 * distance_m


def _xyz(name: str, value: np.ndarray) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a finite (3,) position [m], got {value!r}")
    return v


@dataclass(frozen=True)
class WrenchNormaliser:
    """Per-channel scaling of the RRRL state for the Q-network, then clipping.

    ``state = clip(raw / scale, -clip, clip)``: contact forces of a few to tens of N and
    torques of a fraction of a N·m become values of order 1, and clipping keeps an impact spike
    from saturating the ReLU layers. The first six channels are the wrench; a richer state
    layout (:mod:`tendtree.skills.rrrl.state`) appends its own channels and scales.

    Attributes:
        scale: divisor of each channel, ``[Fx, Fy, Fz, Mx, My, Mz]`` [N, N, N, N·m, N·m, N·m]
            then any further channels of the layout (e.g. D [m] for a lateral displacement).
        clip: bound of each normalised channel [1].
    """

    scale: tuple[float, ...] = field(default=(10.0, 10.0, 10.0, 1.0, 1.0, 1.0))
    clip: float = 5.0

    def __post_init__(self) -> None:
        try:
            scale = tuple(float(s) for s in self.scale)
        except (TypeError, ValueError):
            scale = ()
        if len(scale) < STATE_SIZE or not all(math.isfinite(s) and s > 0.0 for s in scale):
            raise ConfigError(
                f"normaliser scale must be at least 6 finite values > 0, got {self.scale!r:.100}"
            )
        object.__setattr__(self, "scale", scale)
        check_value("normaliser clip", self.clip, positive=True)

    @classmethod
    def from_scales(
        cls,
        force_n: float = 10.0,
        torque_nm: float = 1.0,
        clip: float = 5.0,
        extra: tuple[float, ...] = (),
    ) -> WrenchNormaliser:
        """Normaliser with one scale for forces [N], one for torques [N·m], then ``extra``."""
        return cls((force_n,) * 3 + (torque_nm,) * 3 + tuple(extra), clip)

    @property
    def size(self) -> int:
        """Number of state channels."""
        return len(self.scale)

    def __call__(self, raw: np.ndarray) -> np.ndarray:
        """Normalised state(s) (..., n) float32 of raw state(s) (..., n) (wrench [N, N·m] first)."""
        w = np.asarray(raw, dtype=np.float64)
        if w.shape[-1:] != (self.size,):
            raise ValueError(
                f"state must have {self.size} channels in its last axis, got shape {w.shape}"
            )
        return np.clip(w / np.asarray(self.scale), -self.clip, self.clip).astype(np.float32)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (lists and floats) for checkpoints and JSON summaries."""
        return {"scale": list(self.scale), "clip": float(self.clip)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> WrenchNormaliser:
        """Inverse of :meth:`to_dict`; ConfigError on missing or extra keys."""
        if not isinstance(data, Mapping) or set(data) != {"scale", "clip"}:
            got = sorted(data) if isinstance(data, Mapping) else type(data).__name__
            raise ConfigError(f"normaliser dict must have keys ['clip', 'scale'], got {got}")
        scale = data["scale"]
        if not isinstance(scale, (list, tuple)):
            raise ConfigError(f"normaliser scale must be a list, got {scale!r}")
        return cls(tuple(scale), data["clip"])
