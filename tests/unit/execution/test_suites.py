"""Benchmark suites and the evaluation's report fields."""

from __future__ import annotations

import pytest

from service.domain.scene import load_scene
from service.errors import ValidationError
from service.execution.evaluate import EpisodeConfig, aggregate
from service.execution.suites import GROCERY_TYPES, SUITE_NAMES, suite_bin
from service.scenegen import floor_coverage


@pytest.mark.parametrize("suite", SUITE_NAMES)
def test_same_seed_same_bin_and_a_valid_order(suite, catalog):
    a, b = suite_bin(suite, 3, catalog), suite_bin(suite, 3, catalog)
    assert a == b
    assert a != suite_bin(suite, 4, catalog)
    assert len(a["objects"]) == 12 and len(a["order"]) == 5
    scene = load_scene(a, catalog)
    types = [o.type for o in scene.objects]
    for t in a["order"]:
        assert t in types


def test_groceries_hold_only_fruit_and_vegetables_packed_against_each_other(catalog):
    for seed in range(3):
        doc = suite_bin("groceries", seed, catalog)
        assert {o["type"] for o in doc["objects"]} <= set(GROCERY_TYPES)
        assert 0.25 < floor_coverage(doc, catalog) < 0.6


def test_exp3_is_the_paper_bin(catalog):
    doc = suite_bin("exp3", 0, catalog)
    assert 0.55 <= floor_coverage(doc, catalog) <= 0.60 + 1e-9


def test_unknown_suite_is_refused(catalog):
    with pytest.raises(ValidationError, match="suite"):
        suite_bin("pantry", 0, catalog)


def test_aggregate_reports_failures_by_reason_and_deliveries_by_type():
    eps = [
        {"suite": "groceries", "ordered": 2, "delivered": 1, "completed": False, "damaged": 0, "attempts": 3, "cycle_time_s": 1.0,
         "planning_ms_per_iteration": 5.0, "compute_s": 1.0, "outcomes": ["finger_blocked", "missed", "delivered"],
         "items": [{"type": "apple", "state": "delivered", "attempts": 1}, {"type": "book", "state": "failed", "attempts": 0}],
         "never_attempted": 1},
        {"suite": "groceries", "ordered": 1, "delivered": 1, "completed": True, "damaged": 0, "attempts": 1, "cycle_time_s": 1.0,
         "planning_ms_per_iteration": 5.0, "compute_s": 1.0, "outcomes": ["delivered"],
         "items": [{"type": "apple", "state": "delivered", "attempts": 1}], "never_attempted": 0},
    ]
    r = aggregate(eps, EpisodeConfig())
    assert r["suite"] == "groceries"
    assert r["success_rate"] == pytest.approx(2 / 3)
    assert r["orders_completed"] == 1
    assert r["attempts_per_delivered_item"] == pytest.approx(2.0)
    assert r["failures_by_reason"] == {"finger_blocked": 1, "missed": 1, "never_attempted": 1}
    assert r["delivered_by_type"] == {"apple": {"ordered": 2, "delivered": 2}, "book": {"ordered": 1, "delivered": 0}}


def test_aggregate_reports_the_median_and_the_slowest_planning_iteration():
    base = {"suite": "exp3", "ordered": 1, "delivered": 1, "completed": True, "damaged": 0, "cycle_time_s": 1.0,
            "compute_s": 1.0, "items": [], "never_attempted": 0}
    eps = [
        {**base, "attempts": 3, "outcomes": ["missed", "missed", "delivered"], "plan_ms": [250.0, 20.0, 22.0],
         "planning_ms_per_iteration": 97.3},
        {**base, "attempts": 2, "outcomes": ["missed", "delivered"], "plan_ms": [18.0, 24.0], "planning_ms_per_iteration": 21.0},
        {**base, "attempts": 1, "outcomes": ["delivered"], "planning_ms_per_iteration": 30.0},  # a record without the list
    ]
    r = aggregate(eps, EpisodeConfig())
    assert r["planning_ms_p50"] == 22.0  # of the five iterations listed: 18, 20, 22, 24, 250
    assert r["planning_ms_max"] == 250.0
    assert r["planning_ms_per_iteration"] == pytest.approx((97.3 + 21.0 + 30.0) / 3)
