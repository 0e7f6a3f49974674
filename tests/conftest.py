"""Suite-wide pytest setup: the emulator's fixtures (``emulator_factory``) for every test folder.

Property tests draw fresh examples on a developer's machine, where finding a new counter-example is
the point; under CI they run derandomized, so whether a run passes never depends on a random draw.
Neither profile has a deadline: an example's wall time on a loaded machine is not a property of the
code, and a test that fails on it is a timed assertion.
"""

import os
from collections.abc import Iterator

import pytest
from hypothesis import settings

from gcs_planner.assignment.dask_deployment import environ_kept

pytest_plugins = ["sim.pytest_plugin"]

settings.register_profile("dev", deadline=None)
settings.register_profile("ci", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


@pytest.fixture(autouse=True)
def _environ_kept() -> Iterator[None]:
    """Each test leaves the environment as it found it: a Dask nanny (a LocalCluster) writes its
    workers' variables into this process's, which every process a later test starts would inherit."""
    with environ_kept():
        yield
