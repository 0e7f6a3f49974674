"""docker-compose.yml: no Docker engine here, so check that everything it runs and sets exists."""

from __future__ import annotations

import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import typer.main
import yaml

from gcs_planner.cli import app
from gcs_planner.service.settings import Settings

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = yaml.safe_load((ROOT / "docker-compose.yml").read_text(encoding="utf-8"))
SERVICES = COMPOSE["services"]


def _substitute(value: str) -> str:
    # compose's ${VAR:?message} / ${VAR:-default}: any non-empty value stands in for the operator's
    return re.sub(r"\$\{(\w+)(:[?-][^}]*)?\}", "placeholder-key", value)


def test_the_three_services_and_their_health_checks():
    assert set(SERVICES) == {"postgres", "emulator", "planner"}
    for name, svc in SERVICES.items():
        assert "healthcheck" in svc, name
        assert svc["healthcheck"]["test"][0] in ("CMD", "CMD-SHELL")
    deps = SERVICES["planner"]["depends_on"]
    assert deps["postgres"]["condition"] == deps["emulator"]["condition"] == "service_healthy"
    assert (ROOT / SERVICES["planner"]["build"]["dockerfile"]).is_file()


@pytest.mark.parametrize("service", ["emulator", "planner"])
def test_commands_parse_with_the_real_cli(service):
    argv = SERVICES[service]["command"]
    assert argv[0] == "gcs-plan"
    group = typer.main.get_command(app)
    cmd = group.get_command(group.context_class(group), argv[1])  # type: ignore[attr-defined]
    assert cmd is not None, f"gcs-plan has no command {argv[1]!r}"
    # parsing (not running) checks every option exists and every value has the right type
    ctx = cmd.make_context(argv[1], list(argv[2:]))
    assert ctx.params


def test_planner_environment_names_settings_fields_and_validates(monkeypatch):
    env = SERVICES["planner"]["environment"]
    fields = {f"GCS_{name.upper()}" for name in Settings.model_fields}
    unknown = sorted(set(env) - fields)
    assert not unknown, f"docker-compose sets variables the service does not read: {unknown}"
    for k, v in env.items():
        monkeypatch.setenv(k, _substitute(str(v)))
    s = Settings(_env_file=None)  # type: ignore[call-arg]
    assert s.database_url == "postgresql+psycopg://placeholder-key:placeholder-key@postgres:5432/placeholder-key"
    assert s.key_accepted("placeholder-key")
    emu_ports = {14550 + i for i in range(len(s.vehicles))}
    assert {int(v.connection.rsplit(":", 1)[1]) for v in s.vehicles} == emu_ports
    assert all(v.connection.startswith("udpout:emulator:") for v in s.vehicles)


def test_planner_health_check_hits_a_real_route():
    from gcs_planner.service import create_app

    test = " ".join(SERVICES["planner"]["healthcheck"]["test"])
    path = re.search(r"http://127\.0\.0\.1:8000(/[\w/]+)", test)
    assert path is not None
    paths = create_app(Settings(database_url="sqlite://")).openapi()["paths"]
    assert "get" in paths[path.group(1)]


def test_restart_policy_limits_and_no_credentials_in_the_file():
    text = (ROOT / "docker-compose.yml").read_text(encoding="utf-8")
    assert "gcs:gcs" not in text and "POSTGRES_PASSWORD: gcs" not in text
    assert SERVICES["postgres"]["environment"]["POSTGRES_PASSWORD"].startswith("${GCS_DB_PASSWORD:?")
    for name, svc in SERVICES.items():
        assert svc.get("restart") == "unless-stopped", name
        limits = svc["deploy"]["resources"]["limits"]
        assert float(limits["cpus"]) > 0 and limits["memory"].endswith(("M", "G")), name
    # published on loopback unless the operator says otherwise
    assert SERVICES["planner"]["ports"] == ["${GCS_PUBLISH_ADDRESS:-127.0.0.1}:8000:8000"]


def test_the_image_runs_as_a_non_root_user():
    lines = [ln.split() for ln in (ROOT / "Dockerfile").read_text(encoding="utf-8").splitlines() if ln.strip()]
    users = [ln[1] for ln in lines if ln[0] == "USER"]
    assert users and users[-1].split(":")[0] not in ("root", "0")
    cmd = next(i for i, ln in enumerate(lines) if ln[0] == "CMD")
    assert next(i for i, ln in enumerate(lines) if ln[0] == "USER") < cmd


def _emulator_health_check(ports: dict[int, int]) -> list[str]:
    code = SERVICES["emulator"]["healthcheck"]["test"][3]
    for default, port in ports.items():
        code = code.replace(f"{default})", f"{port})")
    return [sys.executable, "-c", code]


def test_the_emulator_health_check_asks_every_vehicle(emulator_factory):
    from gcs_planner.scenario import load_scenario
    from sim import setup_from_scenario

    expose = [int(p.split("/")[0]) for p in SERVICES["emulator"]["expose"]]
    check = SERVICES["emulator"]["healthcheck"]["test"][3]
    assert all(f"{p})" in check for p in expose), "a port the emulator exposes is not health-checked"
    setup = setup_from_scenario(load_scenario("paper-two-uav-12-sites").model_dump(mode="json"))
    emu = emulator_factory(list(setup.vehicles), wind=setup.wind, origin=setup.origin)
    ports = [port for _host, port in emu.endpoints.values()]
    run = subprocess.run(_emulator_health_check(dict(zip(expose, ports, strict=True))), capture_output=True, timeout=30)
    assert run.returncode == 0, run.stderr.decode()[-500:]
    # one vehicle silent (its port leads nowhere): the check fails
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as dead:
        dead.bind(("127.0.0.1", 0))
        silent = {expose[0]: ports[0], expose[1]: dead.getsockname()[1]}
        run = subprocess.run(_emulator_health_check(silent), capture_output=True, timeout=30)
    assert run.returncode != 0
