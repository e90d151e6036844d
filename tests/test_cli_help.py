"""``tendtree COMMAND --help`` works for every command (their options taken directly, also for
the forwarded ``calibrate`` and ``ursim``), and every command module is registered."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tendtree.cli.main import COMMANDS, main

CLI = Path(__file__).resolve().parent.parent / "cli"
#: Modules of tendtree.cli that are not commands.
HELPERS = {"__init__", "main", "common", "options", "scale"}


def test_every_command_module_is_registered() -> None:
    assert sorted(p.stem for p in CLI.glob("*.py") if p.stem not in HELPERS) == sorted(COMMANDS)


LOG_ACTIONS = ("summary", "plot", "replay")


@pytest.mark.parametrize(
    "argv",
    [[c, "--help"] for c in COMMANDS] + [["log", a, "--help"] for a in LOG_ACTIONS],
    ids=lambda a: " ".join(a[:-1]),
)
def test_help_exits_0_with_the_usage(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: tendtree {' '.join(argv[:-1])}")
    assert "-h, --help" in out


@pytest.mark.parametrize(("command", "option"), [("calibrate", "--config"), ("ursim", "--cell")])
def test_forwarded_commands_list_their_own_options(
    command: str, option: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit):
        main([command, "--help"])
    assert option in capsys.readouterr().out


def test_the_console_script_prints_help() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "tendtree.cli.main", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0
    assert all(c in out.stdout for c in COMMANDS)


def test_ursim_forwards_its_options_to_the_controller(monkeypatch: pytest.MonkeyPatch) -> None:
    import tendtree.sim.ursim.__main__ as controller_main

    seen: list[list[str]] = []
    monkeypatch.setattr(controller_main, "main", lambda argv: seen.append(argv) or 0)
    assert main(["ursim", "--camera-port", "0", "--no-realtime"]) == 0
    assert seen == [["--camera-port", "0", "--no-realtime"]]
