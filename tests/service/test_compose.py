"""docker-compose.yml: no Docker engine here, so check that everything it runs and sets exists."""

from __future__ import annotations

import re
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
    assert s.database_url.startswith("postgresql+psycopg://gcs:gcs@postgres:5432/")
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
