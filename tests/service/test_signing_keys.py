"""Signing keys come only from the configured key folder or a named secret, are read with a bound,
and a refusal never tells what exists on the server."""

from __future__ import annotations

import os
from pathlib import Path

import httpx
import pytest

from .conftest import LiveService


def _register(c: httpx.Client, ref: str) -> httpx.Response:
    return c.post("/api/vehicles", json={"name": "s", "connection": "udpout:127.0.0.1:9", "system_id": 9,
                                         "signing_key_ref": ref})


@pytest.mark.parametrize("ref", ["file:/etc/shadow", "file:/dev/zero", "env:GCS_API_KEYS", "file:link",
                                 "key:../keys/link", "key:.hidden", "key:a/b", "secret:A B"])
def test_references_to_server_paths_or_variables_are_refused_by_form(service: LiveService, ref: str) -> None:
    with service.client() as c:
        r = _register(c, ref)
    assert r.status_code == 422 and r.json()["path"] == "body.signing_key_ref", r.text
    assert "key:NAME" in r.json()["detail"] and "bytes" not in r.json()["detail"]


def test_every_unusable_key_gets_the_same_sentence(service: LiveService, tmp_path: Path) -> None:
    keys = Path(service.settings.signing_key_dir or "")
    (keys / "short").write_bytes(b"x" * 31)
    (keys / "huge").write_bytes(b"0" * 10_000_000)
    (keys / "zero").symlink_to("/dev/zero")
    outside = tmp_path / "outside.key"
    outside.write_bytes(os.urandom(32))
    (keys / "escape").symlink_to(outside)  # a link out of the folder is not followed
    (keys / "dir").mkdir()
    (keys / "good").write_bytes(os.urandom(32).hex().encode() + b"\n")
    os.environ["GCS_SIGNING_KEY_BADHEX"] = "zz" * 32
    try:
        with service.client() as c:
            details = {}
            for name in ("missing", "short", "huge", "zero", "escape", "dir"):
                r = _register(c, f"key:{name}")
                assert r.status_code == 422, (name, r.text)
                details[name] = r.json()["detail"].replace(f"key:{name}", "key:NAME")
            for name in ("BADHEX", "MISSING"):
                r = _register(c, f"secret:{name}")
                assert r.status_code == 422
                details[name] = r.json()["detail"].replace(f"secret:{name}", "key:NAME")
            assert len(set(details.values())) == 1, details  # nothing tells one case from another
            assert _register(c, "key:good").status_code == 201
    finally:
        del os.environ["GCS_SIGNING_KEY_BADHEX"]


def test_a_named_secret_is_read_from_its_variable(service: LiveService) -> None:
    os.environ["GCS_SIGNING_KEY_UAV7"] = os.urandom(32).hex()
    try:
        with service.client() as c:
            r = _register(c, "secret:uav7")
            assert r.status_code == 201 and r.json()["signed"] is True
            assert os.environ["GCS_SIGNING_KEY_UAV7"] not in c.get("/api/vehicles").text
    finally:
        del os.environ["GCS_SIGNING_KEY_UAV7"]
