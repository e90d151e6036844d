"""The teaching and tending trees end to end through the real ur_rtde client, the simulated
controller's real-time MuJoCo cell, the MJPEG camera and the dashboard operator.

Default: a protective stop injected mid-insertion, and a spiral search for a holder 2 mm off (the
skill is taught with SimRobot, which is fast; each tending episode runs through ur_rtde, about
20 s of wall time). Slow: teaching through
ur_rtde (its DFP error next to SimRobot's) and tending with spiral search and RRRL.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from tendtree.experiments.teach_sim import teach_in_sim
from tendtree.experiments.ur_e2e import FaultInjection, teach_via_ursim, tend_via_ursim
from tendtree.sim.config import BaseErrorConfig, CameraConfig, CellConfig
from tendtree.sim.ursim.process import UrsimProcess
from tendtree.sim.ursim.remote_operator import DashboardClient, RemoteOperator
from tendtree.skills import operator as op
from tendtree.skills.errors import RobotFaultError

pytest.importorskip("rtde_control")


def _cell() -> CellConfig:
    return CellConfig(camera=CameraConfig(width=320, height=240))


@pytest.fixture(scope="module")
def sim_taught():
    """The default cell's skill taught with SimRobot (the reference for both backends)."""
    res = teach_in_sim(_cell(), namespace="/teach_ref")
    assert res.success, res.run.reason
    return res


def _threads() -> set[str]:
    return {t.name for t in threading.enumerate()}


def test_remote_operator_drives_the_controllers_demonstrator(tmp_path) -> None:
    """The operator protocol over the dashboard: grasp pose, demonstration, release."""
    path = tmp_path / "cell.toml"
    path.write_text(_cell().to_toml())
    with UrsimProcess(["--cell", str(path), "--camera-port", "0"]) as sim:
        dash = DashboardClient("127.0.0.1", sim.info["dashboard_port"]).connect()
        clock = [0.0]
        oper = RemoteOperator(dash, clock=lambda: clock[0], poll_interval_s=0.05)
        try:
            assert oper.grasp_pose() is None
            oper.request(op.DEFINE_GRASP)
            T = oper.grasp_pose()
            assert T is not None and T.shape == (4, 4)
            assert T[2, 2] < -0.999  # tool z into the part's top face
            assert oper.done(op.DEFINE_GRASP)
            oper.request(op.DEMONSTRATE)
            n0 = oper.round_trips
            for _ in range(10):  # ten polls within one poll interval: one request at most
                oper.done(op.DEMONSTRATE)
            assert oper.round_trips - n0 <= 1
            clock[0] = 1.0
            assert not oper.done(op.DEMONSTRATE)  # the hand is carrying the part
            time.sleep(0.5)
            moved = dash.request("sim truth")
            assert '"demonstrating": true' in moved
            oper.request(op.RELEASE)
            assert oper.done(op.RELEASE) and '"demonstrating": false' in dash.request("sim truth")
            assert oper.max_round_trip_s < 0.1
        finally:
            oper.close()


def test_protective_stop_mid_insertion_fails_the_tree_fast(sim_taught) -> None:
    before = _threads()
    trial = tend_via_ursim(
        sim_taught.skill,
        _cell(),
        "spiral",
        fault=FaultInjection("sim protective_stop collision", 0.3),
    )
    print(
        f"protective stop: detected after {trial.fault_detected_after_s * 1e3:.0f} ms, tree "
        f"failed after {trial.tree_failed_after_s * 1e3:.0f} ms robot time "
        f"({trial.fault_wall_after_s * 1e3:.0f} ms wall)"
    )
    assert not trial.tree_success and not trial.success
    assert "Insert with spiral search" in trial.reason and "protective stop" in trial.reason
    assert not math.isnan(trial.tree_failed_after_s)
    assert trial.tree_failed_after_s <= 0.1 and trial.fault_wall_after_s < 0.5
    assert trial.safety_mode == "PROTECTIVE_STOP"
    assert trial.stopped_joint_speed < 0.05  # [rad/s] the arm is at rest
    time.sleep(0.1)
    assert _threads() <= before, f"threads left behind: {_threads() - before}"


@pytest.mark.slow
def test_teaching_through_ur_rtde_matches_sim_robot(sim_taught, tmp_path) -> None:
    res = teach_via_ursim(_cell(), out_dir=tmp_path / "skill")
    m, ref = res.metrics, sim_taught.metrics
    print(
        {
            k: m.get(k)
            for k in (
                "dfp_error_mm",
                "dfp_error_deg",
                "teach_time_s",
                "cell_time_s",
                "wall_time_s",
                "client_overruns",
                "controller_overruns",
                "ibvs_p95_error_px",
                "ibvs_max_error_px",
                "max_wrist_reading_n",
                "max_robot_contact_force_n",
            )
        }
    )
    assert res.success, res.run.reason
    assert m["dfp_error_mm"] <= 1.0 and m["dfp_error_deg"] <= 0.5
    assert abs(m["dfp_error_mm"] - ref["dfp_error_mm"]) <= 1.0
    assert m["max_holder_force_n"] < 1.0  # teaching touches nothing
    assert m["max_robot_contact_force_n"] < 1.0  # (the controller cell's ground truth)
    assert m["wall_time_s"] >= m["cell_time_s"] >= 0.8 * ref["run_time_s"]  # real time
    # tracking as on SimRobot (6.6 px p95 at 0.2 m/s), the camera's latency compensated from
    # the frames' stamps (without: 25-30 px p95, up to 117 px)
    assert m["ibvs_p95_error_px"] < 15.0


def test_spiral_search_through_ur_rtde_finds_an_offset_bore(sim_taught) -> None:
    """The holder 2 mm from where the robot believes it: the part lands beside the bore, and the
    spiral's lateral set point, streamed with servoJ while force mode presses, must find it (UR
    runs the servo thread beside force mode)."""
    cell = _cell().replace(base_error=BaseErrorConfig(offset_mm=(2.0, 0.0)))
    trial = tend_via_ursim(sim_taught.skill, cell, "spiral")
    print("spiral, 2 mm:", trial.summary())
    assert trial.success, trial.reason
    assert trial.tree_success and trial.released
    assert trial.insert_time_s > 0.5  # it searched: an aligned part drops in within ~0.3 s
    assert trial.max_holder_force_n < 35.0  # the spiral presses with 10 N; the bench's 35 N peak


@pytest.mark.slow
@pytest.mark.parametrize("insertion", ["spiral", "rrrl"])
def test_tending_through_ur_rtde(sim_taught, insertion) -> None:
    trial = tend_via_ursim(sim_taught.skill, _cell(), insertion)
    print(insertion, trial.summary())
    assert trial.success, trial.reason
    assert trial.tree_success and trial.released
    assert trial.max_holder_force_n < 15.0  # the paper's RRRL maximum
    assert trial.wall_time_s >= trial.cell_time_s >= 0.9 * trial.episode_time_s
    assert np.isfinite(trial.insert_time_s)


def test_remote_operator_reports_a_missing_controller() -> None:
    with pytest.raises(RobotFaultError, match="cannot reach the dashboard"):
        DashboardClient("127.0.0.1", 1, timeout_s=0.2).connect()
