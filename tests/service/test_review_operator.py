"""What an operator can send that the service once answered with a 500 or took without checking."""

from __future__ import annotations

import pytest

from gcs_planner.service import Settings

from .conftest import API_KEY, LiveService


@pytest.mark.parametrize("key", ["wrongé", "ключ", API_KEY + "é"])
def test_a_non_ascii_api_key_is_refused_with_401(service: LiveService, key: str) -> None:
    with service.client(key=False) as c:
        r = c.post("/api/scenarios", headers={"X-API-Key": key.encode("utf-8")}, json={})
    assert r.status_code == 401, r.text
    body = r.json()
    assert body["error"] == "unauthorized" and body["path"] == "/api/scenarios"
    assert API_KEY not in r.text


def test_key_accepted_compares_any_text() -> None:
    s = Settings(api_keys=("clé-ascii-free",), database_url="sqlite://")
    assert s.key_accepted("clé-ascii-free")
    assert not s.key_accepted("cle-ascii-free")
    assert not s.key_accepted("é")
