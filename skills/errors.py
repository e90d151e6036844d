"""One root exception for tendtree; every error a user can cause derives from it."""

from __future__ import annotations


class TendtreeError(Exception):
    """Root of all tendtree errors."""


class ConfigError(TendtreeError, ValueError):
    """A configuration value is missing, unknown or out of range. The message names the key.

    Attributes:
        key: the key the message names ("" when it names none).
        problem: the message without the key (how the value breaks its rule).
        field: the field of the config that raised it (:meth:`tendtree.skills.config_io.Config
            .error`), for a reader of a file to name the file's key instead.
    """

    def __init__(self, message: str, *, key: str = "", problem: str = "") -> None:
        super().__init__(message)
        self.key = key
        self.problem = problem
        self.field = ""


class ArtefactError(TendtreeError):
    """A taught-skill artefact or checkpoint is malformed, incomplete or of another version."""


class CheckpointError(ArtefactError, ConfigError):
    """A policy checkpoint does not fit the search it is asked to drive (state layout, action
    set, normaliser, amplitude, D or k_max differ from the configuration's)."""


class RobotFaultError(TendtreeError):
    """The robot reported a fault (protective stop, emergency stop, lost connection)."""


class KinematicsError(TendtreeError):
    """Inverse kinematics did not converge or a configuration violates its limits."""


class SensorError(TendtreeError):
    """A sensor returned unusable data (NaN wrench, empty image, lost features)."""


class ForceLimitError(TendtreeError, ValueError):
    """A force-mode command exceeds the configured force, torque or speed limit."""
