"""A non-finite or non-numeric argument of the finger planner's checks and trigger is
refused with an error that names that argument (the field), not another."""

from __future__ import annotations

import math

import pytest

from service.errors import ValidationError
from service.planning.fingers.checks import fraction, positive
from service.planning.fingers.trigger import should_invoke


@pytest.mark.parametrize("check", [positive, fraction])
@pytest.mark.parametrize("v", [math.nan, math.inf, "0.5", True])
def test_the_checks_name_the_field_of_a_non_finite_value(check, v):
    with pytest.raises(ValidationError) as e:
        check("finger_width", v)
    assert e.value.field == "finger_width"
    assert e.value.message == f"must be a finite number, got {v!r}"


@pytest.mark.parametrize("field, args, kw", [
    ("bin_fill", (math.nan, 0.0, 0.13), {}),
    ("bin_fill", (None, 0.0, 0.13), {}),
    ("max_neighbour_mpv", (0.5, math.nan, 0.13), {}),
    ("hir_length", (0.5, 0.0, math.inf), {}),
    ("fill_threshold", (0.5, 0.0, 0.13), {"fill_threshold": math.nan}),
    ("fill_threshold", (0.5, 0.0, 0.13), {"fill_threshold": "0.8"}),
    ("mpv_fraction", (0.5, 0.0, 0.13), {"mpv_fraction": -math.inf}),
])
def test_the_trigger_names_the_argument_that_is_not_a_finite_number(field, args, kw):
    with pytest.raises(ValidationError) as e:
        should_invoke(*args, **kw)
    assert e.value.field == field
    assert e.value.message.startswith("must be a finite number")
