"""Argument checks of the finger position planner (:mod:`service.planning.fingers.checks`),
its trigger and its config: where each bound lies (inclusive or not), what passes
through, and an error that names the field, the bound and the value refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.errors import ValidationError
from service.planning.fingers.checks import at_least, finite, fraction, integer_in, is_integer, positive, xy
from service.planning.fingers.config import FingerPlannerConfig
from service.planning.fingers.trigger import should_invoke


def _refused(fn, *args, **kw) -> ValidationError:
    with pytest.raises(ValidationError) as e:
        fn(*args, **kw)
    return e.value


@pytest.mark.parametrize("v", [3, 2.5, -1e9, np.float32(0.25), np.int64(7), np.float64(-0.0)])
def test_finite_takes_numbers_as_floats(v):
    f = finite("x", v)
    assert type(f) is float and f == float(v)


@pytest.mark.parametrize("v", [True, False, "1.0", None, [1.0], math.nan, math.inf, -math.inf, np.float64("nan")])
def test_finite_refuses_bools_non_numbers_and_non_finite_values(v):
    e = _refused(finite, "depth.x", v)
    assert e.field == "depth.x"
    assert e.message == f"must be a finite number, got {v!r}"


def test_positive_refuses_zero_and_below_and_names_the_value():
    assert positive("w", 1e-12) == 1e-12
    assert type(positive("w", 2)) is float
    for v in (0.0, -0.5):
        e = _refused(positive, "w", v)
        assert e.field == "w" and e.message == f"must be > 0, got {v!r}"
    assert _refused(positive, "w", math.nan).message.startswith("must be a finite number")


def test_at_least_takes_its_bound_and_refuses_below_it():
    assert at_least("h", 0.0, 0.0) == 0.0
    assert at_least("h", 1.5, 1.5) == 1.5
    assert type(at_least("h", 3, 1.0)) is float
    e = _refused(at_least, "h", 1.4999, 1.5)
    assert e.field == "h" and e.message == "must be >= 1.5, got 1.4999"
    assert _refused(at_least, "h", True, 0.0).message.startswith("must be a finite number")


def test_fraction_is_the_half_open_interval_zero_to_one():
    assert fraction("f", 1.0) == 1.0
    assert fraction("f", 1e-9) == 1e-9
    assert type(fraction("f", 1)) is float
    for v in (0.0, -0.1, 1.0000001, 2):
        e = _refused(fraction, "f", v)
        assert e.field == "f" and e.message == f"must lie in (0, 1], got {v!r}"


def test_is_integer_takes_python_and_numpy_ints_only():
    assert is_integer(3) and is_integer(np.int32(-2)) and is_integer(0)
    assert not is_integer(True) and not is_integer(np.bool_(True))
    assert not is_integer(3.0) and not is_integer("3") and not is_integer(None)


def test_integer_in_is_inclusive_at_both_ends():
    assert integer_in("k", 0, 0, 15) == 0
    assert integer_in("k", 15, 0, 15) == 15
    assert type(integer_in("k", np.int64(4), 0, 15)) is int
    for v in (-1, 16, 3.0, True):
        e = _refused(integer_in, "k", v, 0, 15)
        assert e.field == "k" and e.message == f"must be an integer in [0, 15], got {v!r}"


def test_xy_takes_pairs_and_names_the_coordinate_refused():
    assert xy("p", (1, 2.5)) == (1.0, 2.5)
    assert xy("p", np.array([0.1, -0.2])) == (0.1, -0.2)
    for v in (3.0, (1.0,), (1.0, 2.0, 3.0), None):
        e = _refused(xy, "p", v)
        assert e.field == "p" and e.message == f"must be (x, y), got {v!r}"
    assert _refused(xy, "p", (math.nan, 0.0)).field == "p[0]"
    assert _refused(xy, "p", (0.0, math.inf)).field == "p[1]"


# ------------------------------------------------------------------ the trigger


def test_the_trigger_takes_the_ends_of_every_range():
    assert should_invoke(1.0, 0.0, 0.13)  # a full bin
    assert not should_invoke(0.0, 0.0, 0.13)
    assert should_invoke(0.5, 0.0, 0.13, fill_threshold=0.5)  # at the fill threshold
    assert should_invoke(1.0, 0.0, 0.13, fill_threshold=1.0)
    assert not should_invoke(0.4, 0.0, 0.13, fill_threshold=0.5)
    assert should_invoke(0.0, 2.0, 1.0, mpv_fraction=1.5)  # 2 > 1.5 * 1
    assert not should_invoke(0.0, 1.5, 1.0, mpv_fraction=1.5)


@pytest.mark.parametrize("args, kw, field, message", [
    ((-0.01, 0.0, 0.13), {}, "bin_fill", "must lie in [0, 1], got -0.01"),
    ((1.01, 0.0, 0.13), {}, "bin_fill", "must lie in [0, 1], got 1.01"),
    ((0.5, -1e-9, 0.13), {}, "max_neighbour_mpv", "must be >= 0, got -1e-09"),
    ((0.5, 0.0, 0.0), {}, "hir_length", "must be > 0, got 0.0"),
    ((0.5, 0.0, -0.1), {}, "hir_length", "must be > 0, got -0.1"),
    ((0.5, 0.0, 0.13), {"fill_threshold": 0.0}, "fill_threshold", "must lie in (0, 1], got 0.0"),
    ((0.5, 0.0, 0.13), {"fill_threshold": 1.5}, "fill_threshold", "must lie in (0, 1], got 1.5"),
    ((0.5, 0.0, 0.13), {"mpv_fraction": 0.0}, "mpv_fraction", "must be > 0, got 0.0"),
    ((0.5, 0.0, 0.13), {"mpv_fraction": math.nan}, "mpv_fraction", "must be a finite number, got nan"),
    ((0.5, 0.0, True), {}, "hir_length", "must be a finite number, got True"),
    ((0.5, "0", 0.13), {}, "max_neighbour_mpv", "must be a finite number, got '0'"),
])
def test_the_trigger_refuses_values_out_of_range_naming_them(args, kw, field, message):
    e = _refused(should_invoke, *args, **kw)
    assert (e.field, e.message) == (field, message)


def test_the_trigger_takes_zero_neighbour_mpv_and_a_zero_bin_fill():
    assert should_invoke(0.0, 0.0, 0.13, fill_threshold=1e-9) is False
    assert should_invoke(0.0, 1e-9, 0.13, mpv_fraction=1e-9) is True


# ------------------------------------------------------------------ the config


def test_config_bounds_that_are_allowed():
    c = FingerPlannerConfig(bbox_expand_widths=0.0, search_margin_widths=0.0, min_free_height=0.0,
                            fingertip_height=0.0, segment_fraction=1.0, free_fraction=1.0, noise_kernel_px=15,
                            opening_steps=10, opening_step_deg=5.9, rotation_limit=0, elongated_limit_deg=90,
                            ellipsoid_round_ratio=1.0)
    assert c.openings_deg == tuple(5.9 * i for i in range(11))
    assert FingerPlannerConfig(noise_kernel_px=0, opening_steps=0, elongated_limit_deg=0).openings_deg == (0.0,)
    assert FingerPlannerConfig(rotation_limit=None).rotation_limit is None
    assert FingerPlannerConfig(rotation_limit=np.int64(12)).rotation_limit == 12


@pytest.mark.parametrize("over, field, message", [
    ({"bbox_expand_widths": -0.1}, "bbox_expand_widths", "must be >= 0, got -0.1"),
    ({"search_margin_widths": -1.0}, "search_margin_widths", "must be >= 0, got -1.0"),
    ({"opening_step_deg": -2.0}, "opening_step_deg", "must be >= 0, got -2.0"),
    ({"fingertip_height": -0.01}, "fingertip_height", "must be >= 0, got -0.01"),
    ({"free_fraction": 1.2}, "free_fraction", "must lie in (0, 1], got 1.2"),
    ({"noise_kernel_px": 16}, "noise_kernel_px", "must be an integer in [0, 15], got 16"),
    ({"opening_steps": 11}, "opening_steps", "must be an integer in [0, 10], got 11"),
    ({"opening_step_deg": 6.0, "opening_steps": 10}, "opening_step_deg",
     "the total metacarpal opening must stay below 60 deg"),
    ({"rotation_limit": "any"}, "rotation_limit", "must be 'auto', None or an integer >= 0, got 'any'"),
    ({"rotation_limit": -1}, "rotation_limit", "must be 'auto', None or an integer >= 0, got -1"),
    ({"rotation_limit": True}, "rotation_limit", "must be 'auto', None or an integer >= 0, got True"),
    ({"elongated_limit_deg": -1}, "elongated_limit_deg", "must be an integer in [0, 90], got -1"),
    ({"ellipsoid_round_ratio": 0.99}, "ellipsoid_round_ratio", "must be >= 1, got 0.99"),
])
def test_config_refuses_fields_out_of_range_naming_them(over, field, message):
    e = _refused(FingerPlannerConfig, **over)
    assert (e.field, e.message) == (field, message)
