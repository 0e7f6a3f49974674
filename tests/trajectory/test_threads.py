"""The lower level called from several threads of one process (an operation's repair beside the
search it interrupted, two operations of one service) gives each thread its own right answer.

Two threads inside one compiled IPOPT solver crash the interpreter (a segmentation fault, which
took a whole CI run with it), so the solves run in a child process and the test reads its exit.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent(
    """
    import sys, threading
    from gcs_planner.model import problem_from_scenario
    from gcs_planner.scenario import load_scenario
    from gcs_planner.trajectory import TrajectoryOptions, plan_route

    pb = problem_from_scenario(load_scenario("paper-two-uav-12-sites"))
    routes = [("uav1", ["1", "2", "9"]), ("uav2", ["7", "8", "3", "4"])]
    serial = [plan_route(pb, u, s, TrajectoryOptions()).total_time_s for u, s in routes]
    got, errors = {}, []

    def work(i):
        u, s = routes[i % 2]
        try:
            for n in range(3):
                got[(i, n)] = plan_route(pb, u, s, TrajectoryOptions()).total_time_s
        except Exception as exc:
            errors.append(repr(exc))

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wrong = {k: v for k, v in got.items() if abs(v - serial[k[0] % 2]) > 1e-6 * serial[k[0] % 2]}
    print(len(got), "solves", "wrong:", wrong, "errors:", errors)
    sys.exit(1 if wrong or errors or len(got) != 12 else 0)
    """
)


def test_routes_solved_in_four_threads_at_once_are_the_serial_ones():
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, f"exit {r.returncode} (-11 or 139: a segmentation fault)\n{r.stdout}\n{r.stderr[-2000:]}"
