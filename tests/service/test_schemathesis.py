"""schemathesis over the served OpenAPI: whatever it sends, the service never answers with a 5xx."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error

from gcs_planner.service import Settings

from .conftest import API_KEY, LiveService, start_service


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveService]:
    db = tmp_path_factory.mktemp("fuzz") / "fuzz.db"
    svc = start_service(
        Settings(database_url=f"sqlite:///{db}", api_keys=(API_KEY,), executor="inline", planner_budget_s=2.0)
    )
    yield svc
    svc.stop()


@pytest.fixture(scope="module")
def api_schema(live: LiveService):
    schema = schemathesis.openapi.from_url(f"{live.base_url}/openapi.json")
    # Event streams never end on their own, and a generated plan could be flown: leave those out.
    return schema.exclude(path_regex=r"(/events|/telemetry)$")


schema = schemathesis.pytest.from_fixture("api_schema")


@schema.parametrize()
@settings(max_examples=6, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_error(case, live: LiveService):
    case.call_and_validate(
        base_url=live.base_url, headers={"X-API-Key": API_KEY}, checks=[not_a_server_error], timeout=60
    )
