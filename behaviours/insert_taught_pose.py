"""Insertion without search: press straight down at the taught pose (the no-search baseline).

Blackboard contract (shared by every insertion leaf, see :mod:`tendtree.behaviours.insertion`):
reads ``PRE_INSERT`` and ``BASE_T_DFP``; zeroes the F/T; succeeds when the TCP has reached
``success_fraction`` of the bore depth along the DFP's tool axis (and stayed ``settle_s``);
writes ``INSERTION`` (``success``, ``reason``, ``time_s``, ``max_wrench_n``, ``depth_m``, ...);
stops force mode when it ends or is pre-empted.

Behaviour: UR force mode along the tool axis of the pre-insertion pose with ``press_force_n``,
every other axis held at the taught pose. No lateral motion: an aligned part slides in (about
2 s at the 20 mm/s approach), a part displaced by more than the chamfers' capture rests on the
rim until ``time_budget_s`` is used up and the leaf fails.
"""

from __future__ import annotations

from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.insertion import InsertionConfig, InsertionLeaf
from tendtree.skills.errors import ConfigError


class InsertTaughtPose(InsertionLeaf):
    """Press the part in at the taught pose, no search.

    Args:
        config: shared insertion parameters (``time_budget_s`` is the pressing budget).
        press_force_n: force along the tool axis [N] (the RRRL action amplitude, 10 N).
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    leaf_name = "none"

    def __init__(
        self,
        config: InsertionConfig | None = None,
        *,
        press_force_n: float = 10.0,
        name: str = "Insert at taught pose",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(config, name=name, namespace=namespace)
        if not press_force_n > 0.0:
            raise ConfigError(f"press_force_n must be > 0 [N], got {press_force_n!r}")
        self.press_force_n = float(press_force_n)

    def begin(self) -> None:
        self.robot.force_mode(self.force_command(self.press_force_n))
