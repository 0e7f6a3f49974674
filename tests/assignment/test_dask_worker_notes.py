"""A Dask cluster whose workers would make every solve slower is named, with the fix, when a plan connects.

The default `dask worker` (with a nanny) and a LocalCluster of processes set MALLOC_TRIM_THRESHOLD_
in their workers' environment, which turns off glibc's dynamic thresholds (docs/assignment.md: the
template's solves about 30 % slower). The planner cannot change a running worker's allocator; it says so.
"""

from __future__ import annotations

import logging
import os

import dask.config
import pytest
from distributed import Client, LocalCluster

from gcs_planner.assignment.dask_deployment import NANNY_KEEPS_MALLOC, environ_kept
from gcs_planner.assignment.executor import dask_worker_notes, open_executor


def _cluster() -> LocalCluster:
    return LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None)


@pytest.mark.slow
def test_a_nannys_trim_threshold_is_named_with_its_fix_and_gone_once_unset(caplog: pytest.LogCaptureFixture) -> None:
    with environ_kept(), _cluster() as cluster:
        # the nanny has written MALLOC_TRIM_THRESHOLD_ into this process's environment too
        with Client(cluster, set_as_default=False) as client:
            notes = dask_worker_notes(client)
        assert len(notes) == 1, notes
        assert "MALLOC_TRIM_THRESHOLD_=65536" in notes[0] and "--no-nanny" in notes[0]
        assert "pre-spawn-environ.MALLOC_TRIM_THRESHOLD_ set to null" in notes[0]
        # a plan that connects to such a cluster logs it
        spec = "dask://" + cluster.scheduler_address.removeprefix("tcp://")
        with caplog.at_level(logging.WARNING, logger="gcs_planner.assignment"), open_executor(spec) as executor:
            assert executor is not None
        assert notes[0] in caplog.text
    # the fix the note names: the nanny's variable set to null in the Dask configuration
    assert "MALLOC_TRIM_THRESHOLD_" not in os.environ  # environ_kept put it back as it was
    with environ_kept(), dask.config.set(NANNY_KEEPS_MALLOC), _cluster() as cluster, Client(cluster, set_as_default=False) as client:
        assert dask_worker_notes(client) == []
