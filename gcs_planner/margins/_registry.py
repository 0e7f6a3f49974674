"""The open registry of margin methods and the one entry point, :func:`margin`, that checks inputs.

A method is a function ``f(time_s, delta, disturbance, *, option=default, ...) -> float`` returning γ in
metres. A method proved only for grids of short steps also registers its ``step_bound``: the
longest step (s) its options allow, which the lower level then imposes on every route it plans. Modules of this package register theirs on import; a name that is not registered yet is looked
up as a module of the same name (``grid-sdp`` → ``grid_sdp.py``) so a new model only has to live in
this package and call :func:`register_method` — nothing else needs editing.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import math
import numbers
import pkgutil
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gcs_planner.errors import ConflictError, InputError, SolverError
from gcs_planner.model import Disturbance

StepBound = Callable[[Mapping[str, Any]], float | None]


@dataclass(frozen=True)
class MethodInfo:
    """A registered margin method: its function, the options it takes and its step bound."""

    name: str
    function: Callable[..., float]
    options: tuple[str, ...]
    takes_any_option: bool
    summary: str
    # the longest step (s) the method is valid for, given its options (None: any step)
    step_bound: StepBound | None = None


METHODS: dict[str, MethodInfo] = {}

_PACKAGE = __name__.rsplit(".", 1)[0]
_NOT_METHODS = frozenset({"table"})


def register_method(
    name: str,
    function: Callable[..., float] | None = None,
    *,
    summary: str = "",
    step_bound: StepBound | None = None,
) -> Any:
    """Register ``function`` as margin method ``name``; usable as ``@register_method("name")`` too.

    Parameters
    ----------
    name : str
        The method's name (``--margin-method NAME``, ``margin(..., method=NAME)``).
    function : callable, optional
        ``f(time_s, delta, disturbance, *, option=default, ...) -> float``, γ in metres. Its keyword
        parameters (after the three positional ones) are its options; callers passing anything
        else get an error naming the options it does take.
    summary : str
        One line for listings (default: the first line of the function's docstring).
    step_bound : callable, optional
        ``step_bound(options) -> float | None``: the longest grid step (s) the margin holds for
        under those options, or None for any; the lower level keeps every step within it.
    """

    def _register(fn: Callable[..., float]) -> Callable[..., float]:
        if not name or not isinstance(name, str):
            raise InputError(f"a margin method needs a non-empty name, got {name!r}")
        old = METHODS.get(name)
        # Re-importing a module (reload, importlib mode in tests) registers the same function again.
        if old is not None and _identity(old.function) != _identity(fn):
            raise ConflictError(
                f"margin method {name!r} is already registered by {_identity(old.function)}; "
                f"pick another name for {_identity(fn)}"
            )
        params = list(inspect.signature(fn).parameters.values())
        if len(params) < 3:
            raise InputError(f"margin method {name!r} must take (time_s, delta, disturbance, ...)")
        rest = params[3:]
        doc = summary or (inspect.getdoc(fn) or "").split("\n", 1)[0]
        METHODS[name] = MethodInfo(
            name=name,
            function=fn,
            options=tuple(p.name for p in rest if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)),
            takes_any_option=any(p.kind is p.VAR_KEYWORD for p in rest),
            summary=doc,
            step_bound=step_bound,
        )
        return fn

    return _register if function is None else _register(function)


def _identity(fn: Callable[..., Any]) -> str:
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', repr(fn))}"


def method_names() -> list[str]:
    """Every method this package provides, importing the modules that define them."""
    for mod in pkgutil.iter_modules([str(Path(__file__).parent)]):
        if not mod.name.startswith("_") and mod.name not in _NOT_METHODS:
            importlib.import_module(f"{_PACKAGE}.{mod.name}")
    return sorted(METHODS)


def method_info(method: str) -> MethodInfo:
    """The registry entry of ``method``, importing its module on first use.

    Parameters
    ----------
    method : str
        A method name; one not registered yet is looked up as a module of this package.

    Raises
    ------
    InputError
        No such method; the message lists the known ones.
    """
    info = METHODS.get(method)
    if info is None and isinstance(method, str) and method.replace("-", "_").isidentifier():
        module = f"{_PACKAGE}.{method.replace('-', '_')}"
        if importlib.util.find_spec(module) is not None:
            importlib.import_module(module)
            info = METHODS.get(method)
    if info is None:
        raise InputError(f"unknown margin method {method!r}; known methods: {', '.join(method_names())}")
    return info


def max_step_s(method: str, options: Mapping[str, Any] | None = None) -> float | None:
    """The longest grid step (s) margin method ``method`` is valid for under ``options`` (None: any).

    Parameters
    ----------
    method : str
        A registered method name.
    options : mapping, optional
        The method's options (``step_s`` for ``independent``).

    Returns
    -------
    float or None
        Seconds, or None when the method holds for steps of any length. A step option that is not
        a positive number gives None here: the margin call itself rejects it by name.

    Raises
    ------
    InputError
        Unknown method.
    """
    info = method_info(method)
    return None if info.step_bound is None else info.step_bound(dict(options or {}))


def check_margin_inputs(time_s: float, delta: float, disturbance: Disturbance) -> None:
    """Raise :class:`InputError` naming the first thing wrong with a margin request.

    Parameters
    ----------
    time_s : float
        Accumulated time (s): finite.
    delta : float
        Violation probability: strictly between 0 and 1.
    disturbance : Disturbance
        Σc symmetric positive semi-definite (m²/s), covariance and support finite.
    """
    if not isinstance(disturbance, Disturbance):
        raise InputError(f"disturbance must be a gcs_planner.model.Disturbance, got {type(disturbance).__name__}")
    if not _is_real(time_s) or not math.isfinite(time_s):
        raise InputError(f"time_s must be a finite number of seconds, got {time_s!r}")
    if not _is_real(delta) or not (0.0 < delta < 1.0):
        raise InputError(f"delta (violation probability) must lie strictly between 0 and 1, got {delta!r}")
    (sxx, sxy), (syx, syy) = disturbance.covariance_m2_s
    values = (sxx, sxy, syx, syy, *disturbance.radius_m_s)
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"disturbance covariance and support must be finite, got Σc={disturbance.covariance_m2_s}")
    scale = max(abs(sxx), abs(syy), abs(sxy), 1e-300)
    if abs(sxy - syx) > 1e-9 * scale:
        raise InputError(f"disturbance covariance Σc must be symmetric, got {disturbance.covariance_m2_s}")
    if sxx < 0 or syy < 0 or sxx * syy - sxy * sxy < -1e-12 * scale * scale:
        raise InputError(f"disturbance covariance Σc must be positive semi-definite, got {disturbance.covariance_m2_s}")


def _is_real(x: object) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def margin(time_s: float, delta: float, disturbance: Disturbance, method: str = "exact", **options: Any) -> float:
    """Safety margin γ (m): the smallest γ with sup over the ambiguity set of P(‖η‖ > γ) ≤ δ.

    The ambiguity set for accumulated time ``time_s``: zero mean, second moment ⪯ time_s·Σc, support in
    the box of half-widths time_s·r (paper eq. 74–80), or the chosen method's own set.

    Parameters
    ----------
    time_s : float
        Accumulated time T (s).
    delta : float
        Allowed violation probability δ, in (0, 1).
    disturbance : Disturbance
        Wind: mean μ (m/s), intensity Σc (m²/s), support box Λ (m/s).
    method : str
        The model (see :func:`method_names`): ``exact`` (default), ``chebyshev``, ``grid-sdp``,
        ``independent``, ``wasserstein`` or any registered one.
    **options
        That method's options (e.g. ``step_s`` for ``independent``, ``n_grid`` for ``grid-sdp``).

    Returns
    -------
    float
        γ in metres; 0.0 when ``time_s <= 0`` or the wind is calm.

    Raises
    ------
    InputError
        Unknown method or option, δ outside (0, 1), a non-finite time, Σc not symmetric PSD.
    SolverError
        The method returned something that is not a finite, non-negative number.
    """
    info = method_info(method)
    check_margin_inputs(time_s, delta, disturbance)
    if not info.takes_any_option:
        unknown = sorted(set(options) - set(info.options))
        if unknown:
            takes = ", ".join(info.options) if info.options else "no options"
            raise InputError(f"margin method {method!r} has no option {', '.join(map(repr, unknown))}; it takes {takes}")
    if time_s <= 0 or disturbance.is_calm:
        return 0.0
    value = float(info.function(float(time_s), float(delta), disturbance, **options))
    if not (math.isfinite(value) and value >= 0.0):
        raise SolverError(f"margin method {method!r} returned {value!r} for T={time_s:g} s, δ={delta:g}")
    return value
