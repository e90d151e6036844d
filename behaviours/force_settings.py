"""The force-mode settings a leaf sends with every ``ForceModeCommand``, declared once.

A leaf's config derives from :class:`ForceModeSettings` (its TOML keys stay flat:
``[extract] damping = 0.025``) and passes them on: UR's script defaults for damping and gain
scaling differ from the values these leaves were tuned with, so they are always set explicitly;
a held rotation deviating beyond ``rotation_limit_rad`` is a protective stop.
"""

from __future__ import annotations

from dataclasses import dataclass

from tendtree.skills.config_io import Config, field


@dataclass(frozen=True)
class ForceModeSettings(Config):
    """Damping, gain scaling and the rotation limit of a leaf's force mode."""

    rotation_limit_rad: float = field(
        0.1, "allowed deviation of the held rotations [rad]", unit="rad", positive=True
    )
    damping: float = field(0.025, "force-mode damping in [0, 1]", bounds=(0.0, 1.0))
    gain_scaling: float = field(0.5, "force-mode gain scaling in [0, 2]", bounds=(0.0, 2.0))
