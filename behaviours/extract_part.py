"""ExtractPart: take the part out of its holder (grasp it where it sits, lift it clear).

A :class:`~tendtree.behaviours.pick.Pick` whose grasp pose is the taught DFP (the TCP pose of a
seated part, tool z into it): it descends onto the seated part, seals and lifts along the tool
axis. If the cup already holds the part (a search that did not seat it), it only lifts.

Blackboard: reads ``BASE_T_DFP``; writes ``BASE_T_SEATED``, the TCP pose *measured* when the
cup sealed on the seated part, unless it is already known (later extractions take the part
from where a search left it, 80 % deep or beside the bore): what a real cell knows of where the
bore is.
"""

from __future__ import annotations

import numpy as np

from tendtree.behaviours import keys
from tendtree.behaviours.base import DEFAULT_NAMESPACE
from tendtree.behaviours.pick import Pick, PickConfig


class ExtractPart(Pick):
    """Grasp the seated part at the DFP (or keep holding it) and lift it by ``config.lift_m``.

    Args:
        config: the pick parameters (``lift_m``: how far to pull it out).
        name: the leaf's name.
        namespace: the episode's blackboard namespace.
    """

    def __init__(
        self,
        config: PickConfig | None = None,
        *,
        name: str = "Extract part",
        namespace: str = DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(config, target_key=keys.BASE_T_DFP, name=name, namespace=namespace)
        self.writes(keys.BASE_T_SEATED)
        self.reads(keys.BASE_T_SEATED)

    def sealed_at(self, base_T_tcp: np.ndarray) -> None:
        try:
            known = self.bb.get(keys.BASE_T_SEATED) is not None
        except KeyError:
            known = False
        if not known:
            self.bb.set(keys.BASE_T_SEATED, np.array(base_T_tcp, float))
