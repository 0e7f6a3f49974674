"""A real Dask deployment: `dask scheduler` and `dask worker` processes, as an operator would start them.

The planner reaches them through ``executor="dask://HOST:PORT"``. Results must equal the inline
executor's (batches are fixed by the search, answers read back in request order), and a worker
killed mid-search must not lose the search: the scheduler hands its tasks to the worker left.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

import gcs_planner
from gcs_planner.assignment import BilevelSettings, PlannerOptions, plan_problem
from gcs_planner.assignment.dask_deployment import DaskDeployment

from .conftest import assert_same_plan, build, eighteen_sites, in_flight_options, scenario_dict, vehicle

REPO = Path(gcs_planner.__file__).resolve().parents[1]
SETTINGS = BilevelSettings(exhaustive_limit=0, batch_size=4, restarts=1, pool=3, kicks=2)


@pytest.fixture
def deployment(tmp_path: Path) -> Iterator[tuple[str, list[subprocess.Popen[bytes]]]]:
    """A scheduler and two single-process workers (no nanny, so a killed worker stays dead)."""
    # the workers import this checkout's planner
    with DaskDeployment(2, log=tmp_path / "dask.log", pythonpath=str(REPO)) as dask:
        yield dask.spec, dask.workers


def _six_sites():
    return build(
        scenario_dict(
            [("1", 700, 200), ("2", 1300, -300), ("3", 900, 900), ("4", 200, 1300), ("5", -600, 800), ("6", 1500, 600)],
            [vehicle("u1", 1, 0, 0), vehicle("u2", 2, 0, 600, heading=1.5707963)],
        )
    )


@pytest.mark.slow
def test_dask_processes_give_the_inline_result_and_survive_a_killed_worker(deployment):
    spec, workers = deployment
    sc, pb = _six_sites()
    base = PlannerOptions(deterministic=True, bilevel=SETTINGS, seed=2)
    inline = plan_problem(pb, PlannerOptions(**{**base.__dict__, "executor": "inline"}), scenario=sc)
    on_dask = plan_problem(pb, PlannerOptions(**{**base.__dict__, "executor": spec}), scenario=sc)
    assert inline.ok and on_dask.ok
    assert [v.sequence for v in on_dask.vehicles] == [v.sequence for v in inline.vehicles]
    assert on_dask.makespan_s == inline.makespan_s
    assert on_dask.search["coarse_solves"] == inline.search["coarse_solves"]

    # Kill one worker (SIGKILL, no nanny to bring it back) once the seeds are out on the cluster.
    killed = threading.Event()

    def progress(event) -> None:
        if not killed.is_set() and event.message.startswith("solving"):
            killed.set()
            threading.Timer(0.3, lambda: os.killpg(workers[0].pid, signal.SIGKILL)).start()

    # a new plan_problem solves everything afresh (the cache is per search)
    survived = plan_problem(pb, PlannerOptions(**{**base.__dict__, "executor": spec}), scenario=sc, progress=progress)
    workers[0].wait(timeout=30)
    assert killed.is_set() and workers[0].returncode == -signal.SIGKILL
    assert survived.ok, survived.reason
    assert [v.sequence for v in survived.vehicles] == [v.sequence for v in inline.vehicles]
    assert survived.makespan_s == inline.makespan_s


@pytest.mark.slow
def test_kicks_as_tasks_on_dask_give_the_inline_plan_and_survive_a_killed_worker(deployment):
    """Above 16 free sites whole perturbations are the tasks (BilevelSettings.parallel_kicks)."""
    spec, workers = deployment
    sc, pb = eighteen_sites()
    inline = plan_problem(pb, in_flight_options(executor="inline"), scenario=sc)
    assert inline.ok and inline.search["perturbations"] > 0
    killed = threading.Event()

    def progress(event) -> None:
        # the first perturbation taken in: the others of the window are out on the workers
        if not killed.is_set() and event.message.startswith("perturbation"):
            killed.set()
            os.killpg(workers[0].pid, signal.SIGKILL)

    survived = plan_problem(pb, in_flight_options(executor=spec), scenario=sc, progress=progress)
    workers[0].wait(timeout=30)
    assert killed.is_set() and workers[0].returncode == -signal.SIGKILL
    assert survived.ok, survived.reason
    assert_same_plan(survived, inline)
