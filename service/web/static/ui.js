// Small DOM helpers shared by the pages: element builders, the loading / error
// states of a request, number formatting, and the page header (navigation, token).

import { ApiError, getToken, promptForToken } from "./api.js";

const SVG_NS = "http://www.w3.org/2000/svg";

function applyAttrs(node, attrs) {
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === undefined || value === null || value === false) continue;
    if (key === "class") node.setAttribute("class", value);
    else if (key === "text") node.textContent = value;
    else if (key === "dataset") Object.assign(node.dataset, value);
    else if (key.startsWith("on") && typeof value === "function") node.addEventListener(key.slice(2), value);
    else if (value === true) node.setAttribute(key, "");
    else node.setAttribute(key, String(value));
  }
}

function append(node, children) {
  for (const child of children.flat(Infinity)) {
    if (child === undefined || child === null || child === false) continue;
    node.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
}

/** `el("button", {class: "primary", onclick: fn}, "Label")` */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  applyAttrs(node, attrs);
  append(node, children);
  return node;
}

/** An SVG element, same calling convention as `el`. */
export function svgEl(tag, attrs = {}, ...children) {
  const node = document.createElementNS(SVG_NS, tag);
  applyAttrs(node, attrs);
  append(node, children);
  return node;
}

export function clear(node) {
  while (node.firstChild) node.firstChild.remove();
  return node;
}

/** Format a finite number with `digits` decimals; "–" for anything else. */
export function fmt(value, digits = 3) {
  return typeof value === "number" && Number.isFinite(value) ? value.toFixed(digits) : "–";
}

export function pct(value, digits = 0) {
  return typeof value === "number" && Number.isFinite(value) ? `${(value * 100).toFixed(digits)} %` : "–";
}

export function formatTime(unixSeconds) {
  if (typeof unixSeconds !== "number" || !Number.isFinite(unixSeconds)) return "–";
  const d = new Date(unixSeconds * 1000);
  return d.toLocaleString(undefined, { dateStyle: "short", timeStyle: "medium" });
}

/** A property value as short text (numbers rounded, arrays and objects compacted). */
export function formatValue(value) {
  if (value === null || value === undefined) return "–";
  if (typeof value === "number") return Number.isInteger(value) ? String(value) : fmt(value, 4);
  if (typeof value === "boolean") return value ? "yes" : "no";
  if (Array.isArray(value)) return value.length ? value.map(formatValue).join(", ") : "(none)";
  if (typeof value === "object") {
    return Object.entries(value)
      .map(([k, v]) => `${k} ${formatValue(v)}`)
      .join(" · ");
  }
  return String(value);
}

/** A message for the user from any error. */
export function errorMessage(err) {
  if (err instanceof ApiError) {
    if (err.status === 0) return err.detail;
    return err.detail || `Request failed (${err.status})`;
  }
  return (err && err.message) || String(err);
}

export function loadingBox(text = "Loading…") {
  return el("div", { class: "state loading", role: "status", "aria-live": "polite" }, el("span", { class: "spinner", "aria-hidden": "true" }), text);
}

export function errorBox(err, retry) {
  const box = el(
    "div",
    { class: "state error", role: "alert" },
    el("strong", {}, "Error: "),
    el("span", { class: "error-text" }, errorMessage(err)),
  );
  if (retry) box.append(" ", el("button", { type: "button", class: "small", onclick: retry }, "Try again"));
  return box;
}

export function emptyBox(text) {
  return el("div", { class: "state empty" }, text);
}

/**
 * Run `load()` and show its state inside `container`: a loading indicator while it
 * runs, an error with "Try again" when it fails, else what `render(result)` returns.
 * Resolves to the result (undefined after an error).
 */
export async function loadInto(container, load, render, { loadingText } = {}) {
  const run = async () => {
    clear(container);
    container.setAttribute("aria-busy", "true");
    container.append(loadingBox(loadingText));
    try {
      const result = await load();
      clear(container);
      const out = render(result);
      if (out) container.append(out);
      return result;
    } catch (err) {
      clear(container);
      container.append(errorBox(err, run));
      return undefined;
    } finally {
      container.removeAttribute("aria-busy");
    }
  };
  return run();
}

/** A state badge: `<span class="badge state-delivered">delivered</span>`. */
export function badge(state, text = state) {
  return el("span", { class: `badge state-${String(state).replace(/[^a-z0-9_-]/gi, "")}` }, text);
}

/** Write a transient message to the page's live region. */
export function announce(text) {
  const region = document.getElementById("live-region");
  if (region) {
    region.textContent = "";
    setTimeout(() => (region.textContent = text), 30);
  }
}

/** Set up the shared header: mark the current page and the token button. */
export function initPage() {
  const here = location.pathname.replace(/\/+$/, "") || "/";
  for (const link of document.querySelectorAll(".site-nav a")) {
    const target = link.getAttribute("href").replace(/\/+$/, "") || "/";
    const match = target === here || (target === "/" && here === "/shop");
    if (match) link.setAttribute("aria-current", "page");
  }
  const button = document.getElementById("token-button");
  if (button) {
    const refresh = () => {
      const has = Boolean(getToken());
      button.textContent = has ? "Token set" : "Token";
      button.title = has ? "A bearer token is set for this tab; click to change or clear it" : "Set the service's bearer token";
      button.classList.toggle("has-token", has);
    };
    button.addEventListener("click", () => {
      promptForToken("The service's access token, sent with every change. It is kept for this browser tab only.");
    });
    document.addEventListener("graspstrat:token", refresh);
    refresh();
  }
}

const KNOWN_COLOURS = {
  apple: "#d2392f",
  orange: "#f08a1c",
  lemon: "#f2d43a",
  mango: "#f3a73b",
  banana: "#e8cf3f",
  cucumber: "#3f8f3a",
  ticket: "#7f95b5",
  book: "#8a5a3c",
};

/** A stable display colour of a catalog type. */
export function typeColour(type) {
  if (KNOWN_COLOURS[type]) return KNOWN_COLOURS[type];
  let h = 0;
  for (const c of String(type)) h = (h * 31 + c.charCodeAt(0)) % 360;
  return `hsl(${h} 55% 50%)`;
}

/** The catalog type of an object id such as "cucumber-2" (null when not of that form). */
export function typeOfObjectId(id, types) {
  const s = String(id);
  let best = null;
  for (const t of types) if ((s === t || s.startsWith(`${t}-`)) && (!best || t.length > best.length)) best = t;
  return best;
}
