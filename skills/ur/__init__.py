"""Universal Robots UR5e backend over ur_rtde: configuration, the Robot implementation, calibration."""
