// Layered drawing of a world-model snapshot in the style of the paper's Fig. 6: the
// robot root at the top, its objects below it, and under each object its neighbours
// (dashed references to the neighbouring object or wall, captioned with the MPV
// magnitude), the pose chains of wall and edge grasps, its grasp nodes and its
// rejected candidates; constraints in a band at the bottom. Plain SVG, no library.
//
// Input: {nodes: [{id, label, properties}], relations: [{from, to, type, properties}]}.

import { svgEl } from "./ui.js";

/** Display kind of a node label (the store may spell some labels differently). */
const LABEL_KIND = { RejectedCandidate: "Rejected", Rejection: "Rejected" };

export function kindOf(label) {
  return LABEL_KIND[label] || label;
}

export const KIND_COLOURS = {
  Robot: "#2f3542",
  Object: "#2f6fd0",
  Constraint: "#b8621b",
  Pose: "#8250c4",
  Grasp: "#1f8f4e",
  Rejected: "#c0392b",
  Snapshot: "#7b8494",
  CatalogEntry: "#138a8a",
};

export function labelColour(label) {
  const kind = kindOf(label);
  if (KIND_COLOURS[kind]) return KIND_COLOURS[kind];
  let h = 0;
  for (const c of String(label)) h = (h * 37 + c.charCodeAt(0)) % 360;
  return `hsl(${h} 45% 45%)`;
}

/** Relation types that make a node the tree child of the relation's source, best first. */
const TREE_RELATIONS = ["ROBOT_SEES", "VIA", "HAS_GRASP", "REJECTED"];
/** Relations never used for the tree (drawn as cross links, or not at all). */
const CROSS_RELATIONS = new Set(["REACHABLE", "NEIGHBOUR", "USES", "BLOCKED_BY", "INSTANCE_OF"]);
const BAND_KINDS = new Set(["Constraint", "CatalogEntry"]);
const GRASP_ORDER = { top: 0, wall: 1, edge: 2 };

/** The short plain id of a node (its `id` property, else the part after the snapshot prefix). */
export function plainId(node) {
  const p = node.properties || {};
  if (typeof p.id === "string" && p.id) return p.id;
  if (typeof p.type === "string" && node.label === "CatalogEntry") return p.type;
  const s = String(node.id);
  const slash = s.indexOf("/");
  return slash >= 0 ? s.slice(slash + 1) : s;
}

/** Text drawn next to a node. */
export function nodeCaption(node, ranks) {
  const p = node.properties || {};
  switch (kindOf(node.label)) {
    case "Robot":
      return p.name || "robot";
    case "Grasp": {
      const rank = ranks && ranks.get(plainId(node));
      return `${rank ? `#${rank} ` : ""}${p.grasp_type || plainId(node)}`;
    }
    case "Pose":
      return `pose ${p.idx ?? ""}`.trim();
    case "Rejected":
      return `✕ ${p.grasp_type || ""}${p.reason ? ` ${String(p.reason).replace(/_/g, " ")}` : ""}`.trim();
    default:
      return plainId(node);
  }
}

function clip(text, n) {
  return text.length > n ? `${text.slice(0, n - 1)}…` : text;
}

function treeRank(n) {
  // parents are chosen for robots, objects, poses, grasps, then the rest
  return { Robot: 0, Object: 1, Pose: 2, Grasp: 3, Rejected: 4 }[kindOf(n.label)] ?? 5;
}

/**
 * Lay the graph out. Options: `reachable` (draw Robot -> Grasp/Pose REACHABLE links),
 * `showCatalog` (draw the catalog entries the objects are instances of), `ranks`
 * (Map grasp id -> rank, shown on grasp nodes).
 * Returns {items, edges, width, height, kinds}: items are drawn nodes ({key, node,
 * kind, alias, ref, leaf, x, y, depth, caption}), edges ({from, to, rel, cls, title}).
 */
export function layoutGraph(graph, { reachable = false, ranks = null, showCatalog = false, dx = 34, dy = 84, margin = 40 } = {}) {
  const nodes = (graph.nodes || []).filter((n) => n && n.id !== undefined);
  const rels = (graph.relations || []).filter((r) => r && r.from !== undefined && r.to !== undefined);
  const byId = new Map(nodes.map((n) => [String(n.id), n]));
  const hiddenKinds = new Set(showCatalog ? ["Snapshot"] : ["Snapshot", "CatalogEntry"]);
  const visible = (id) => byId.has(id) && !hiddenKinds.has(kindOf(byId.get(id).label));
  const incoming = new Map();
  for (const r of rels) {
    const to = String(r.to);
    if (!incoming.has(to)) incoming.set(to, []);
    incoming.get(to).push(r);
  }

  // ---- tree parents
  const parent = new Map();
  const isAncestor = (candidate, id) => {
    let cur = candidate;
    for (let guard = 0; cur !== undefined && guard < 100000; guard++) {
      if (cur === id) return true;
      cur = parent.get(cur);
    }
    return false;
  };
  const roots = nodes.filter((n) => kindOf(n.label) === "Robot" && visible(String(n.id))).map((n) => String(n.id));
  for (const n of [...nodes].sort((a, b) => treeRank(a) - treeRank(b))) {
    const id = String(n.id);
    if (!visible(id) || roots.includes(id) || BAND_KINDS.has(kindOf(n.label))) continue;
    const ins = (incoming.get(id) || []).filter((r) => visible(String(r.from)) && String(r.from) !== id);
    let chosen = null;
    for (const type of TREE_RELATIONS) {
      chosen = ins.find((r) => r.type === type && !isAncestor(String(r.from), id));
      if (chosen) break;
    }
    if (!chosen) chosen = ins.find((r) => !CROSS_RELATIONS.has(r.type) && !isAncestor(String(r.from), id));
    if (chosen) parent.set(id, String(chosen.from));
  }
  if (!roots.length) {
    for (const n of nodes) {
      const id = String(n.id);
      if (visible(id) && !parent.has(id) && !BAND_KINDS.has(kindOf(n.label))) roots.push(id);
    }
  }

  // ---- items: real nodes and neighbour references
  const items = new Map();
  const children = new Map();
  const addChild = (p, key) => {
    if (!children.has(p)) children.set(p, []);
    children.get(p).push(key);
  };
  for (const n of nodes) {
    const id = String(n.id);
    if (!visible(id)) continue;
    items.set(id, { key: id, node: n, kind: kindOf(n.label), alias: false, ref: id, caption: nodeCaption(n, ranks) });
    if (parent.has(id)) addChild(parent.get(id), id);
  }
  const edges = [];
  rels.forEach((r, i) => {
    const from = String(r.from);
    const to = String(r.to);
    if (!visible(from) || !visible(to)) return;
    if (r.type === "NEIGHBOUR") {
      const key = `ref:${i}`;
      const target = byId.get(to);
      const mag = r.properties?.magnitude;
      const forGrasp = r.properties?.grasp_id;
      const mpv = typeof mag === "number" && Number.isFinite(mag) ? mag.toFixed(3) : "?";
      items.set(key, {
        key,
        node: target,
        kind: kindOf(target.label),
        alias: true,
        ref: to,
        caption: `${plainId(target)} · ${mpv}${forGrasp ? "*" : ""}`,
        mpv: typeof mag === "number" ? mag : null,
        relation: r,
      });
      addChild(from, key);
      edges.push({
        from,
        to: key,
        rel: r,
        cls: "neighbour",
        title: `neighbour ${plainId(target)} of ${plainId(byId.get(from))}: MPV ${mpv} m${forGrasp ? ` (interaction region of ${forGrasp})` : ""}`,
      });
      return;
    }
    if (parent.get(to) === from && !CROSS_RELATIONS.has(r.type)) {
      edges.push({ from, to, rel: r, cls: r.type === "VIA" ? "via" : "tree" });
      return;
    }
    if (r.type === "REACHABLE" && !reachable) return;
    if (r.type === "HAS_GRASP" && parent.get(to) !== from) {
      // the grasp hangs under its pose chain; the direct link is drawn faint
      edges.push({ from, to, rel: r, cls: "faint" });
      return;
    }
    edges.push({ from, to, rel: r, cls: r.type === "USES" ? "tree" : "faint" });
  });

  // ---- order the children: neighbours, pose chains and grasps, rejected, others
  const kindRank = (key) => {
    const it = items.get(key);
    if (it.alias) return 0;
    if (it.kind === "Pose" || it.kind === "Grasp") return 1;
    if (it.kind === "Rejected") return 2;
    return 3;
  };
  const graspRank = (key) => GRASP_ORDER[items.get(key).node.properties?.grasp_type] ?? 9;
  for (const [p, list] of children) {
    list.sort((a, b) => {
      const ka = kindRank(a);
      const kb = kindRank(b);
      if (ka !== kb) return ka - kb;
      const ia = items.get(a);
      const ib = items.get(b);
      if (ka === 0) return (ib.mpv ?? 0) - (ia.mpv ?? 0);
      if (ka === 1 && graspRank(a) !== graspRank(b)) return graspRank(a) - graspRank(b);
      const oa = ia.node.properties?.ordered ? 0 : 1;
      const ob = ib.node.properties?.ordered ? 0 : 1;
      if (oa !== ob) return oa - ob;
      return ia.caption.localeCompare(ib.caption, undefined, { numeric: true });
    });
    children.set(p, list);
  }

  // ---- tidy tree: leaves on consecutive slots, a parent centred over its children;
  // an inner node spans at least MIN_SPAN slots so that its caption fits, and the
  // subtrees of the robot's children are set apart by GAP slots
  const MIN_SPAN = 2.4;
  const GAP = 0.7;
  let slot = 0;
  let maxDepth = 0;
  const shift = (key, by) => {
    const it = items.get(key);
    it.slot += by;
    for (const k of children.get(key) || []) shift(k, by);
  };
  const place = (key, depth) => {
    const it = items.get(key);
    it.depth = depth;
    maxDepth = Math.max(maxDepth, depth);
    const kids = children.get(key) || [];
    it.leaf = kids.length === 0;
    if (it.leaf) {
      it.slot = slot++;
      return;
    }
    const start = slot;
    kids.forEach((k, i) => {
      if (depth === 0 && i > 0) slot += GAP;
      place(k, depth + 1);
    });
    const span = slot - start;
    if (span < MIN_SPAN && depth > 0) {
      for (const k of kids) shift(k, (MIN_SPAN - span) / 2);
      slot = start + MIN_SPAN;
    }
    it.slot = (items.get(kids[0]).slot + items.get(kids[kids.length - 1]).slot) / 2;
  };
  for (const r of roots) if (items.has(r)) place(r, 0);
  // what no root reaches (constraints, catalog entries): a band at the bottom, each
  // near the mean slot of what it is linked to, pushed apart to 2 slots
  const band = [...items.values()].filter((it) => it.depth === undefined);
  const bandDepth = maxDepth + 1.5;
  if (band.length) {
    for (const it of band) {
      const linked = edges
        .filter((e) => e.to === it.key || e.from === it.key)
        .map((e) => items.get(e.to === it.key ? e.from : e.to))
        .filter((o) => o && o.slot !== undefined);
      it.want = linked.length ? linked.reduce((s, o) => s + o.slot, 0) / linked.length : slot;
      it.depth = bandDepth;
      it.leaf = false;
    }
    band.sort((a, b) => a.want - b.want);
    let last = -Infinity;
    for (const it of band) {
      it.slot = Math.max(it.want, last + MIN_SPAN);
      last = it.slot;
    }
  }
  const maxSlot = Math.max(0, ...[...items.values()].map((it) => it.slot));
  const depths = band.length ? bandDepth : maxDepth;
  for (const it of items.values()) {
    it.x = margin + it.slot * dx;
    it.y = margin + it.depth * dy;
  }
  return {
    items: [...items.values()].sort((a, b) => a.depth - b.depth || a.x - b.x),
    edges,
    width: Math.max(2 * margin + maxSlot * dx + 60, 320),
    height: margin + depths * dy + (band.length ? 40 : 80),
    kinds: [...new Set([...items.values()].map((it) => it.kind))],
  };
}

function marker(item) {
  const colour = labelColour(item.node.label);
  if (item.alias) return svgEl("circle", { r: 7, fill: colour, class: "mark" });
  switch (item.kind) {
    case "Robot":
      return svgEl("rect", { x: -13, y: -13, width: 26, height: 26, rx: 4, fill: colour, class: "mark" });
    case "Constraint":
      return svgEl("rect", { x: -12, y: -8, width: 24, height: 16, rx: 2, fill: colour, class: "mark" });
    case "CatalogEntry":
      return svgEl("rect", { x: -9, y: -9, width: 18, height: 18, rx: 9, fill: colour, class: "mark" });
    case "Grasp":
      return svgEl("rect", { x: -7, y: -7, width: 14, height: 14, transform: "rotate(45)", fill: colour, class: "mark" });
    case "Pose":
      return svgEl("circle", { r: 6, fill: colour, class: "mark" });
    case "Rejected":
      return svgEl(
        "g",
        { class: "mark" },
        svgEl("circle", { r: 8, fill: colour }),
        svgEl("path", { d: "M-3.5,-3.5 L3.5,3.5 M3.5,-3.5 L-3.5,3.5", stroke: "#fff", "stroke-width": 2 }),
      );
    default:
      return svgEl("circle", { r: 9, fill: colour, class: "mark" });
  }
}

function edgePath(a, b) {
  if (Math.abs(a.y - b.y) < 1) {
    const mx = (a.x + b.x) / 2;
    const lift = Math.min(60, Math.abs(a.x - b.x) / 3 + 10);
    return `M${a.x},${a.y} Q${mx},${a.y - lift} ${b.x},${b.y}`;
  }
  const my = (a.y + b.y) / 2;
  return `M${a.x},${a.y} C${a.x},${my} ${b.x},${my} ${b.x},${b.y}`;
}

function caption(it) {
  if (it.leaf) {
    // leaves stand one slot apart: their captions run down at an angle
    return svgEl("text", { x: 4, y: 13, transform: "rotate(38 4 13)", "text-anchor": "start", class: "leaf-caption" }, clip(it.caption, 30));
  }
  if (it.kind === "Pose") return svgEl("text", { x: 10, y: 4, "text-anchor": "start" }, it.caption);
  return svgEl("text", { y: it.kind === "Robot" ? -20 : -13, "text-anchor": "middle", class: "inner-caption" }, clip(it.caption, 16));
}

/**
 * Draw `layout` into `container` (an element that scrolls). `onSelect(nodeId)` is
 * called with the real node id when a node (or a neighbour reference) is chosen
 * by click, Enter or Space. Returns {svg, select(nodeId), setZoom(z), fit(), zoom}.
 */
export function drawGraph(container, layout, { onSelect } = {}) {
  const svg = svgEl("svg", {
    viewBox: `0 0 ${layout.width} ${layout.height}`,
    width: layout.width,
    height: layout.height,
    role: "group",
    "aria-label": `World model graph with ${layout.items.filter((i) => !i.alias).length} nodes`,
    id: "world-graph",
  });
  const pos = new Map(layout.items.map((it) => [it.key, it]));
  const edgeLayer = svgEl("g", { class: "edges" });
  const nodeLayer = svgEl("g", { class: "nodes" });
  const edgeEls = [];
  for (const e of layout.edges) {
    const a = pos.get(e.from);
    const b = pos.get(e.to);
    if (!a || !b) continue;
    const path = svgEl("path", { d: edgePath(a, b), class: `graph-edge ${e.cls}`, dataset: { from: e.from, to: e.to, type: e.rel.type } });
    path.append(svgEl("title", {}, e.title || e.rel.type));
    edgeLayer.append(path);
    edgeEls.push({ path, e });
  }
  const nodeEls = new Map();
  for (const it of layout.items) {
    const name = `${it.alias ? "neighbour reference to " : ""}${it.node.label} ${plainId(it.node)}`;
    const g = svgEl(
      "g",
      {
        class: `graph-node kind-${it.kind}${it.alias ? " alias" : ""}${it.node.properties?.modelled === false ? " unmodelled" : ""}`,
        transform: `translate(${it.x},${it.y})`,
        tabindex: "0",
        role: "button",
        "aria-label": it.alias ? `${name}, minimum push vector ${it.mpv ?? "?"} m` : name,
        dataset: it.alias ? { ref: it.ref, label: it.node.label } : { nodeId: it.key, label: it.node.label },
      },
      svgEl("circle", { r: 15, class: "halo" }),
      marker(it),
      caption(it),
      svgEl("title", {}, it.caption && it.caption !== plainId(it.node) ? `${name}: ${it.caption}` : name),
    );
    const choose = () => onSelect && onSelect(it.ref);
    g.addEventListener("click", choose);
    g.addEventListener("keydown", (ev) => {
      if (ev.key === "Enter" || ev.key === " ") {
        ev.preventDefault();
        choose();
      }
    });
    nodeLayer.append(g);
    if (!nodeEls.has(it.ref)) nodeEls.set(it.ref, []);
    nodeEls.get(it.ref).push(g);
  }
  svg.append(edgeLayer, nodeLayer);
  container.replaceChildren(svg);

  let zoom = 1;
  const setZoom = (z) => {
    zoom = Math.min(3, Math.max(0.3, z));
    svg.setAttribute("width", String(Math.round(layout.width * zoom)));
    svg.setAttribute("height", String(Math.round(layout.height * zoom)));
    return zoom;
  };
  const fitZoom = () => (Math.max(200, container.clientWidth || layout.width) - 4) / layout.width;
  const select = (nodeId, { scroll = true } = {}) => {
    for (const list of nodeEls.values()) for (const g of list) g.classList.remove("selected");
    for (const { path } of edgeEls) path.classList.remove("highlight");
    const id = String(nodeId);
    const els = nodeEls.get(id) || [];
    for (const g of els) g.classList.add("selected");
    for (const { path, e } of edgeEls) {
      if (pos.get(e.from)?.ref === id || pos.get(e.to)?.ref === id) path.classList.add("highlight");
    }
    const main = els.find((g) => !g.classList.contains("alias")) || els[0] || null;
    const it = pos.get(id);
    if (main && scroll && it) {
      container.scrollTo({ left: Math.max(0, it.x * zoom - container.clientWidth / 2), top: Math.max(0, it.y * zoom - container.clientHeight / 2) });
    }
    return main;
  };
  return {
    svg,
    select,
    setZoom,
    /** Zoom to the container's width, within [min, 1]. */
    fit: (min = 0.3) => setZoom(Math.min(1, Math.max(min, fitZoom()))),
    get zoom() {
      return zoom;
    },
  };
}
