"""`gcs-plan` commands where the machine, not the scenario, is in the way: one line and exit 2, no traceback."""

from __future__ import annotations

import socket
from collections.abc import Iterator

import pytest
from typer.testing import CliRunner

from gcs_planner.cli import app

runner = CliRunner()


@pytest.fixture
def taken_port() -> Iterator[int]:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


def _refused(args: list[str]) -> str:
    result = runner.invoke(app, args)
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert isinstance(result.exception, SystemExit)  # not an exception escaping the command
    assert "Traceback" not in result.output
    return result.output


def test_serve_on_a_port_in_use(taken_port: int, monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    monkeypatch.setenv("GCS_API_KEYS", "k-serve-test")
    monkeypatch.setenv("GCS_DATABASE_URL", f"sqlite:///{tmp_path / 'gcs.db'}")
    out = _refused(["serve", "--port", str(taken_port)])
    assert f"cannot listen on 127.0.0.1:{taken_port}" in out and "in use" in out


@pytest.mark.parametrize(("env", "args", "field"), [
    ({"GCS_PORT": "eighty"}, [], "port"),
    ({}, ["--port", "70000"], "port"),
    ({"GCS_VEHICLES": '[{"name": "x"}]'}, [], "vehicles.0.connection"),
])
def test_serve_with_bad_settings_names_the_setting_and_never_the_keys(
    env: dict[str, str], args: list[str], field: str, monkeypatch: pytest.MonkeyPatch, tmp_path
) -> None:
    monkeypatch.setenv("GCS_API_KEYS", "k-never-shown-123")
    monkeypatch.setenv("GCS_DATABASE_URL", f"sqlite:///{tmp_path / 'gcs.db'}")
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    out = _refused(["serve", *args])
    assert field in out
    assert "k-never-shown-123" not in out


def test_emulate_on_a_udp_port_in_use() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        out = _refused(["emulate", "paper-single-uav-5-sites", "--listen", f"udp:127.0.0.1:{port}", "--duration", "1"])
    assert f"cannot listen on 127.0.0.1:{port}" in out and "--listen" in out


@pytest.mark.parametrize("command", [["check"], ["margins"], ["validate"], ["export", "--vehicle", "uav1"]])
def test_a_binary_file_given_as_scenario_or_plan(command: list[str], tmp_path) -> None:
    blob = tmp_path / "photo.yaml"
    blob.write_bytes(b"\xff\xd8\xff\xe0\x00\x10JFIF\x00")
    out = _refused([command[0], str(blob), *command[1:]])
    assert "not UTF-8 text" in out


@pytest.mark.parametrize("limit", ["nan", "0", "-2"])
def test_trajectory_refuses_a_time_limit_that_is_not_positive(limit: str) -> None:
    out = _refused(["trajectory", "paper-single-uav-5-sites", "--vehicle", "uav1", "--sequence", "1", "--time-limit", limit])
    assert "--time-limit must be a positive number of seconds" in out
