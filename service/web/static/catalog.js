// Object database page: list, view, create, edit and delete catalog entries. The
// service validates every entry; its messages are shown next to the field they name.

import { api, ApiError, listOf } from "./api.js";
import { announce, clear, el, emptyBox, errorMessage, fmt, initPage, loadInto, svgEl, typeColour } from "./ui.js";

const SHAPES = ["sphere", "ellipsoid", "cylinder", "box"];
const GRASP_TYPES = ["top", "wall", "edge"];
const GRASP_TEXT = { top: "top grasp", wall: "wall grasp (slide to a wall)", edge: "edge grasp (slide to a table edge)" };

const listBox = document.getElementById("entries");
const detail = document.getElementById("detail-body");
const detailHeading = document.getElementById("detail-h");

let entries = [];
let selected = null;

// ------------------------------------------------------------------ list
function renderList() {
  if (!entries.length) return emptyBox("No objects in the catalog yet.");
  return el(
    "ul",
    { class: "entry-list", id: "entry-list" },
    entries.map((e) =>
      el(
        "li",
        {},
        el(
          "button",
          {
            type: "button",
            dataset: { type: e.type },
            "aria-current": selected === e.type ? "true" : "false",
            onclick: () => select(e.type, { reveal: true }),
          },
          el("span", { class: "swatch", style: `background:${typeColour(e.type)}`, "aria-hidden": "true" }),
          el("span", { class: "t" }, e.type),
          el("span", { class: "s" }, e.shape),
        ),
      ),
    ),
  );
}

async function loadList() {
  await loadInto(
    listBox,
    async () => {
      entries = listOf(await api("/api/catalog")).sort((a, b) => a.type.localeCompare(b.type));
      return entries;
    },
    renderList,
    { loadingText: "Loading the catalog…" },
  );
}

function refreshListSelection() {
  for (const b of listBox.querySelectorAll("button[data-type]")) b.setAttribute("aria-current", b.dataset.type === selected ? "true" : "false");
}

// ------------------------------------------------------------------ view
function figure(entry) {
  // Top view (x right, y up) and side view (x right, z up) of the shape primitive, to scale.
  const [L, W, H] = entry.dimensions.map(Number);
  const maxDim = Math.max(L, W, H, 1e-3);
  const box = 120;
  const s = (box - 30) / maxDim;
  const colour = typeColour(entry.type);
  const view = (a, b, title, round) => {
    const w = a * s;
    const h = b * s;
    const cx = box / 2;
    const cy = box / 2 - 6;
    const shape = round
      ? svgEl("ellipse", { cx, cy, rx: w / 2, ry: h / 2, fill: colour, "fill-opacity": 0.75, stroke: "#333" })
      : svgEl("rect", { x: cx - w / 2, y: cy - h / 2, width: w, height: h, fill: colour, "fill-opacity": 0.75, stroke: "#333", rx: 2 });
    return svgEl(
      "svg",
      { width: box, height: box, viewBox: `0 0 ${box} ${box}`, role: "img", "aria-label": `${title} of ${entry.type}` },
      shape,
      svgEl("text", { x: box / 2, y: box - 6, "text-anchor": "middle", "font-size": 10, fill: "#5d6678" }, title),
    );
  };
  const roundTop = entry.shape !== "box";
  const roundSide = entry.shape === "sphere" || entry.shape === "ellipsoid" || entry.shape === "cylinder";
  return el(
    "div",
    { class: "object-figure" },
    view(L, W, "top view (x, y)", roundTop && entry.shape !== "cylinder"),
    view(L, H, "side view (x, z)", roundSide && entry.shape !== "cylinder"),
    entry.shape === "cylinder" ? el("p", { class: "muted small-text" }, "Cylinder lying with its axis along x.") : null,
  );
}

function viewEntry(entry) {
  const [L, W, H] = entry.dimensions;
  const props = [
    ["Type", entry.type],
    ["Shape primitive", entry.shape],
    ["Dimensions (L × W × H)", `${fmt(L, 3)} × ${fmt(W, 3)} × ${fmt(H, 3)} m`],
    ["Mass", `${fmt(entry.mass, 3)} kg`],
    ["Fragility", `${fmt(entry.fragility, 2)} (0 robust … 1 fragile)`],
    ["Maximum force", `${fmt(entry.max_force, 1)} N`],
  ];
  const deleteArea = el("div", { class: "row", id: "delete-area" });
  const showDelete = () => {
    deleteArea.replaceChildren(
      el("button", { type: "button", class: "danger", id: "delete-entry", onclick: askDelete }, "Delete"),
    );
  };
  const askDelete = () => {
    deleteArea.replaceChildren(
      el("span", {}, `Delete ${entry.type} from the catalog?`),
      el("button", { type: "button", class: "danger", id: "confirm-delete", onclick: () => doDelete(entry.type, deleteArea) }, "Yes, delete"),
      el("button", { type: "button", id: "cancel-delete", onclick: () => { showDelete(); deleteArea.querySelector("button").focus(); } }, "Keep it"),
    );
    deleteArea.querySelector("#confirm-delete").focus();
  };
  showDelete();
  detailHeading.textContent = `Details: ${entry.type}`;
  detail.replaceChildren(
    el(
      "div",
      { id: "entry-view", dataset: { type: entry.type } },
      figure(entry),
      el("dl", { class: "props" }, props.flatMap(([k, v]) => [el("dt", {}, k), el("dd", {}, v)])),
      el("h3", {}, "Grasp types"),
      el("div", { class: "chips" }, (entry.grasp_types || []).map((g) => el("span", { class: "chip" }, GRASP_TEXT[g] || g))),
      el("p", { id: "entry-message", class: "form-message", "aria-live": "polite" }),
      el(
        "div",
        { class: "row", style: "margin-top:0.8rem" },
        el("button", { type: "button", class: "primary", id: "edit-entry", onclick: () => editEntry(entry) }, "Edit"),
        deleteArea,
      ),
    ),
  );
}

async function doDelete(type, area) {
  const msg = document.getElementById("entry-message");
  area.querySelectorAll("button").forEach((b) => (b.disabled = true));
  msg.className = "form-message";
  msg.textContent = `Deleting ${type}…`;
  try {
    await api(`/api/catalog/${encodeURIComponent(type)}`, { method: "DELETE" });
    announce(`${type} deleted`);
    selected = null;
    history.replaceState(null, "", location.pathname);
    await loadList();
    detailHeading.textContent = "Details";
    detail.replaceChildren(el("p", { class: "form-message ok", id: "entry-message" }, `${type} was deleted from the catalog.`));
  } catch (err) {
    msg.className = "form-message error";
    msg.setAttribute("role", "alert");
    msg.textContent = `Not deleted: ${errorMessage(err)}`;
    area.querySelectorAll("button").forEach((b) => (b.disabled = false));
  }
}

async function select(type, { reveal = false } = {}) {
  selected = type;
  refreshListSelection();
  history.replaceState(null, "", `#${encodeURIComponent(type)}`);
  // on a narrow window the details are below the list: bring them into view
  if (reveal && matchMedia("(max-width: 960px)").matches) document.getElementById("detail").scrollIntoView({ block: "start" });
  await loadInto(detail, () => api(`/api/catalog/${encodeURIComponent(type)}`), (entry) => {
    viewEntry(entry);
    return null;
  });
}

// ------------------------------------------------------------------ form
function numberField(name, label, value, { step = "any", hint } = {}) {
  const id = `f-${name}`;
  return el(
    "div",
    { class: "field" },
    el("label", { for: id }, label),
    el("input", { id, name, type: "number", step, value: value ?? "", inputmode: "decimal", "aria-describedby": `${id}-error${hint ? ` ${id}-hint` : ""}` }),
    hint ? el("span", { class: "hint", id: `${id}-hint` }, hint) : null,
    el("span", { class: "field-error", id: `${id}-error` }),
  );
}

function entryForm(entry, mode) {
  const isNew = mode === "create";
  const e = entry || { type: "", shape: "sphere", dimensions: ["", "", ""], mass: "", fragility: "", max_force: "", grasp_types: ["top"] };
  const form = el("form", { id: "entry-form", novalidate: true, class: "stack", dataset: { mode } });
  form.append(
    el("p", { id: "form-message", class: "form-message", "aria-live": "assertive" }),
    el(
      "div",
      { class: "form-grid" },
      el(
        "div",
        { class: "field" },
        el("label", { for: "f-type" }, "Type"),
        el("input", {
          id: "f-type",
          name: "type",
          type: "text",
          value: e.type,
          readonly: !isNew,
          autocomplete: "off",
          "aria-describedby": "f-type-error f-type-hint",
        }),
        el("span", { class: "hint", id: "f-type-hint" }, isNew ? "lower case, e.g. plum" : "the type cannot be renamed"),
        el("span", { class: "field-error", id: "f-type-error" }),
      ),
      el(
        "div",
        { class: "field" },
        el("label", { for: "f-shape" }, "Shape primitive"),
        el(
          "select",
          { id: "f-shape", name: "shape", "aria-describedby": "f-shape-error" },
          SHAPES.map((s) => el("option", { value: s, selected: s === e.shape }, s)),
        ),
        el("span", { class: "field-error", id: "f-shape-error" }),
      ),
      numberField("dimensions[0]", "Length x (m)", e.dimensions[0], { hint: "major axis" }),
      numberField("dimensions[1]", "Width y (m)", e.dimensions[1]),
      numberField("dimensions[2]", "Height z (m)", e.dimensions[2]),
      numberField("mass", "Mass (kg)", e.mass),
      numberField("fragility", "Fragility (0–1)", e.fragility, { hint: "higher is more fragile" }),
      numberField("max_force", "Maximum force (N)", e.max_force, { hint: "largest squeeze without damage" }),
    ),
    el(
      "fieldset",
      { id: "f-grasp_types", "aria-describedby": "f-grasp_types-error" },
      el("legend", {}, "Grasp types"),
      GRASP_TYPES.map((g) =>
        el(
          "label",
          { class: "check" },
          el("input", { type: "checkbox", name: "grasp_types", value: g, checked: (e.grasp_types || []).includes(g) }),
          GRASP_TEXT[g],
        ),
      ),
      el("div", { class: "field-error", id: "f-grasp_types-error" }),
    ),
    el(
      "div",
      { class: "row" },
      el("button", { type: "submit", class: "primary", id: "save-entry" }, isNew ? "Create" : "Save changes"),
      el("button", { type: "button", id: "cancel-edit", onclick: () => (selected ? select(selected) : showWelcome()) }, "Cancel"),
    ),
  );
  form.addEventListener("submit", (ev) => {
    ev.preventDefault();
    save(form, mode, e.type);
  });
  form.addEventListener("input", (ev) => {
    const target = ev.target.closest("[name]");
    if (target) clearFieldError(form, target.name);
  });
  return form;
}

function readNumber(form, name) {
  const raw = form.elements.namedItem(name).value.trim();
  if (raw === "") return null;
  const n = Number(raw);
  return Number.isFinite(n) ? n : raw;
}

function readForm(form) {
  return {
    type: form.elements.namedItem("type").value.trim(),
    shape: form.elements.namedItem("shape").value,
    dimensions: [0, 1, 2].map((i) => readNumber(form, `dimensions[${i}]`)),
    mass: readNumber(form, "mass"),
    fragility: readNumber(form, "fragility"),
    max_force: readNumber(form, "max_force"),
    grasp_types: [...form.querySelectorAll('input[name="grasp_types"]:checked')].map((c) => c.value),
  };
}

function fieldElementId(field) {
  if (!field) return null;
  const f = String(field).replace(/^body\.?/, "");
  const m = /^(dimensions)(?:\[(\d)\])?/.exec(f);
  if (m) return `f-dimensions[${m[2] ?? 0}]`;
  const base = f.split(/[.[]/)[0];
  return ["type", "shape", "mass", "fragility", "max_force", "grasp_types"].includes(base) ? `f-${base}` : null;
}

function clearFieldError(form, name) {
  const id = name === "grasp_types" ? "f-grasp_types" : `f-${name}`;
  const node = document.getElementById(id);
  if (node) node.removeAttribute("aria-invalid");
  const err = document.getElementById(`${id}-error`);
  if (err) err.textContent = "";
}

function showErrors(form, err) {
  const msg = form.querySelector("#form-message");
  msg.className = "form-message error";
  msg.setAttribute("role", "alert");
  msg.textContent = `Not saved: ${errorMessage(err)}`;
  const problems = [];
  if (err instanceof ApiError) {
    const list = err.body && Array.isArray(err.body.errors) ? err.body.errors : [];
    for (const p of list) problems.push({ field: p.field, message: p.message });
    if (!problems.length && err.field) problems.push({ field: err.field, message: err.detail });
  }
  let first = null;
  for (const p of problems) {
    const id = fieldElementId(p.field);
    if (!id) continue;
    const node = document.getElementById(id);
    const out = document.getElementById(`${id}-error`);
    if (node) node.setAttribute("aria-invalid", "true");
    const prefix = `${p.field}: `;
    if (out && !out.textContent) out.textContent = String(p.message).startsWith(prefix) ? String(p.message).slice(prefix.length) : p.message;
    if (!first && node) first = node;
  }
  const focusTarget = first && first.tagName === "FIELDSET" ? first.querySelector("input") : first;
  (focusTarget || msg).focus?.();
}

async function save(form, mode, originalType) {
  for (const n of form.querySelectorAll("[aria-invalid]")) n.removeAttribute("aria-invalid");
  for (const n of form.querySelectorAll(".field-error")) n.textContent = "";
  const msg = form.querySelector("#form-message");
  msg.className = "form-message";
  msg.removeAttribute("role");
  msg.textContent = "Saving…";
  const body = readForm(form);
  const button = form.querySelector("#save-entry");
  button.disabled = true;
  try {
    let saved;
    if (mode === "create") saved = await api("/api/catalog", { method: "POST", body });
    else saved = await api(`/api/catalog/${encodeURIComponent(originalType)}`, { method: "PUT", body });
    const type = saved?.type || body.type || originalType;
    announce(mode === "create" ? `${type} created` : `${type} saved`);
    selected = type;
    await loadList();
    refreshListSelection();
    await select(type);
    const note = document.getElementById("entry-message");
    if (note) {
      note.className = "form-message ok";
      note.textContent = mode === "create" ? `${type} was added to the catalog.` : `Changes to ${type} were saved.`;
    }
  } catch (err) {
    msg.textContent = "";
    showErrors(form, err);
  } finally {
    button.disabled = false;
  }
}

function editEntry(entry) {
  detailHeading.textContent = `Edit: ${entry.type}`;
  detail.replaceChildren(entryForm(entry, "edit"));
  document.getElementById("f-shape").focus();
}

function newEntry() {
  selected = null;
  refreshListSelection();
  history.replaceState(null, "", location.pathname);
  detailHeading.textContent = "New object";
  detail.replaceChildren(entryForm(null, "create"));
  document.getElementById("f-type").focus();
}

function showWelcome() {
  detailHeading.textContent = "Details";
  clear(detail).append(emptyBox("Choose an object on the left to see its details, or create a new one."));
}

document.getElementById("new-entry").addEventListener("click", newEntry);

initPage();
showWelcome();
loadList().then(() => {
  const type = decodeURIComponent(location.hash.slice(1));
  if (type && entries.some((e) => e.type === type)) select(type);
  else if (entries.length) select(entries[0].type);
});
