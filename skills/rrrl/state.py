"""The RRRL state layouts: what the Q-network's input holds, channel by channel.

The paper's state is the 6-D wrench at the TCP in the TCP frame (``"wrench"``, the shipped
policy's). With the wrench alone, a policy far from the bore (4-5 mm) sees almost the same
wrench wherever it has already searched, and wanders. ``"wrench+lateral"`` adds the TCP's
lateral displacement since the search's start, in the taught hole frame (the DFP's x and y
axes), so that the policy knows where it has searched. It is measured from the TCP pose only
(no simulator truth), so the simulated cell, ursim and a UR5e compute the same state; the
normaliser scales it by the region radius D (1 = the edge of the α-guard region).

A checkpoint records its layout (``state_layout``); a file without one is a ``"wrench"`` policy.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from tendtree.skills.errors import ConfigError

#: The wrench alone (the paper's state).
WRENCH = "wrench"
#: The wrench, then the TCP's lateral displacement since the search's start (hole frame) [m].
WRENCH_LATERAL = "wrench+lateral"

#: Channel names of each layout, in the order of the network's input.
STATE_LAYOUTS = MappingProxyType(
    {
        WRENCH: ("Fx", "Fy", "Fz", "Mx", "My", "Mz"),
        WRENCH_LATERAL: ("Fx", "Fy", "Fz", "Mx", "My", "Mz", "dx", "dy"),
    }
)


def check_layout(layout: str) -> str:
    """``layout`` if it is a known state layout, else ConfigError naming the known ones."""
    if layout not in STATE_LAYOUTS:
        raise ConfigError(
            f"unknown RRRL state layout {layout!r}; known: {', '.join(STATE_LAYOUTS)}"
        )
    return layout


def layout_size(layout: str) -> int:
    """Number of channels of a state layout."""
    return len(STATE_LAYOUTS[check_layout(layout)])


def lateral_displacement(
    base_T_start: np.ndarray, base_T_tcp: np.ndarray, base_T_dfp: np.ndarray
) -> np.ndarray:
    """TCP displacement since the search's start in the DFP's tool plane (2,) [m].

    Args:
        base_T_start: the TCP pose at the search's start (4, 4), base frame.
        base_T_tcp: the TCP pose now (4, 4), base frame.
        base_T_dfp: the taught DFP (4, 4); its x and y axes span the hole's plane.

    Returns:
        ``[d · x_dfp, d · y_dfp]`` with ``d`` the TCP's displacement [m].
    """
    d = np.asarray(base_T_tcp)[:3, 3] - np.asarray(base_T_start)[:3, 3]
    axes = np.asarray(base_T_dfp)[:3, :2]  # (3, 2): the hole frame's x and y in the base frame
    return d @ axes
