"""Rules that span several fields of a scenario; each problem names the field a person must change."""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING

from gcs_planner.errors import FieldProblem

if TYPE_CHECKING:
    from gcs_planner.scenario.schema import Scenario


def _duplicates(values: list) -> list:
    return sorted(v for v, n in Counter(values).items() if n > 1)


def cross_field_problems(sc: Scenario) -> list[FieldProblem]:
    out: list[FieldProblem] = []
    types = set(sc.demand_types)
    for dup in _duplicates(list(sc.demand_types)):
        out.append(FieldProblem("demand_types", f"demand type {dup!r} is listed twice"))
    for dup in _duplicates([s.id for s in sc.sites]):
        out.append(FieldProblem("sites", f"site id {dup!r} is used by more than one site"))
    for dup in _duplicates([v.id for v in sc.fleet]):
        out.append(FieldProblem("fleet", f"UAV id {dup!r} is used by more than one UAV"))
    for dup in _duplicates([v.system_id for v in sc.fleet]):
        out.append(FieldProblem("fleet", f"MAVLink system_id {dup} is given to more than one UAV"))

    site_ids = {s.id for s in sc.sites}
    for i, site in enumerate(sc.sites):
        if site.type not in types:
            out.append(FieldProblem(f"sites[{i}].type", f"unknown demand type {site.type!r}; known: {sorted(types)}"))
    for m, veh in enumerate(sc.fleet):
        for k in veh.capacity:
            if k not in types:
                out.append(
                    FieldProblem(f"fleet[{m}].capacity.{k}", f"unknown demand type {k!r}; known: {sorted(types)}")
                )
        for n in veh.success_rate:
            if n not in site_ids:
                out.append(FieldProblem(f"fleet[{m}].success_rate.{n}", f"no site has id {n!r}"))
        if veh.delivery_radius_m is None and sc.delivery_radius_m <= 0:  # pragma: no cover - schema forbids
            out.append(FieldProblem(f"fleet[{m}].delivery_radius_m", "must be positive"))
    if out:
        return out  # the capacity rules below assume ids and types are sound

    per_type = Counter(s.type for s in sc.sites)
    for k, need in sorted(per_type.items()):
        have = sum(v.capacity.get(k, 0) for v in sc.fleet)
        if have < need:
            out.append(
                FieldProblem(
                    "fleet",
                    f"the fleet can serve {have} site(s) of type {k!r} but the scenario has {need}: "
                    f"raise a UAV's capacity.{k} or remove sites",
                )
            )
    for i, site in enumerate(sc.sites):
        if not any(v.capacity.get(site.type, 0) > 0 for v in sc.fleet):
            out.append(FieldProblem(f"sites[{i}]", f"no UAV can serve site {site.id!r} (type {site.type!r})"))

    required = sc.required_demand()
    best = 0.0
    for site in sc.sites:
        rates = [
            v.success_rate.get(site.id, v.success_rate_default) for v in sc.fleet if v.capacity.get(site.type, 0) > 0
        ]
        best += max(rates, default=0.0) * site.value
    if required > best + 1e-9:
        out.append(
            FieldProblem(
                "min_demand",
                f"V_min = {required:.2f} is above {best:.2f}, the most any assignment can fulfil "
                f"(Σ_n max_m λ_mn·V_n)",
            )
        )
    return out
