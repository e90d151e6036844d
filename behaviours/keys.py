"""Blackboard key names, in one place. Leaves register them relative to the episode namespace.

Values are plain numpy arrays (4x4 poses in SI units), dataclasses from ``tendtree.skills`` or
strings; the frames are in the names.
"""

# --- teaching ---------------------------------------------------------------------------------
BASE_T_DGP = "base_T_dgp"  # desired grasp pose (4, 4)
BASE_T_DVSP = "base_T_dvsp"  # desired visual-servoing pose (4, 4)
RF1 = "rf1"  # ReferencePhoto at DVSP
RF2 = "rf2"  # ReferencePhoto at the end of the demonstration
CAM_T_OBJ = "cam_T_obj"  # relative pose of eq. (2) (4, 4)
BASE_T_DFP = "base_T_dfp"  # desired final pose of eq. (3) (4, 4)
TRAJECTORY = "trajectory"  # skills.taught_skill.Trajectory recorded during following
IBVS_ERROR_PX = "ibvs_error_px"  # latest RMS feature error [px]
TAUGHT_SKILL = "taught_skill"  # skills.taught_skill.TaughtSkill
SKILL_DIR = "skill_dir"  # where the taught skill was saved

# --- tending ----------------------------------------------------------------------------------
PRE_INSERT = "base_T_pre_insert"  # pose above the DFP where insertion starts (4, 4)
INSERTION = "insertion"  # dict: result of the insertion leaf (success, depth_m, time_s, ...)
STEP_LOG = "step_log"  # list of per-decision records of learned leaves (state, action, alpha, ...)
REPLAY = "replay"  # dict: replay statistics (duration_s, demo_duration_s, ratio, end_error_m, ...)
PART_GRASP = "base_T_part_grasp"  # TCP pose that grasps the part where it was left (4, 4)
EXTRACTION = "extraction"  # dict: result of the extraction leaf (success, rise_m, max_wrench_n...)
PLACE_TARGET = "base_T_place"  # TCP pose (as the part is held) with the part set down (4, 4)
PLACEMENT = "placement"  # dict: result of the place leaf (success, lateral_error_m, ...)

# --- learning by exploration on the robot ----------------------------------------------------
BASE_T_SEATED = "base_T_seated"  # TCP pose measured with the part seated in the bore (4, 4)
TRAINING_DFP = "base_T_training_dfp"  # the DFP one training search believes: seated + offset
TRAINING = "training"  # dict: the last training episode (success, k, return, offset_m, ...)

# --- any tree ---------------------------------------------------------------------------------
FAILURE_REASON = "failure_reason"  # "<leaf>: <why>" of the first failure
GUARD_TRIPPED = "guard_tripped"  # reason a guard pre-empted its child, or ""
IBVS_HISTORY = "ibvs_history"  # list of (t [s], rms error [px]) per camera frame
IBVS_EVENTS = "ibvs_events"  # list of (t [s], message): what the follower told the person
