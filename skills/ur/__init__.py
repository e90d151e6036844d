"""UR5e backend over ur_rtde: configuration, the Robot implementation, camera calibration."""
