"""``tendtree doctor``: passes on the default cell with the expected figures; fails loudly."""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from tendtree.cli.main import main
from tendtree.experiments import doctor
from tendtree.sim.config import CellConfig


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """One full doctor run on the default cell: (exit code, stdout, JSON summary). The speed
    check's threshold is a property of the host, not of the code: it is lowered to 0 here, and
    its own logic is tested below with an unreachable threshold."""
    out = tmp_path_factory.mktemp("doctor") / "doctor.json"
    buf = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(buf):
        mp.setattr(doctor, "RTF_MIN", 0.0)
        rc = main(["doctor", "--json", str(out)])
    return rc, buf.getvalue(), json.loads(out.read_text())


def test_doctor_passes_on_the_default_cell(default_run):
    rc, text, summary = default_run
    assert rc == 0, text
    lines = text.strip().splitlines()
    assert lines[-1].startswith("doctor: all 8 checks passed")
    rows = lines[1:-1]
    assert [r.split()[0] for r in rows] == list(doctor.CHECKS)
    assert all(r.rstrip().endswith("PASS") for r in rows)
    assert summary["passed"] is True
    assert set(summary["checks"]) == set(doctor.CHECKS)
    for res in summary["checks"].values():
        assert set(res) == {"passed", "measured", "limit", "seconds", "error", "figures"}
        assert res["passed"] is True and res["error"] is None


def test_doctor_figures_on_the_default_cell(default_run):
    c = default_run[2]["checks"]
    f = {name: res["figures"] for name, res in c.items()}
    assert f["scene"]["warnings"] == 0
    assert f["rendering"]["width"] == 640 and f["rendering"]["pixel_std"] > 5.0
    assert f["marker"]["detected"] == f["marker"]["views"] == len(doctor.MARKER_VIEWS)
    assert 0.0 < f["marker"]["mean_px"] <= f["marker"]["max_px"] <= 0.5
    assert f["marker"]["side_px"] > 24.0
    assert f["kinematics"]["samples"] == doctor.KIN_SAMPLES
    assert f["kinematics"]["fk_pos_max_m"] < 1e-10 and f["kinematics"]["jac_max"] < 1e-10
    assert f["ft_rest"]["max_abs_mean_n"] < 0.5 and 0.0 < f["ft_rest"]["max_std_n"] < 0.17
    assert f["force_mode"]["wrist_fz_mean"] == pytest.approx(10.0, abs=0.5)
    assert f["force_mode"]["holder_mean"] == pytest.approx(10.0, abs=1.0)
    assert f["force_mode"]["seated_depth"] == pytest.approx(0.020, abs=3e-4)
    assert f["suction"]["sealed"] == 1 and f["suction"]["drift_mm"] < 0.1
    assert f["sim_speed"]["rtf"] > 0.0 and f["sim_speed"]["periods_per_s"] > 0.0
    assert default_run[2]["cell"]["hole"]["clearance_mm"] == 0.5


def test_doctor_fails_with_a_non_zero_exit(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(doctor, "DRIFT_MM_MAX", 0.0)  # no drift at all is asked for
    out = tmp_path / "d.json"
    assert main(["doctor", "--only", "suction", "kinematics", "--json", str(out)]) == 1
    text = capsys.readouterr().out
    assert "doctor: 1 of 2 checks FAILED (suction)" in text
    row = next(r for r in text.splitlines() if r.startswith("suction"))
    assert row.rstrip().endswith("FAIL") and "<= 0.0 mm" in row
    summary = json.loads(out.read_text())
    assert summary["passed"] is False
    assert summary["checks"]["suction"]["passed"] is False
    assert summary["checks"]["kinematics"]["passed"] is True


def test_a_check_that_cannot_run_fails(monkeypatch, capsys):
    def broken(cfg):
        raise RuntimeError("no EGL display")

    monkeypatch.setitem(doctor.CHECKS, "rendering", broken)
    assert main(["doctor", "--only", "rendering"]) == 1
    row = next(r for r in capsys.readouterr().out.splitlines() if r.startswith("rendering"))
    assert "could not run: RuntimeError: no EGL display" in row and row.rstrip().endswith("FAIL")


def test_doctor_reads_the_cell_file(tmp_path, capsys):
    from tendtree.sim.config import CameraConfig, CellConfig

    p = tmp_path / "cell.toml"
    p.write_text(CellConfig(camera=CameraConfig(width=320, height=240)).to_toml())
    out = tmp_path / "d.json"
    assert main(["doctor", "--cell", str(p), "--only", "rendering", "--json", str(out)]) == 0
    fig = json.loads(out.read_text())["checks"]["rendering"]["figures"]
    assert (fig["width"], fig["height"]) == (320, 240)
    assert "320x240 frame" in capsys.readouterr().out


def test_the_speed_check_fails_below_its_threshold(monkeypatch):
    monkeypatch.setattr(doctor, "RTF_MIN", 1e9)  # no host runs the cell this fast
    res = doctor.CHECKS["sim_speed"](CellConfig())
    assert res.passed is False
    assert res.figures["rtf"] > 0.0 and "x real time" in res.measured
