"""One error tree for the whole project.

Exceptions are for broken things and bad input; an infeasible route or scenario is a *status* in a
result object, not an exception. The REST service maps this tree to HTTP codes in one handler.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


class GcsPlannerError(Exception):
    """Base of every error gcs-planner raises on purpose."""


@dataclass(frozen=True)
class FieldProblem:
    """One thing wrong with an input, located by its path (``fleet[0].airspeed_m_s``)."""

    path: str
    message: str

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class ScenarioError(GcsPlannerError, ValueError):
    """A scenario (or part of one) is invalid. Carries every problem found, each with its path."""

    def __init__(self, problems: Sequence[FieldProblem] | str, *, source: str | None = None):
        if isinstance(problems, str):
            problems = [FieldProblem("", problems)]
        self.problems: tuple[FieldProblem, ...] = tuple(problems)
        self.source = source
        head = f"invalid scenario{f' {source}' if source else ''}"
        super().__init__(head + ":\n" + "\n".join(f"  - {p}" for p in self.problems))


class InputError(GcsPlannerError, ValueError):
    """A request names something that does not exist or cannot be used (unknown site, empty sequence)."""


class SolverError(GcsPlannerError, RuntimeError):
    """A numerical back end broke (not: found the problem infeasible; that is a status)."""


class LinkError(GcsPlannerError, ConnectionError):
    """The MAVLink link to a vehicle failed: no heartbeat, wrong system id, refused command."""


class LinkTimeout(LinkError, TimeoutError):
    """A vehicle did not answer within the protocol's timeouts and retries."""


class UploadError(LinkError):
    """A mission transfer failed or its read-back did not match what was sent."""


class ConflictError(GcsPlannerError):
    """A request conflicts with the current state of a resource (e.g. cancelling a finished job)."""


class NotFoundError(GcsPlannerError, KeyError):
    """A stored resource does not exist."""

    def __str__(self) -> str:  # KeyError quotes its argument; we want the sentence
        return str(self.args[0]) if self.args else "not found"
