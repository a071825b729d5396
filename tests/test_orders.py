"""Order requests: validation naming the field, and the order document."""

from __future__ import annotations

import pytest

from service.errors import ValidationError
from service.execution.orders import MAX_QUANTITY, new_order, order_from_types, summary, validate_items


def test_items_are_merged_and_expanded_into_units(catalog):
    req = validate_items([{"type": "apple", "quantity": 2}, {"type": "banana"}, {"type": "apple", "quantity": 1}], catalog)
    assert req == [{"type": "apple", "quantity": 3}, {"type": "banana", "quantity": 1}]
    order = new_order(req, now=10.0)
    assert order["state"] == "queued" and order["created_at"] == 10.0
    assert [it["type"] for it in order["items"]] == ["apple"] * 3 + ["banana"]
    assert [it["index"] for it in order["items"]] == [0, 1, 2, 3]
    assert summary(order) == {"pending": 4, "delivered": 0, "failed": 0, "damaged": 0}


def test_order_from_scene_types(catalog):
    order = order_from_types(["cucumber", "banana", "cucumber"])
    assert order["requested"] == [{"type": "cucumber", "quantity": 2}, {"type": "banana", "quantity": 1}]


@pytest.mark.parametrize(
    "items,field",
    [
        ([], "items"),
        ("apple", "items"),
        ([{"type": "durian", "quantity": 1}], "items[0].type"),
        ([{"type": "apple", "quantity": 0}], "items[0].quantity"),
        ([{"type": "apple", "quantity": -1}], "items[0].quantity"),
        ([{"type": "apple", "quantity": 10**9}], "items[0].quantity"),
        ([{"type": "apple", "quantity": MAX_QUANTITY + 1}], "items[0].quantity"),
        ([{"type": "apple", "quantity": 1.5}], "items[0].quantity"),
        ([{"type": "apple", "quantity": float("nan")}], "items[0].quantity"),
        ([{"type": "apple", "quantity": True}], "items[0].quantity"),
        ([{"type": "apple", "quantity": "2"}], "items[0].quantity"),
        ([{"type": "apple", "quantity": 1}, {"type": 3}], "items[1].type"),
        ([{"type": "apple", "colour": "red"}], "items[0].colour"),
        ([["apple", 1]], "items[0]"),
        ([{"type": t, "quantity": 20} for t in ("apple", "orange", "lemon")], "items"),
    ],
)
def test_bad_items_name_the_field(catalog, items, field):
    with pytest.raises(ValidationError) as exc:
        validate_items(items, catalog)
    assert exc.value.field == field
