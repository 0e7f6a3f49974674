"""The paper's disturbance parameter sets (Tables 4 and 7), selectable by name.

The source text lost its minus signs; they are restored from the support boxes (a mean must lie inside
its support) and from the captions (Table 7 sets 9–12: "negative correlation", wind turned to the
south-east).
"""

from __future__ import annotations

import copy
from typing import Any

from gcs_planner.errors import ScenarioError

_RHO48 = ((0.6, 0.48), (0.48, 0.6))
_RHO24 = ((0.6, 0.24), (0.24, 0.6))
_I25 = ((0.25, 0.0), (0.0, 0.25))
_I60 = ((0.6, 0.0), (0.0, 0.6))


def _d(mean, sx, sy, cov) -> dict:
    return {"mean_m_s": mean, "covariance_m2_s": cov, "support_m_s": {"x": sx, "y": sy}}


_PRESETS: dict[str, dict] = {
    "paper-table4/1": _d((3.0, 4.0), (1.8, 4.2), (2.8, 5.2), _I25),
    "paper-table4/2": _d((3.0, 4.0), (1.0, 5.0), (2.0, 6.0), _I60),
    "paper-table4/3": _d((3.0, 4.0), (1.0, 5.0), (2.5, 5.5), _RHO48),
    "paper-table7/1": _d((0.0, 0.0), (-1.2, 1.2), (-1.2, 1.2), _I25),
    "paper-table7/2": _d((3.0, 0.0), (1.8, 4.2), (-1.2, 1.2), _I25),
    "paper-table7/3": _d((3.0, 0.0), (1.0, 5.0), (-2.0, 2.0), _I25),
    "paper-table7/4": _d((3.0, 0.0), (1.0, 5.0), (-2.0, 2.0), _I60),
    "paper-table7/5": _d((3.0, 4.0), (1.0, 5.0), (2.0, 6.0), _I60),
    "paper-table7/6": _d((3.0, 4.0), (1.0, 5.0), (2.0, 6.0), _RHO24),
    "paper-table7/7": _d((3.0, 4.0), (1.0, 5.0), (2.5, 5.5), _RHO24),
    "paper-table7/8": _d((3.0, 4.0), (1.0, 5.0), (2.5, 5.5), _RHO48),
    "paper-table7/9": _d((3.0, -4.0), (1.0, 5.0), (-5.5, -2.5), ((0.6, -0.48), (-0.48, 0.6))),
    "paper-table7/10": _d((3.0, -4.0), (1.0, 5.0), (-5.5, -2.5), ((0.7, -0.48), (-0.48, 0.5))),
    "paper-table7/11": _d((3.0, -4.0), (1.0, 5.0), (-5.5, -2.5), ((0.8, -0.48), (-0.48, 0.4))),
    "paper-table7/12": _d((3.0, -4.0), (1.0, 5.0), (-5.5, -2.5), ((0.4, -0.48), (-0.48, 0.8))),
}


def preset_names() -> list[str]:
    """Every disturbance preset's name (``paper-table4/1`` … ``paper-table7/12``)."""
    return list(_PRESETS)


def preset_data(name: str) -> dict[str, Any]:
    """The preset's fields as a scenario file would write them; :class:`ScenarioError` for an unknown name.

    Plain data, so the schema can expand a named disturbance without this module importing it.
    """
    try:
        return copy.deepcopy(_PRESETS[name])
    except KeyError:
        raise ScenarioError(
            f"unknown disturbance preset {name!r}; known: {', '.join(_PRESETS)}", source="disturbance"
        ) from None
