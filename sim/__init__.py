"""The simulated UR5e tending cell (MuJoCo) and SimRobot, its Robot implementation."""
