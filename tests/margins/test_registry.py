"""The method registry is open: a model registered under a new name is used everywhere by that name."""

from __future__ import annotations

import pytest

from gcs_planner.errors import ConflictError, InputError
from gcs_planner.margins import METHODS, MarginTable, margin, method_names, register_method
from gcs_planner.margins.exact import exact_margin


def _padded(time_s, delta, disturbance, *, pad_m: float = 1.0):
    """The exact margin plus a fixed pad."""
    return exact_margin(time_s, delta, disturbance) + pad_m


@pytest.fixture
def padded():
    register_method("padded-test", _padded)
    yield "padded-test"
    METHODS.pop("padded-test", None)


def test_a_registered_method_is_called_with_its_options(padded, set3):
    assert margin(100.0, 0.1, set3, padded) == pytest.approx(margin(100.0, 0.1, set3) + 1.0)
    assert margin(100.0, 0.1, set3, padded, pad_m=3.0) == pytest.approx(margin(100.0, 0.1, set3) + 3.0)
    assert MarginTable.build(set3, deltas=(0.1,), times_s=[50], method=padded)(50, 0.1) == pytest.approx(
        margin(50.0, 0.1, set3) + 1.0
    )
    assert METHODS[padded].options == ("pad_m",)
    assert METHODS[padded].summary == "The exact margin plus a fixed pad."


def test_registered_methods_get_the_shared_input_checks(padded, set3):
    with pytest.raises(InputError, match="strictly between 0 and 1"):
        margin(10.0, 2.0, set3, padded)
    with pytest.raises(InputError, match="no option 'n_grid'; it takes pad_m"):
        margin(10.0, 0.1, set3, padded, n_grid=3)


def test_a_taken_name_is_refused(padded):
    with pytest.raises(ConflictError, match="already registered"):
        register_method(padded, exact_margin)
    register_method(padded, _padded)  # the same function again (a re-import) is fine


def test_methods_are_found_by_module_name():
    names = method_names()
    assert {"exact", "chebyshev", "grid-sdp"} <= set(names)
    assert "table" not in names


def test_unknown_method_lists_the_known_ones(set3):
    with pytest.raises(InputError, match=r"unknown margin method 'bogus'; known methods: .*exact.*grid-sdp"):
        margin(10.0, 0.1, set3, "bogus")
