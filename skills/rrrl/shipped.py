"""The shipped RRRL policy: package data of ``tendtree.skills.rrrl`` (``data/rrrl_default.pt``,
its learning curve beside it), read through :mod:`importlib.resources` so that it is found in a
checkout, an editable install and a wheel alike.

:data:`SHIPPED_COMMAND` reproduces it (add ``--out skills/rrrl/data/rrrl_default.pt`` to
overwrite it in a checkout); the checkpoint's ``training`` entry records the same settings.
"""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable

from tendtree.skills.rrrl.actions import ActionSet
from tendtree.skills.rrrl.checkpoint import Policy

#: File name of the shipped policy in the package data.
DEFAULT_POLICY_NAME = "rrrl_default.pt"
#: The training run that wrote the shipped policy (deterministic for its seed): domain
#: randomised over the population ranges, D 7 mm, base errors 2-5.5 mm, the search's force
#: ceiling 12 N, ``tendtree train``'s default learner (uniform replay, 2 updates per step, 10
#: demonstration searches first).
SHIPPED_COMMAND = (
    "tendtree train --seed 1 --episodes 200 --radius-d-mm 7 --offset-mm 2 5.5 --randomise "
    "--force-limit-n 12"
)


def default_policy_file() -> Traversable:
    """The shipped policy checkpoint (a package resource)."""
    return resources.files("tendtree.skills.rrrl") / "data" / DEFAULT_POLICY_NAME


def load_default_policy(*, expected_action_set: str | ActionSet | None = None) -> Policy:
    """Load and validate the shipped policy (see :meth:`Policy.from_file`)."""
    with resources.as_file(default_policy_file()) as path:
        return Policy.from_file(path, expected_action_set=expected_action_set)
