"""UR's numeric codes, in one place for the backend and the simulated controller.

The RTDE enumerations come from UR's RTDE guide (``robot_mode``, ``safety_mode``,
``runtime_state``); the script commands are the ``input_int_register_0`` values of ur_rtde
1.6.5's control script (``RobotCommand::Type`` in its ``rtde.h``).
"""

from __future__ import annotations

import enum


class RobotMode(enum.IntEnum):
    """RTDE ``robot_mode``."""

    NO_CONTROLLER = -1
    DISCONNECTED = 0
    CONFIRM_SAFETY = 1
    BOOTING = 2
    POWER_OFF = 3
    POWER_ON = 4
    IDLE = 5
    BACKDRIVE = 6
    RUNNING = 7
    UPDATING_FIRMWARE = 8


class SafetyMode(enum.IntEnum):
    """RTDE ``safety_mode``; only NORMAL and REDUCED allow motion."""

    NORMAL = 1
    REDUCED = 2
    PROTECTIVE_STOP = 3
    RECOVERY = 4
    SAFEGUARD_STOP = 5
    SYSTEM_EMERGENCY_STOP = 6
    ROBOT_EMERGENCY_STOP = 7
    VIOLATION = 8
    FAULT = 9
    VALIDATE_JOINT_ID = 10
    UNDEFINED_SAFETY_MODE = 11
    AUTOMATIC_MODE_SAFEGUARD_STOP = 12
    SYSTEM_THREE_POSITION_ENABLING_STOP = 13

    @property
    def words(self) -> str:
        """The mode for a person: ``protective stop``, ``robot emergency stop``."""
        return self.name.lower().replace("_", " ")

    @classmethod
    def describe(cls, value: int) -> str:
        """Words for a raw value, also for a value outside the enumeration."""
        try:
            return cls(value).words
        except ValueError:
            return f"unknown safety mode {value}"


class RuntimeState(enum.IntEnum):
    """RTDE ``runtime_state`` (of the program the controller runs)."""

    STOPPING = 0
    STOPPED = 1
    PLAYING = 2
    PAUSING = 3
    PAUSED = 4
    RESUMING = 5


class ScriptCommand(enum.IntEnum):
    """Commands of ur_rtde's control script (``input_int_register_0``)."""

    NO_CMD = 0
    MOVEJ = 1
    MOVEJ_IK = 2
    MOVEL = 3
    MOVEL_FK = 4
    FORCE_MODE = 6
    FORCE_MODE_STOP = 7
    ZERO_FT_SENSOR = 8
    SPEEDJ = 9
    SPEEDL = 10
    SERVOJ = 11
    SERVOC = 12
    SET_STD_DIGITAL_OUT = 13
    SET_TOOL_DIGITAL_OUT = 14
    SPEED_STOP = 15
    SERVO_STOP = 16
    SET_PAYLOAD = 17
    TEACH_MODE = 18
    END_TEACH_MODE = 19
    FORCE_MODE_SET_DAMPING = 20
    FORCE_MODE_SET_GAIN_SCALING = 21
    SET_SPEED_SLIDER = 22
    SET_STD_ANALOG_OUT = 23
    SERVOL = 24
    TOOL_CONTACT = 25
    GET_STEPTIME = 26
    GET_ACTUAL_JOINT_POSITIONS_HISTORY = 27
    GET_TARGET_WAYPOINT = 28
    SET_TCP = 29
    GET_INVERSE_KINEMATICS_ARGS = 30
    PROTECTIVE_STOP = 31
    STOPL = 33
    STOPJ = 34
    SET_WATCHDOG = 35
    IS_POSE_WITHIN_SAFETY_LIMITS = 36
    IS_JOINTS_WITHIN_SAFETY_LIMITS = 37
    GET_JOINT_TORQUES = 38
    POSE_TRANS = 39
    GET_TCP_OFFSET = 40
    JOG_START = 41
    JOG_STOP = 42
    GET_FORWARD_KINEMATICS_DEFAULT = 43
    GET_FORWARD_KINEMATICS_ARGS = 44
    MOVE_PATH = 45
    GET_INVERSE_KINEMATICS_DEFAULT = 46
    IS_STEADY = 47
    SET_CONF_DIGITAL_OUT = 48
    SET_INPUT_INT_REGISTER = 49
    SET_INPUT_DOUBLE_REGISTER = 50
    MOVE_UNTIL_CONTACT = 51
    FREEDRIVE_MODE = 52
    END_FREEDRIVE_MODE = 53
    GET_FREEDRIVE_STATUS = 54
    SET_EXTERNAL_FORCE_TORQUE = 55
    FT_RTDE_INPUT_ENABLE = 56
    ENABLE_EXTERNAL_FT_SENSOR = 57
    GET_ACTUAL_TOOL_FLANGE_POSE = 58
    SET_GRAVITY = 59
    GET_INVERSE_KINEMATICS_HAS_SOLUTION_DEFAULT = 60
    GET_INVERSE_KINEMATICS_HAS_SOLUTION_ARGS = 61
    START_CONTACT_DETECTION = 62
    STOP_CONTACT_DETECTION = 63
    READ_CONTACT_DETECTION = 64
    SET_TARGET_PAYLOAD = 65
    DIRECT_TORQUE = 66
    GET_JACOBIAN = 70
    WATCHDOG = 99
    STOP_SCRIPT = 255


#: Commands the 1.6.5 script runs every cycle without the done handshake (its ``rtde_cmd()``
#: test). 67-69 and 71 are real-time commands of that script that its header does not name.
REALTIME_COMMANDS = frozenset(
    {
        ScriptCommand.SERVOL,
        ScriptCommand.SERVOJ,
        ScriptCommand.SPEEDJ,
        ScriptCommand.SPEEDL,
        ScriptCommand.FORCE_MODE,
        ScriptCommand.TOOL_CONTACT,
        ScriptCommand.GET_STEPTIME,
        ScriptCommand.GET_ACTUAL_JOINT_POSITIONS_HISTORY,
        ScriptCommand.GET_JOINT_TORQUES,
        ScriptCommand.GET_ACTUAL_TOOL_FLANGE_POSE,
        ScriptCommand.DIRECT_TORQUE,
        ScriptCommand.GET_JACOBIAN,
        67,
        68,
        69,
        71,
    }
)
