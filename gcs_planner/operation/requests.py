"""Operator requests as data: validated when made, stored if the caller stores them, taken by the operation's thread.

A request answered "accepted" must not vanish when the ground station dies before the operation's
thread takes it. So each one is a small JSON-ready record, numbered in the order it is queued
(:attr:`OperatorRequest.id`), handed to the operation's ``on_request`` hook *before* it is queued
(the service writes it to its database there, so it is durable before the answer goes out), and
taken by the operation's thread in that order. Taken is therefore one number, the count of
requests taken (``requests_taken`` in the checkpoint): the checkpoint that holds a request's effect
also holds its mark, written in the same transaction, and a restored operation takes again exactly
the stored requests numbered from there on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from gcs_planner.errors import InputError
from gcs_planner.model import Disturbance, Site, disturbance_block, disturbance_from_spec
from gcs_planner.scenario.schema import DisturbanceSpec


class RequestKind(StrEnum):
    """What the operator asked for (the operation's public calls of the same names)."""

    ADD_SITE = "add_site"
    CANCEL_SITE = "cancel_site"
    SET_SITE_VALUE = "set_site_value"
    SET_WIND = "set_wind"
    REPLAN = "replan"
    ABORT = "abort"


@dataclass(frozen=True)
class OperatorRequest:
    """One operator request: its kind, its arguments as JSON-ready ``body``, and its number (-1: not queued yet).

    Bodies: ``add_site`` {id, x_m, y_m, type, value}; ``cancel_site`` {site_id}; ``set_site_value``
    {site_id, value}; ``set_wind`` {disturbance (a scenario's disturbance block), reason};
    ``replan`` and ``abort`` {reason}.
    """

    kind: RequestKind
    body: dict[str, Any] = field(default_factory=dict)
    id: int = -1

    @classmethod
    def add_site(cls, site: Site) -> OperatorRequest:
        return cls(RequestKind.ADD_SITE, {"id": site.id, "x_m": site.xy_m[0], "y_m": site.xy_m[1],
                                          "type": site.demand_type, "value": site.value})

    @classmethod
    def set_wind(cls, disturbance: Disturbance, reason: str) -> OperatorRequest:
        return cls(RequestKind.SET_WIND, {"disturbance": disturbance_block(disturbance), "reason": reason})

    def site(self) -> Site:
        """The site of an ``add_site`` request."""
        b = self.body
        return Site(str(b["id"]), (float(b["x_m"]), float(b["y_m"])), str(b["type"]), float(b["value"]))

    def disturbance(self) -> Disturbance:
        """The disturbance of a ``set_wind`` request."""
        return disturbance_from_spec(DisturbanceSpec.model_validate(self.body["disturbance"]))

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "kind": self.kind.value, "body": dict(self.body)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> OperatorRequest:
        """The request a :meth:`to_dict` (e.g. a stored row) describes; InputError naming what is wrong."""
        try:
            return cls(RequestKind(d["kind"]), dict(d.get("body") or {}), int(d["id"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"malformed operator request {d!r}: {exc!r}") from exc
