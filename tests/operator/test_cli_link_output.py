"""`gcs-plan upload` / `download` keep stdout for their own output, whatever the MAVLink library prints."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gcs_planner.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("plan") / "plan.json"
    result = runner.invoke(
        app, ["plan", "paper-single-uav-5-sites", "--sequence", "uav1=1,2,3,4,5", "--executor", "inline", "--out", str(path), "--json"]
    )
    assert result.exit_code == 0, result.output
    return path


def _closed_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])  # nothing listens there once closed


def test_upload_json_stdout_stays_json_when_the_link_is_refused(plan_file: Path) -> None:
    port = _closed_tcp_port()
    result = runner.invoke(app, ["upload", str(plan_file), "--to", f"tcp:127.0.0.1:{port}", "--json", "--timeout", "2"])
    assert result.exit_code == 1, result.output
    assert "cannot open" in result.stderr
    # nothing but the command's own JSON may reach stdout (here: nothing, the link never opened)
    if result.stdout.strip():
        json.loads(result.stdout)


def test_download_to_stdout_carries_no_library_chatter() -> None:
    port = _closed_tcp_port()
    result = runner.invoke(app, ["download", "--from", f"tcp:127.0.0.1:{port}", "--system-id", "1", "--timeout", "2"])
    assert result.exit_code == 1, result.output
    assert result.stdout == ""
    assert "cannot open" in result.stderr


def _silent_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_short_timeout_also_bounds_the_wait_for_a_heartbeat(plan_file: Path) -> None:
    port = _silent_udp_port()
    up = runner.invoke(app, ["upload", str(plan_file), "--to", f"udpout:127.0.0.1:{port}", "--timeout", "1.5"])
    assert up.exit_code == 1, up.output
    assert "no heartbeat from system 1" in up.stderr and "within 1.5 s" in up.stderr
    down = runner.invoke(app, ["download", "--from", f"udpout:127.0.0.1:{port}", "--system-id", "1", "--timeout", "1.5"])
    assert down.exit_code == 1, down.output
    assert "within 1.5 s" in down.stderr


@pytest.mark.parametrize("timeout", ["0", "-1", "nan"])
def test_download_refuses_a_timeout_that_is_not_positive(timeout: str) -> None:
    result = runner.invoke(app, ["download", "--from", "udpout:127.0.0.1:9", "--system-id", "1", "--timeout", timeout])
    assert result.exit_code == 2, result.output
    assert "--timeout must be positive" in result.stderr
