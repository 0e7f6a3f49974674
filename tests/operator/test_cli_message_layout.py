"""A message `gcs-plan` prints is one line whatever the terminal: a path in it survives a pipe, a log and grep."""

from __future__ import annotations

import fcntl
import os
import pty
import struct
import subprocess
import sys
import termios
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gcs_planner.cli import app

# Deep enough that the path alone is longer than any terminal the suite might be run in.
_DEEP = ("a-folder-with-a-long-name-" * 3).join(f"/{i}" for i in range(8)).lstrip("/")


def _long_path_to_a_bad_scenario(tmp_path: Path) -> Path:
    folder = tmp_path / _DEEP
    folder.mkdir(parents=True)
    bad = folder / "scenario-with-a-long-name.yaml"
    bad.write_bytes(b"\xff\xfe not text")
    assert len(str(bad)) > 250
    return bad


def _gcs_plan(args: list[str], env_overrides: dict[str, str | None]) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    for k, v in env_overrides.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    return subprocess.run(
        [sys.executable, "-m", "gcs_planner", *args], capture_output=True, text=True, env=env, timeout=120, check=False
    )


@pytest.mark.parametrize("columns", [None, "40", "200"])
def test_an_error_naming_a_long_path_is_one_line_in_a_pipe(columns: str | None, tmp_path: Path) -> None:
    bad = _long_path_to_a_bad_scenario(tmp_path)
    done = _gcs_plan(["check", str(bad)], {"COLUMNS": columns, "LINES": None})
    assert done.returncode == 2, done.stderr
    _assert_path_whole(done.stderr, bad)
    assert any(str(bad) in line and "not UTF-8 text" in line for line in done.stderr.splitlines())
    assert done.stdout == ""


@pytest.mark.parametrize("columns", [None, "40"])
def test_in_process_runner_keeps_the_path_whole(columns: str | None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    if columns is None:
        monkeypatch.delenv("COLUMNS", raising=False)
    else:
        monkeypatch.setenv("COLUMNS", columns)
    bad = _long_path_to_a_bad_scenario(tmp_path)
    result = CliRunner().invoke(app, ["check", str(bad)])
    assert result.exit_code == 2
    _assert_path_whole(result.output, bad)


def test_on_a_narrow_terminal_the_path_is_not_split(tmp_path: Path) -> None:
    """On a real terminal the line is left for the terminal to fold: no newline is written inside it."""
    bad = _long_path_to_a_bad_scenario(tmp_path)
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 40, 0, 0))
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
    env["TERM"] = "xterm"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs_planner", "check", str(bad)], stdin=slave, stdout=slave, stderr=slave, env=env
    )
    os.close(slave)
    chunks: list[bytes] = []
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(master)
    assert proc.wait(timeout=120) == 2
    screen = b"".join(chunks).decode("utf-8", "replace")
    _assert_path_whole(_strip_ansi(screen), bad)


def _assert_path_whole(output: str, path: Path) -> None:
    """The path shows up, and every piece of it that shows up is part of the whole path on one line."""
    assert str(path) in output, output
    assert output.count(path.name) == output.count(str(path)), output
    assert output.count(_DEEP[:40]) == output.count(str(path)), output


def _strip_ansi(text: str) -> str:
    import re

    return re.sub(r"\x1b\[[0-9;?]*[ -/]*[@-~]", "", text)


def test_every_message_goes_through_say() -> None:
    """A text printed straight through a rich console would be hard-wrapped again: only renderables may."""
    import ast

    import gcs_planner

    root = Path(gcs_planner.__file__).parent
    offenders = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("print", "log")
                and isinstance(node.func.value, ast.Name)
                and "console" in node.func.value.id
                and node.args
                and isinstance(node.args[0], ast.JoinedStr | ast.Constant | ast.BinOp)
            ):
                offenders.append(f"{path.relative_to(root)}:{node.lineno}")
    assert not offenders, f"print messages with say() from gcs_planner.cli._app: {offenders}"
