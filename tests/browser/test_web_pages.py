"""The web pages in headless Chromium against a real ``graspstrat serve`` process
(simulated cell, reference scene exp3-seed0, a bearer token configured).

Shop: an order of two items of the reference scene (an apple and a mango) followed
live until both are delivered. Object database:
create (after a refused invalid entry, and after asking for the token), edit and
delete an entry. World model: the nodes of the current snapshot drawn, a node's
properties, an operator query's rows and a hostile query's refusal. Cell: state,
frames, heat map and the bin drawing. Every page is photographed at 1280x800 and
420x900 (see tests/doubles/web.py for where).
"""

from __future__ import annotations

import re

import pytest

from tests.doubles.scenes import load_scenario, scenario_path
from tests.doubles.server import ServerProcess, wait_order
from tests.doubles.web import TOKEN, screenshots

pytestmark = [pytest.mark.browser, pytest.mark.integration]

#: Labels not drawn as graph nodes by default (the snapshot itself, catalog entries).
UNDRAWN_LABELS = {"Snapshot", "CatalogEntry"}


def _expect():
    from playwright.sync_api import expect

    return expect


def _load_reference_bin(server: ServerProcess) -> None:
    """Put the module's server back on the reference bin (exp3-seed0) as its cell."""
    with server.client() as c:
        assert c.put("/api/cell/scene", json=load_scenario("exp3-seed0")).status_code == 200


def _latest_snapshot(server: ServerProcess) -> dict:
    """The newest stored world model that holds objects, the one the world page opens
    on (planning the cell first when there is none)."""
    with server.client() as c:
        snaps = [s for s in c.get("/api/world-models").json()["data"] if s["n_objects"] > 0]
        if not snaps:
            assert c.post("/api/plan", json={}).status_code == 200
            snaps = c.get("/api/world-models").json()["data"]
        return c.get(f"/api/world-models/{snaps[0]['id']}").json()


def test_shop_orders_two_items_and_follows_them_until_delivered(new_page, web_server: ServerProcess) -> None:
    expect = _expect()
    page = new_page("/")
    expect(page.locator("#qty-apple")).to_be_visible()
    page.fill("#qty-apple", "1")
    page.click('button[aria-label="One more mango"]')
    expect(page.locator("#order-total")).to_have_text("2 items chosen")
    page.click("#submit-order")

    view = page.locator("#order-view")
    expect(view).to_be_visible()
    order_id = view.get_attribute("data-order-id")
    assert order_id and order_id.startswith("ord")
    expect(page.locator("#order-message")).to_contain_text(order_id)
    # live progress: the stream drives the state to the end
    expect(view).to_have_attribute("data-state", re.compile("^(completed|failed|cancelled)$"), timeout=90_000)
    page.click("text=Event log")
    screenshots(page, "shop")
    assert view.get_attribute("data-state") == "completed", page.locator("#order-view").inner_text()
    rows = page.locator("#order-items tbody tr")
    expect(rows).to_have_count(2)
    for i in range(2):
        expect(rows.nth(i)).to_have_attribute("data-state", "delivered")
    assert sorted(t.strip() for t in rows.locator("td:nth-child(2)").all_inner_texts()) == ["apple", "mango"]
    expect(page.locator("#robot-step")).to_contain_text("finished")
    expect(page.locator(".steps li[aria-current=step]")).to_have_text("done")
    # the event log holds what the stream told, the orders list the order
    expect(page.locator(".event-log li").filter(has_text="delivered")).to_have_count(2)
    expect(page.locator(f'#orders-table tr[data-order-id="{order_id}"]')).to_have_attribute("data-state", "completed")
    # the page told the truth
    with web_server.client() as c:
        order = wait_order(c, order_id, timeout=5)
    assert order["state"] == "completed"
    assert sorted(it["type"] for it in order["items"] if it["state"] == "delivered") == ["apple", "mango"]


def test_shop_refused_order_and_failed_request_states(new_page) -> None:
    expect = _expect()
    page = new_page("/")
    expect(page.locator("#qty-apple")).to_be_visible()
    # keyboard: the skip link comes first, the quantity controls are reached with Tab
    page.keyboard.press("Tab")
    assert page.evaluate("document.activeElement.textContent") == "Skip to content"
    for _ in range(30):
        page.keyboard.press("Tab")
        if page.evaluate("document.activeElement.getAttribute('aria-label')") == "One more apple":
            break
    else:
        pytest.fail("the apple's + button is not reachable with Tab")
    page.keyboard.press("Enter")
    page.keyboard.press("Space")
    expect(page.locator("#qty-apple")).to_have_value("2")
    expect(page.locator("#order-total")).to_have_text("2 items chosen")
    page.click("button[type=reset]")
    expect(page.locator("#qty-apple")).to_have_value("0")
    page.click("#submit-order")
    expect(page.locator("#order-message")).to_contain_text("at least one item")
    page.fill("#qty-apple", "500")
    page.click("#submit-order")
    expect(page.locator("#order-message")).to_contain_text("refused")
    expect(page.locator("#order-message")).to_contain_text("quantity")
    expect(page.locator("#qty-apple")).to_have_attribute("aria-invalid", "true")

    # a failing request shows an error with a retry that works once the service answers
    page.route("**/api/catalog", lambda route: route.fulfill(status=503, json={"detail": "device unavailable: test"}))
    page.reload()
    expect(page.locator("#items .state.error")).to_contain_text("device unavailable")
    page.unroute("**/api/catalog")
    page.click("#items .state.error button")
    expect(page.locator("#qty-apple")).to_be_visible()


def test_catalog_create_refused_edit_delete(new_page, web_server: ServerProcess) -> None:
    expect = _expect()
    page = new_page("/catalog", token=False)
    expect(page.locator("#entry-list")).to_be_visible()
    # the details of the first object are shown from the start
    expect(page.locator("#entry-view")).to_be_visible()

    page.click("#new-entry")
    page.fill("#f-type", "plum")
    page.select_option("#f-shape", "sphere")
    for name, value in (("dimensions[0]", "0.05"), ("dimensions[1]", "0.05"), ("dimensions[2]", "0.048"),
                        ("mass", "0.06"), ("fragility", "1.5"), ("max_force", "12")):
        page.fill(f'[id="f-{name}"]', value)
    page.click("#save-entry")
    # no token in this tab yet: the page asks for it, then sends the entry
    dialog = page.locator("dialog.token-dialog")
    expect(dialog).to_be_visible()
    expect(page.locator("#token-input")).to_be_focused()
    screenshots(page, "token-dialog")
    page.fill("#token-input", TOKEN)
    page.click("dialog.token-dialog button[type=submit]")
    expect(dialog).to_have_count(0)
    expect(page.locator("#token-button")).to_have_text("Token set")
    # the service refuses the fragility and the page says so at the field
    expect(page.locator("#form-message")).to_contain_text("fragility")
    expect(page.locator("#f-fragility")).to_have_attribute("aria-invalid", "true")
    expect(page.locator("#f-fragility-error")).not_to_be_empty()
    with web_server.client() as c:
        assert c.get("/api/catalog/plum").status_code == 404
    screenshots(page, "catalog-refused")

    page.fill("#f-fragility", "0.5")
    expect(page.locator("#f-fragility")).not_to_have_attribute("aria-invalid", "true")
    page.click("#save-entry")
    expect(page.locator("#entry-view")).to_have_attribute("data-type", "plum")
    expect(page.locator("#entry-message")).to_contain_text("added")
    expect(page.locator('#entry-list button[data-type="plum"]')).to_have_attribute("aria-current", "true")
    with web_server.client() as c:
        assert c.get("/api/catalog/plum").json()["fragility"] == 0.5

    page.click("#edit-entry")
    expect(page.locator("#f-type")).to_have_attribute("readonly", "")
    page.fill("#f-mass", "0.075")
    page.check('input[name="grasp_types"][value="wall"]')
    page.click("#save-entry")
    expect(page.locator("#entry-message")).to_contain_text("saved")
    expect(page.locator("#entry-view")).to_contain_text("0.075 kg")
    with web_server.client() as c:
        saved = c.get("/api/catalog/plum").json()
    assert saved["mass"] == 0.075 and sorted(saved["grasp_types"]) == ["top", "wall"]
    screenshots(page, "catalog")

    page.click("#delete-entry")
    page.click("#confirm-delete")
    expect(page.locator("#entry-message")).to_contain_text("deleted")
    expect(page.locator('#entry-list button[data-type="plum"]')).to_have_count(0)
    with web_server.client() as c:
        assert c.get("/api/catalog/plum").status_code == 404


def test_world_model_page_draws_the_current_snapshot(new_page, web_server: ServerProcess) -> None:
    expect = _expect()
    snap = _latest_snapshot(web_server)
    page = new_page("/world")
    expect(page.locator("#world-graph")).to_be_visible()
    assert page.locator("#snapshot-select").input_value() == snap["id"]
    drawn = [n for n in snap["nodes"] if n["label"] not in UNDRAWN_LABELS]
    assert {n["label"] for n in drawn} >= {"Robot", "Object", "Grasp"}
    for n in drawn:
        expect(page.locator(f'#world-graph [data-node-id="{n["id"]}"]')).to_have_count(1)
    assert page.locator("#world-graph [data-node-id]").count() == len(drawn)
    # neighbour references carry their MPV magnitude
    neighbours = [r for r in snap["relations"] if r["type"] == "NEIGHBOUR"]
    aliases = page.locator("#world-graph .graph-node.alias")
    assert aliases.count() == len(neighbours)
    if neighbours:
        first = max(neighbours, key=lambda r: r["properties"]["magnitude"])
        mpv = f'{first["properties"]["magnitude"]:.3f}'
        expect(aliases.filter(has_text=mpv)).not_to_have_count(0)
    # the catalog entries are drawn on request
    page.check("#show-catalog")
    catalog_nodes = [n for n in snap["nodes"] if n["label"] == "CatalogEntry"]
    for n in catalog_nodes:
        expect(page.locator(f'#world-graph [data-node-id="{n["id"]}"]')).to_have_count(1)
    page.uncheck("#show-catalog")

    # a node by keyboard: focus it, Enter shows its properties
    modelled = [n for n in drawn if n["label"] == "Object" and "vision_score" in n["properties"]]
    assert modelled, "the snapshot has no modelled object"
    obj = modelled[0]
    node = page.locator(f'#world-graph [data-node-id="{obj["id"]}"]')
    node.focus()
    page.keyboard.press("Enter")
    detail = page.locator("#node-detail")
    expect(detail).to_have_attribute("data-node-id", obj["id"])
    expect(detail).to_contain_text(obj["properties"]["id"])
    expect(detail).to_contain_text("vision_score")

    # ranked grasps with score parts and stiffness, rejected candidates with reasons
    rows = page.locator("#ranked-table tbody tr")
    expect(rows).to_have_count(len(snap["ranked"]))
    best = snap["ranked"][0]
    expect(rows.first).to_contain_text(best["object_id"])
    expect(rows.first).to_contain_text(best["stiffness"]["level"])
    rows.first.click()
    grasp_node = page.locator("#node-detail")
    expect(grasp_node).to_contain_text(best["grasp_type"])
    expect(page.locator("#world-graph .graph-node.selected")).not_to_have_count(0)
    if snap["rejected"]:
        expect(page.locator("#rejected-table tbody tr")).to_have_count(len(snap["rejected"]))
        expect(page.locator("#rejected-table")).to_contain_text(snap["rejected"][0]["reason"])
    screenshots(page, "world")


def test_operator_query_rows_and_hostile_refusal(new_page, web_server: ServerProcess) -> None:
    expect = _expect()
    snap = _latest_snapshot(web_server)
    objects = sorted(n["properties"]["id"] for n in snap["nodes"] if n["label"] == "Object")
    page = new_page("/world")
    expect(page.locator("#world-graph")).to_be_visible()
    page.fill("#cypher", "MATCH (o:Object) WHERE o.snapshot_id = $snapshot RETURN o.id, o.type ORDER BY o.id")
    page.fill("#params", '{"snapshot": "%s"}' % snap["id"])
    page.click("#run-query")
    table = page.locator("#query-table")
    expect(table.locator("tbody tr")).to_have_count(len(objects))
    expect(table.locator("thead")).to_contain_text("o.id")
    assert table.locator("tbody tr td:first-child").all_inner_texts() == objects

    page.fill("#cypher", "MATCH (n) DETACH DELETE n")
    page.fill("#params", "{}")
    page.click("#run-query")
    refused = page.locator("#query-refused")
    expect(refused).to_be_visible()
    expect(refused).to_contain_text(re.compile("refused", re.I))
    expect(page.locator("#cypher")).to_have_attribute("aria-invalid", "true")
    with web_server.client() as c:
        again = c.get(f"/api/world-models/{snap['id']}").json()
    assert len(again["nodes"]) == len(snap["nodes"])
    screenshots(page, "world-query")


def test_cell_page_shows_state_frames_heat_map_and_bin(new_page, web_server: ServerProcess) -> None:
    expect = _expect()
    with web_server.client() as c:
        cell = c.get("/api/cell").json()
    page = new_page("/cell")
    expect(page.locator("#cell-props")).to_contain_text(cell["scene"])
    for img in page.locator("#frames img").all():
        expect(img).to_be_visible()
        page.wait_for_function("(el) => el.complete && el.naturalWidth > 0", arg=img.element_handle())
    expect(page.locator("#bin-svg")).to_be_visible()
    expect(page.locator("#bin-svg #heat-map")).to_have_count(1)
    expect(page.locator("#heat-status")).to_contain_text("Capability index")
    # plan the cell: the perceived objects are drawn
    page.click("#plan-now")
    expect(page.locator("#finger-status")).to_be_visible(timeout=30_000)
    expect(page.locator("#bin-svg .bin-object")).not_to_have_count(0)
    expect(page.locator("#bin-fill")).to_have_attribute("data-available", re.compile("true|false"))
    # the heat map can be switched off
    page.uncheck("#show-heat")
    expect(page.locator("#bin-svg #heat-map")).to_have_count(0)
    page.check("#show-heat")
    screenshots(page, "cell")


def test_cell_page_loads_a_full_bin_and_draws_the_finger_plan(new_page, web_server: ServerProcess) -> None:
    """The full bin of mangoes (exp2-clutter, paper Fig. 8): the finger planner runs for
    the top grasps; the page draws the initial (red) and planned (green) fingertips."""
    expect = _expect()
    page = new_page("/cell")
    expect(page.locator("#cell-props")).to_be_visible()
    try:
        page.set_input_files("#scene-file", str(scenario_path("exp2-clutter")))
        page.click("#scene-form button[type=submit]")
        expect(page.locator("#scene-message")).to_contain_text("loaded")
        expect(page.locator("#cell-props")).to_contain_text("exp2-clutter")
        page.click("#plan-now")
        plan_tips = page.locator("#finger-plan")
        expect(plan_tips).to_have_count(1, timeout=30_000)
        expect(plan_tips.locator(".tip-initial")).to_have_count(3)
        expect(plan_tips.locator(".tip-planned")).to_have_count(3)
        expect(page.locator("#finger-status")).to_contain_text("Finger plan of #")
        # another grasp of the plan: its own finger plan
        options = page.locator("#entry-select option")
        assert options.count() >= 2
        page.select_option("#entry-select", index=1)
        expect(page.locator("#finger-status")).to_contain_text("#2")
        page.select_option("#entry-select", index=0)
        screenshots(page, "cell-fingers")
    finally:
        _load_reference_bin(web_server)


def test_a_failed_order_is_red_with_plain_reasons(new_page, web_server: ServerProcess) -> None:
    # the reference bin holds no ticket: the planner finds no grasp and the order fails
    expect = _expect()
    with web_server.client() as c:
        r = c.post("/api/orders", json={"items": [{"type": "ticket", "quantity": 1}]})
        assert r.status_code == 201, r.text
        order = wait_order(c, r.json()["id"], timeout=120)
    assert order["state"] == "failed" and order["items"][0]["reason"] == "no feasible grasp for the remaining items"
    page = new_page(f"/#order={order['id']}")
    view = page.locator("#order-view")
    expect(view).to_have_attribute("data-state", "failed", timeout=30_000)
    sentence = "The robot found no way to grasp it in the bin (it may not be there)."
    row = page.locator("#order-items tbody tr").first
    expect(row).to_have_class(re.compile(r"\bfailed\b"))
    expect(row.locator("td.reason")).to_have_text(sentence)
    expect(page.locator(".order-reason")).to_have_text(sentence)
    # the last step is red, not green; the item row is drawn in the failure colour
    last = page.locator(".steps li").last
    expect(last).to_have_class(re.compile(r"\bfailed\b"))
    # it never grasped: the grasp and delivery steps are not drawn as done
    for step in ("execute", "deliver"):
        expect(page.locator(".steps li", has_text=step)).not_to_have_class(re.compile(r"\bdone\b"))
    expect(page.locator(".steps li", has_text="plan")).to_have_class(re.compile(r"\bdone\b"))
    colours = page.evaluate("""() => {
        const s = (q) => getComputedStyle(document.querySelector(q)).backgroundColor;
        return [s('.steps li:last-child'), s('#order-items tbody tr.failed'), s('.badge.state-failed')];
    }""")
    assert colours[0] == colours[1] == colours[2], colours
    screenshots(page, "shop-failed")


def test_world_page_skips_an_empty_newest_snapshot_and_labels_are_readable(new_page, web_server: ServerProcess) -> None:
    expect = _expect()
    full = _latest_snapshot(web_server)
    with web_server.client() as c:
        empty_bin = {**load_scenario("exp1-top"), "objects": [], "constraints": [], "order": []}
        assert c.post("/api/plan", json={"scene": empty_bin}).status_code == 200
        newest = c.get("/api/world-models").json()["data"][0]
    assert newest["n_objects"] == 0 and newest["id"] != full["id"]
    page = new_page("/world")
    expect(page.locator("#world-graph")).to_be_visible()
    assert page.locator("#snapshot-select").input_value() == full["id"]
    # every caption drawn at 12 px or more on screen (font size × the graph's zoom)
    sizes = page.eval_on_selector_all(
        "#world-graph .graph-node text",
        "els => els.map(t => parseFloat(getComputedStyle(t).fontSize) * t.ownerSVGElement.getBoundingClientRect().width / t.ownerSVGElement.viewBox.baseVal.width)",
    )
    assert sizes and min(sizes) >= 12.0 - 1e-6
    screenshots(page, "world-labels")


def test_shop_offers_what_the_bin_holds_and_disables_the_rest(new_page, web_server: ServerProcess) -> None:
    expect = _expect()
    with web_server.client() as c:
        assert c.put("/api/cell/scene", json=load_scenario("exp1-edge")).status_code == 200
        counts = c.get("/api/cell").json()["perceived"]["counts"]
        catalog = [e["type"] for e in c.get("/api/catalog").json()["data"]]
    try:
        assert counts and set(counts) < set(catalog)
        page = new_page("/")
        for t in catalog:
            card = page.locator(f'.item-card[data-type="{t}"]')
            if t in counts:
                expect(card.locator(".stock")).to_have_text(f"{counts[t]} in the bin")
                expect(page.locator(f"#qty-{t}")).to_be_enabled()
            else:
                expect(card).to_have_class(re.compile(r"\babsent\b"))
                expect(card.locator(".stock")).to_have_text("none in the bin now")
                expect(page.locator(f"#qty-{t}")).to_be_disabled()
                expect(card.locator(f'button[aria-label="One more {t}"]')).to_be_disabled()
        screenshots(page, "shop-stock")
    finally:
        _load_reference_bin(web_server)


def test_cell_page_draws_every_perceived_object(new_page, web_server: ServerProcess) -> None:
    expect = _expect()
    _load_reference_bin(web_server)
    with web_server.client() as c:
        perceived = c.get("/api/cell").json()["perceived"]["objects"]
    # the camera may miss an object now and then (structured-light model); most are seen
    assert len(perceived) >= len(load_scenario("exp3-seed0")["objects"]) - 2
    page = new_page("/cell")
    expect(page.locator("#cell-props")).to_be_visible()
    drawn = page.locator("#bin-view .bin-object")
    expect(drawn).to_have_count(len(perceived))
    screenshots(page, "cell-objects")
    assert sorted(drawn.evaluate_all("els => els.map(e => e.dataset.objectId)")) == sorted(o["id"] for o in perceived)
    # the rule-based cell records no picture strip of its attempts
    expect(page.locator('#frames img[src^="/api/cell/strip.png"]')).to_have_count(0)
    expect(page.locator("#frames figure")).to_have_count(2)
    expect(page.locator("#frames")).not_to_contain_text("null")
