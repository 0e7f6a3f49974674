"""A real service: uvicorn serving ``create_app`` on a loopback socket in a thread, per database."""

from __future__ import annotations

import atexit
import os
import shutil
import socket
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
import uvicorn
from sqlmodel import SQLModel

from gcs_planner.service import Settings, create_app
from gcs_planner.service.db import make_engine

# sim.pytest_plugin is enabled suite-wide in tests/conftest.py

API_KEY = "test-key-0123456789abcdef"
READ_KEY = "read-key-0123456789abcdef"  # may only read (GCS_READ_KEYS)


@dataclass
class LiveService:
    settings: Settings
    base_url: str
    server: uvicorn.Server
    thread: threading.Thread

    def client(self, *, key: bool | str = True) -> httpx.Client:
        """A client sending the change key (the default), ``key`` itself if a string, or no key."""
        headers = {"X-API-Key": key if isinstance(key, str) else API_KEY} if key else {}
        return httpx.Client(base_url=self.base_url, headers=headers, timeout=60.0)

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=30)


def start_service(settings: Settings) -> LiveService:
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    config = uvicorn.Config(create_app(settings), log_level="warning", lifespan="on")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True, name="uvicorn")
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError("the service did not start")
        time.sleep(0.02)
    return LiveService(settings, f"http://127.0.0.1:{port}", server, thread)


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'gcs.db'}"
        return
    url = os.environ.get("GCS_TEST_POSTGRES_URL")
    if not url:
        pytest.skip("GCS_TEST_POSTGRES_URL is not set (the CI script starts a PostgreSQL server and sets it)")
    engine = make_engine(url)
    SQLModel.metadata.drop_all(engine)  # every test starts from an empty database, as on SQLite
    engine.dispose()
    yield url


@pytest.fixture
def settings(database_url: str, tmp_path: Path) -> Settings:
    # in-thread lower-level solves: a process pool per test would cost more than it saves on two cores
    return Settings(
        database_url=database_url, api_keys=(API_KEY,), read_keys=(READ_KEY,), log_json=True, planner_budget_s=30.0,
        executor="inline", job_db_retry_s=1.0, signing_key_dir=str(_key_dir(tmp_path)),
    )


def _key_dir(tmp_path: Path) -> Path:
    keys = tmp_path / "keys"
    keys.mkdir(exist_ok=True)
    return keys


@pytest.fixture
def service(settings: Settings) -> Iterator[LiveService]:
    svc = start_service(settings)
    yield svc
    svc.stop()


PAPER_TWO_UAV_SEQUENCES = {"uav1": ["1", "8", "9", "10", "11", "6"], "uav2": ["7", "2", "3", "4", "5", "12"]}


@pytest.fixture(scope="module")
def two_uav_plan() -> dict:
    """A real robust plan of paper-two-uav-12-sites (sequences fixed so that it takes a second)."""
    from gcs_planner.assignment import PlannerOptions, plan_problem
    from gcs_planner.model import problem_from_scenario
    from gcs_planner.scenario import load_scenario

    sc = load_scenario("paper-two-uav-12-sites")
    seqs = {k: tuple(v) for k, v in PAPER_TWO_UAV_SEQUENCES.items()}
    plan = plan_problem(problem_from_scenario(sc), PlannerOptions(executor="inline", fixed_sequences=seqs), scenario=sc)
    assert plan.ok, plan.reason
    return plan.to_dict()


def wait_job(c: httpx.Client, job_id: str, timeout_s: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = c.get(f"/api/plan-jobs/{job_id}").json()
        if job["state"] not in ("queued", "running"):
            return job
        time.sleep(0.2)
    raise AssertionError(f"plan job {job_id} did not finish within {timeout_s} s")


@pytest.fixture
def client(service: LiveService) -> Iterator[httpx.Client]:
    with service.client() as c:
        yield c


CHROMIUM = "/usr/bin/chromium"  # Debian's; .ci/run installs it
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]


def launch_chromium(playwright: Any) -> Any:
    """Headless Chromium that starts whatever the temp folder's path.

    Chromium binds its profile's singleton socket under TMPDIR and dies ("Socket path too long") where
    that path passes the 108 bytes of a Unix socket address, so it gets a short temp folder of its own.
    """
    env = dict(os.environ)
    if len(tempfile.gettempdir()) > 60:
        short = Path(tempfile.mkdtemp(prefix="gcs-chromium-", dir="/tmp"))
        atexit.register(shutil.rmtree, short, ignore_errors=True)
        env["TMPDIR"] = str(short)
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, env=env)
