"""Installation and cell checks behind ``tendtree doctor``: each check measures, then compares.

Every check is a function ``check_<name>(cfg) -> CheckResult`` that builds what it needs from the
cell configuration, measures one property and compares it with a documented limit. The checks:

========================  ===============================================================  ======
name                      what is measured                                                 limit
========================  ===============================================================  ======
``scene``                 MuJoCo warnings after compiling the cell and stepping 1 s         0
``rendering``             offscreen frame of the wrist camera: time per frame [ms], pixel   250 ms,
                          standard deviation (a blank frame has none) [grey levels]         > 5
``marker``                ArUco corners in rendered wrist images from 4 views: max and      see
                          mean error against the projected true corners [px]               below
``kinematics``            pinocchio vs MuJoCo over 100 seeded random configurations: TCP    1e-8
                          position [m], rotation [rad], Jacobian entries                    each
``ft_rest``               wrist force over 1 s at rest after zeroing: max |mean| and max    1 N,
                          std over the three axes [N]                                      see below
``force_mode``            10 N force-mode push seating the part on the bore floor           ±1 N,
                          (``scenarios.press``): wrist Fz mean and std, holder force mean   0.5 N
                          [N] over the last 0.5 s; MuJoCo warnings during it                0
``suction``               part held by the cup through a 0.3 m move in 0.5 s and back:      1 mm
                          drift of the part in the cup [mm], seal kept, MuJoCo warnings
``sim_speed``             real-time factor of ``SimRobot.sync`` holding still, no camera    5
========================  ===============================================================  ======

Limits: the marker corner error limit is 0.5 px at 640×480 and ``0.5·640/width`` px below that
width (1.0 px at 320×240), above the sub-pixel figures reported for these renderings (0.5 px,
0.9 px). The at-rest standard deviation limit is ``0.5·ft.noise_n + 0.02`` N: the 9.37 Hz filter
leaves about a quarter of the white noise. The rest mean is bounded by 1 N, well inside a UR5e's
rated force precision (3.5 N). The speed floor of 5× real time is what makes training and
benches usable; the project's goal is 20× (``benchmarks/sim_speed.py`` measures it in detail).

JSON summary (``tendtree doctor --json F``)::

    {
      "passed": bool,                      # every check passed
      "cell": {...},                       # the cell configuration (CellConfig.to_dict())
      "checks": {
        "<name>": {
          "passed": bool,
          "measured": str,                 # the human-readable figure printed
          "limit": str,                    # the human-readable limit printed
          "seconds": float,                # wall time of the check [s]
          "error": str | null,             # exception message when the check could not run
          "figures": {<key>: number}       # the measurements, keys below
        }, ...
      }
    }

Figure keys per check (units in the key's suffix or below):

- ``scene``: ``warnings`` (count), ``compile_s`` [s], ``nbody``, ``ngeom``.
- ``rendering``: ``ms_per_frame`` [ms], ``pixel_std`` [grey levels], ``width``, ``height`` [px].
- ``marker``: ``max_px``, ``mean_px`` [px], ``views``, ``detected`` (counts), ``limit_px`` [px],
  ``side_px`` [px] (mean apparent side of the black square).
- ``kinematics``: ``samples``, ``fk_pos_max_m`` [m], ``fk_rot_max_rad`` [rad], ``jac_max``
  ([m/rad] and [1] entries).
- ``ft_rest``: ``mean_n`` and ``std_n`` [N] (3,), ``max_abs_mean_n``, ``max_std_n`` [N],
  ``torque_std_nm`` [N·m] (3,).
- ``force_mode``: ``wrist_fz_mean``, ``wrist_fz_std``, ``holder_mean``, ``holder_max`` [N],
  ``penetration_max`` [m], ``seated_depth`` [m], ``warnings`` (count).
- ``suction``: ``drift_mm`` [mm], ``sealed`` (0/1), ``warnings`` (count).
- ``sim_speed``: ``rtf`` (simulated seconds per wall-clock second), ``periods_per_s``.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from tendtree.sim.cell import SimCell
from tendtree.sim.config import CellConfig
from tendtree.sim.scenarios import carry_above_holder, grasp_part, press
from tendtree.sim.scene import build
from tendtree.sim.sim_robot import SimRobot
from tendtree.skills import ur5e
from tendtree.skills.kinematics import Kinematics
from tendtree.skills.markers import detect_marker, marker_object_points, project_points
from tendtree.skills.scripted import hold, move_tcp_linear
from tendtree.skills.transforms import exp6, inv_T, log6, make_T

#: Number of random configurations compared by the kinematics check.
KIN_SAMPLES = 100
#: Largest FK / Jacobian disagreement accepted between pinocchio and MuJoCo.
KIN_TOL = 1e-8
#: Slowest acceptable offscreen frame [ms].
RENDER_MS_MAX = 250.0
#: Marker corner error limit at 640 px image width [px] (scaled by 640/width below it).
MARKER_PX_AT_640 = 0.5
#: Force-mode push and its tolerances [N].
PUSH_N = 10.0
PUSH_MEAN_TOL_N = 1.0
PUSH_STD_MAX_N = 0.5
#: Largest drift of the part in the cup during the fast move [mm].
DRIFT_MM_MAX = 1.0
#: Largest force mean at rest after zeroing [N].
REST_MEAN_MAX_N = 1.0
#: Slowest acceptable simulation without camera [× real time].
RTF_MIN = 5.0


@dataclass(frozen=True)
class CheckResult:
    """The outcome of one check.

    Attributes:
        name: the check's name (as printed and as the JSON key).
        passed: whether the measurement is within the limit.
        measured: the measurement, human-readable with units.
        limit: the limit, human-readable with units.
        figures: the raw measurements (keys documented in the module docstring).
        seconds: wall-clock time the check took [s].
        error: the exception message when the check could not run (then ``passed`` is False).
    """

    name: str
    passed: bool
    measured: str
    limit: str
    figures: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0
    error: str | None = None

    def line(self) -> str:
        """One line: name, measured value, limit, PASS/FAIL."""
        verdict = "PASS" if self.passed else "FAIL"
        return f"{self.name:<11} {self.measured:<66} {self.limit:<26} {verdict}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "passed": self.passed,
            "measured": self.measured,
            "limit": self.limit,
            "seconds": self.seconds,
            "error": self.error,
            "figures": self.figures,
        }


def warning_count(data: mujoco.MjData) -> int:
    """Total number of MuJoCo warnings raised so far on ``data`` (all warning kinds)."""
    return int(sum(int(data.warning[i].number) for i in range(len(data.warning))))


def _robot(cfg: CellConfig) -> SimRobot:
    return SimRobot(SimCell(cfg))


# --- the checks -------------------------------------------------------------------------------
def check_scene(cfg: CellConfig) -> CheckResult:
    """Compile the cell and step it 1 s with the robot holding still; count MuJoCo warnings."""
    t0 = time.perf_counter()
    model, _ = build(cfg)
    compile_s = time.perf_counter() - t0
    cell = SimCell(cfg)
    for _ in range(int(round(1.0 / cell.dt))):
        cell.step()
    n = warning_count(cell.data)
    return CheckResult(
        "scene",
        n == 0,
        f"{n} MuJoCo warnings (compiled in {compile_s * 1e3:.0f} ms, {model.ngeom} geoms)",
        "0 warnings",
        {
            "warnings": n,
            "compile_s": compile_s,
            "nbody": int(model.nbody),
            "ngeom": int(model.ngeom),
        },
    )


def check_rendering(cfg: CellConfig, frames: int = 10) -> CheckResult:
    """Render the wrist camera offscreen ``frames`` times; time per frame after the first."""
    cell = SimCell(cfg)
    w, h = cfg.camera.width, cfg.camera.height
    with mujoco.Renderer(cell.model, h, w) as renderer:
        renderer.update_scene(cell.data, camera="wrist_cam")
        img = renderer.render()  # the first frame pays for context and texture upload
        t0 = time.perf_counter()
        for _ in range(frames):
            renderer.update_scene(cell.data, camera="wrist_cam")
            img = renderer.render()
        ms = (time.perf_counter() - t0) / frames * 1e3
    std = float(np.std(img))
    ok = img.shape == (h, w, 3) and std > 5.0 and ms < RENDER_MS_MAX
    return CheckResult(
        "rendering",
        ok,
        f"{w}x{h} frame in {ms:.1f} ms, pixel std {std:.1f}",
        f"< {RENDER_MS_MAX:.0f} ms, std > 5",
        {"ms_per_frame": ms, "pixel_std": std, "width": w, "height": h},
    )


def marker_corners_base(cell: SimCell) -> np.ndarray:
    """True corners (4, 3) of the marker's black square in the base frame, OpenCV's order.

    The ``marker`` geom is a thin plate centred on the part's top face, its x and y axes along
    the marker's right and top edges; the black square (side ``part.marker_mm``) is centred on
    it, the printed face at the plate's top (+z half-thickness).
    """
    m, d = cell.model, cell.data
    g = m.geom("marker").id
    base_T_geom = make_T(d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g])
    pts = marker_object_points(cell.cfg.part.marker_mm / 1e3)
    pts[:, 2] = m.geom_size[g][2]
    return (base_T_geom @ np.c_[pts, np.ones(4)].T).T[:, :3]


def true_marker_pixels(robot: SimRobot) -> np.ndarray:
    """Projection (4, 2) [px] of the true marker corners into the wrist camera, now."""
    base_T_cam = robot.tcp_pose() @ robot.tcp_T_cam()  # OpenCV camera frame
    cam_pts = (inv_T(base_T_cam) @ np.c_[marker_corners_base(robot.cell), np.ones(4)].T).T[:, :3]
    return project_points(robot.camera_intrinsics().K, cam_pts)


#: Views of the marker for the marker check: (dx, dy, lift) [m] of the TCP from the grasp pose
#: (tool frame) and a rotation vector [rad] applied in the tool frame.
MARKER_VIEWS: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.0, 0.0, 0.06), (0.0, 0.0, 0.0)),
    ((0.01, -0.008, 0.05), (0.0, 0.0, 0.5)),
    ((-0.012, 0.006, 0.07), (0.12, 0.0, -0.3)),
    ((0.006, 0.01, 0.055), (0.0, -0.1, 1.2)),
)


def view_pose(
    cell: SimCell, offset: tuple[float, float, float], rotvec: tuple[float, float, float]
) -> np.ndarray:
    """base_T_tcp looking down at the part: the grasp pose lifted by ``offset[2]`` [m], moved
    by ``offset[:2]`` [m] and turned by ``rotvec`` [rad] (tool frame)."""
    G = cell.grasp_pose_true()
    return G @ make_T(p=[offset[0], offset[1], -offset[2]]) @ exp6(np.r_[0.0, 0.0, 0.0, rotvec])


def check_marker(cfg: CellConfig) -> CheckResult:
    """Detect the part's marker in wrist images rendered from :data:`MARKER_VIEWS`."""
    robot = _robot(cfg)
    errs: list[float] = []
    sides: list[float] = []
    detected = 0
    try:
        for offset, rotvec in MARKER_VIEWS:
            move_tcp_linear(robot, view_pose(robot.cell, offset, rotvec), 0.4, settle=0.1)
            det = detect_marker(robot.camera_image(), cfg.part.marker_id)
            if det is None:
                continue
            detected += 1
            e = np.linalg.norm(det.corners - true_marker_pixels(robot), axis=1)
            errs.extend(e.tolist())
            sides.append(det.side_px)
    finally:
        robot.close()
    limit = MARKER_PX_AT_640 * max(1.0, 640.0 / cfg.camera.width)
    n = len(MARKER_VIEWS)
    max_px = float(np.max(errs)) if errs else float("nan")
    mean_px = float(np.mean(errs)) if errs else float("nan")
    ok = detected == n and max_px <= limit
    return CheckResult(
        "marker",
        ok,
        f"found {detected}/{n}, corner error max {max_px:.2f} px, mean "
        f"{mean_px:.2f} px ({np.mean(sides) if sides else 0:.0f} px marker)",
        f"{n}/{n}, max <= {limit:.2f} px",
        {
            "max_px": max_px,
            "mean_px": mean_px,
            "views": n,
            "detected": detected,
            "limit_px": limit,
            "side_px": float(np.mean(sides)) if sides else float("nan"),
        },
    )


def check_kinematics(cfg: CellConfig, samples: int = KIN_SAMPLES, seed: int = 0) -> CheckResult:
    """Pinocchio FK (TCP pose) and Jacobian against MuJoCo's over seeded random configurations."""
    model, geom = build(cfg)
    m = model
    d = mujoco.MjData(m)
    kin = Kinematics(geom.flange_T_tcp, geom.tool_capsules, geom.obstacles)
    qadr = [m.jnt_qposadr[m.joint(n).id] for n in ur5e.JOINT_NAMES]
    dadr = [m.jnt_dofadr[m.joint(n).id] for n in ur5e.JOINT_NAMES]
    s_tcp = m.site("tcp").id
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    rng = np.random.default_rng(seed)
    pos_err = rot_err = jac_err = 0.0
    for q in rng.uniform(-np.pi, np.pi, size=(samples, 6)):
        d.qpos[qadr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, jp, jr, s_tcp)
        T = kin.fk(q)
        T_mj = make_T(d.site_xmat[s_tcp].reshape(3, 3), d.site_xpos[s_tcp])
        pos_err = max(pos_err, float(np.linalg.norm(T[:3, 3] - T_mj[:3, 3])))
        rot_err = max(rot_err, float(np.linalg.norm(log6(inv_T(T_mj) @ T)[3:])))
        J = kin.jacobian(q)  # (6, 6) [v; w], base frame
        J_mj = np.vstack([jp[:, dadr], jr[:, dadr]])
        jac_err = max(jac_err, float(np.max(np.abs(J - J_mj))))
    ok = max(pos_err, rot_err, jac_err) <= KIN_TOL
    return CheckResult(
        "kinematics",
        ok,
        f"{samples} configs: FK {pos_err:.1e} m, {rot_err:.1e} rad, Jacobian {jac_err:.1e}",
        f"<= {KIN_TOL:.0e} each",
        {
            "samples": samples,
            "fk_pos_max_m": pos_err,
            "fk_rot_max_rad": rot_err,
            "jac_max": jac_err,
        },
    )


def check_ft_rest(cfg: CellConfig, seconds: float = 1.0) -> CheckResult:
    """Zero the wrist F/T at rest in free air, then record the filtered force for ``seconds``."""
    robot = _robot(cfg)
    hold(robot, 0.3)  # let the start transient of the servo and the filter die out
    robot.zero_ft()
    W = []
    for _ in range(int(round(seconds / robot.period))):
        robot.sync()
        W.append(robot.wrench())
    W_arr = np.array(W)  # (n, 6)
    mean, std = W_arr[:, :3].mean(axis=0), W_arr[:, :3].std(axis=0)
    max_mean, max_std = float(np.max(np.abs(mean))), float(np.max(std))
    std_limit = 0.5 * cfg.ft.noise_n + 0.02
    ok = max_mean <= REST_MEAN_MAX_N and max_std <= std_limit
    return CheckResult(
        "ft_rest",
        ok,
        f"force mean {_vec(mean)} N, std {_vec(std)} N",
        f"|mean| <= {REST_MEAN_MAX_N:.1f}, std <= {std_limit:.2f}",
        {
            "mean_n": mean.tolist(),
            "std_n": std.tolist(),
            "max_abs_mean_n": max_mean,
            "max_std_n": max_std,
            "torque_std_nm": W_arr[:, 3:].std(axis=0).tolist(),
        },
    )


def check_force_mode(cfg: CellConfig, seconds: float = 3.0) -> CheckResult:
    """Grasp the part, bring it over the bore and push it in with 10 N of force mode; the part
    ends on the bore floor, where the wrist and the holder must both read the push."""
    robot = _robot(cfg)
    part_T_tcp = grasp_part(robot)
    carry_above_holder(robot, part_T_tcp)
    stats = press(robot, PUSH_N, seconds)
    n_warn = warning_count(robot.cell.data)
    depth = robot.cell.seated_depth()
    ok = (
        abs(stats["wrist_fz_mean"] - PUSH_N) <= PUSH_MEAN_TOL_N
        and stats["wrist_fz_std"] <= PUSH_STD_MAX_N
        and abs(stats["holder_mean"] - PUSH_N) <= PUSH_MEAN_TOL_N
        and n_warn == 0
    )
    return CheckResult(
        "force_mode",
        ok,
        f"wrist Fz {stats['wrist_fz_mean']:.2f} ± {stats['wrist_fz_std']:.2f} N, "
        f"holder {stats['holder_mean']:.2f} N, seated {depth * 1e3:.1f} mm",
        f"{PUSH_N:.0f} ± {PUSH_MEAN_TOL_N:.0f} N, std <= {PUSH_STD_MAX_N} N",
        {**stats, "seated_depth": depth, "warnings": n_warn},
    )


def check_suction(cfg: CellConfig) -> CheckResult:
    """Grasp the part, move 0.3 m sideways and 5 cm up in 0.5 s (≈ 0.9 m/s peak) and back; the
    part must not move in the cup."""
    robot = _robot(cfg)
    part_T_tcp = grasp_part(robot)
    T = robot.tcp_pose()
    goal = T.copy()
    goal[:3, 3] += [0.0, 0.3, 0.05]
    move_tcp_linear(robot, goal, 0.5)
    move_tcp_linear(robot, T, 0.5)
    drift = inv_T(robot.cell.part_pose()) @ robot.tcp_pose() @ inv_T(part_T_tcp)
    drift_mm = float(np.linalg.norm(drift[:3, 3]) * 1e3)
    sealed = robot.suction_sealed()
    n_warn = warning_count(robot.cell.data)
    ok = sealed and drift_mm <= DRIFT_MM_MAX and n_warn == 0
    return CheckResult(
        "suction",
        ok,
        f"drift {drift_mm:.3f} mm, {'sealed' if sealed else 'SEAL LOST'}",
        f"<= {DRIFT_MM_MAX:.1f} mm, sealed",
        {"drift_mm": drift_mm, "sealed": int(sealed), "warnings": n_warn},
    )


def check_sim_speed(cfg: CellConfig, seconds: float = 1.0) -> CheckResult:
    """Real-time factor of ``SimRobot.sync`` with the robot holding still, no camera."""
    robot = _robot(cfg)
    n = int(round(seconds / robot.period))
    for _ in range(20):
        robot.sync()
    t0 = time.perf_counter()
    for _ in range(n):
        robot.sync()
    wall = time.perf_counter() - t0
    rtf = n * robot.period / wall
    return CheckResult(
        "sim_speed",
        rtf >= RTF_MIN,
        f"{rtf:.1f}x real time ({n / wall:.0f} periods/s, no camera)",
        f">= {RTF_MIN:.0f}x (goal 20x)",
        {"rtf": rtf, "periods_per_s": n / wall},
    )


#: All checks in the order they run and print.
CHECKS: dict[str, Callable[[CellConfig], CheckResult]] = {
    "scene": check_scene,
    "rendering": check_rendering,
    "marker": check_marker,
    "kinematics": check_kinematics,
    "ft_rest": check_ft_rest,
    "force_mode": check_force_mode,
    "suction": check_suction,
    "sim_speed": check_sim_speed,
}


def run_check(name: str, cfg: CellConfig) -> CheckResult:
    """Run one check; an exception becomes a failed result carrying its message."""
    t0 = time.perf_counter()
    try:
        res = CHECKS[name](cfg)
    except Exception as e:  # a check that cannot run is a failed check, not a crash
        last = traceback.extract_tb(e.__traceback__)[-1]
        msg = f"{type(e).__name__}: {e} ({last.filename.rsplit('/', 1)[-1]}:{last.lineno})"
        return CheckResult(
            name, False, "could not run: " + msg, "-", {}, time.perf_counter() - t0, msg
        )
    return CheckResult(
        res.name, res.passed, res.measured, res.limit, res.figures, time.perf_counter() - t0, None
    )


def run_checks(
    cfg: CellConfig,
    names: list[str] | None = None,
    on_result: Callable[[CheckResult], None] | None = None,
) -> list[CheckResult]:
    """Run the named checks (all of :data:`CHECKS` when None) in order.

    Args:
        cfg: the cell to check.
        names: subset of :data:`CHECKS` keys.
        on_result: called with each result as soon as it is known (for printing).

    Returns:
        The results, in order.
    """
    out = []
    for name in names or list(CHECKS):
        res = run_check(name, cfg)
        if on_result is not None:
            on_result(res)
        out.append(res)
    return out


def summary(cfg: CellConfig, results: list[CheckResult]) -> dict[str, Any]:
    """The JSON summary documented in the module docstring."""
    return {
        "passed": all(r.passed for r in results),
        "cell": cfg.to_dict(),
        "checks": {r.name: r.to_dict() for r in results},
    }


def _vec(v: np.ndarray) -> str:
    return "[" + " ".join(f"{x:+.2f}" for x in v) + "]"
