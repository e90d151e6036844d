"""A simulated UR controller on loopback that the unmodified ur_rtde client drives.

RTDE (30004), dashboard (29999) and script port (30003) servers, a 500 Hz loop that runs
ur_rtde's control-script handshake on the MuJoCo cell, and the eye-in-hand camera as an MJPEG
stream. Run it with ``python -m tendtree.sim.ursim`` (own process: ur_rtde's constructors hold
the GIL).
"""
