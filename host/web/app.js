// The crew page (magstride serve; docs/crew-view.md, "Live page"). One
// event stream (/api/events): a full state first, then 5 times a second the
// nodes that changed with their new track points. Everything shown is the
// state at the log time in the header; the DOM carries the same numbers for
// tests (table #nodes: data-node, data-x, data-y, data-time, data-link,
// data-points; body: data-log-time, data-finished, data-own).
"use strict";

const SVGNS = "http://www.w3.org/2000/svg";
// Never red or amber: those are the alarms'.
const PALETTE = ["#1f5fbf", "#2a9d3a", "#7b3fb5", "#00838f", "#c2185b", "#5d4037", "#3949ab", "#6b8e23"];
const FAULT_NAMES = {
  imu_left: "left IMU", imu_right: "right IMU", mag: "magnetometer", mag_saturated: "mag saturated",
  stuck_sensor: "stuck sensor", watchdog: "watchdog", input: "input", bad_sample: "bad sample",
  numeric_reset: "numeric reset",
};

const model = {
  nodes: new Map(),  // node -> {state, track: [[t,x,y]], positionTime, trackTotal}
  logTime: null, firstTime: 0, finished: false, source: null, incident: "", input: null,
  own: null, ownFromServer: null,
};
let view = null;  // {cx, cy, span_m}: the world window, grown to fit, never jumping back
let route = null;  // the retrace of the own node while shown
let routeShown = false;
let routeTimer = null;
let renderQueued = false;

const $ = (id) => document.getElementById(id);
const colour = (n) => PALETTE[n % PALETTE.length];
const name = (n) => `FF ${n}`;

function svg(tag, attrs, parent) {
  const e = document.createElementNS(SVGNS, tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (parent) parent.appendChild(e);
  return e;
}

// ---- data

function applyHead(m) {
  model.logTime = m.log_time_s;
  model.firstTime = m.first_s;
  model.finished = m.finished;
  model.source = m.source;
  model.incident = m.incident;
  model.input = m.input;
  if (m.own !== null && model.ownFromServer === null) model.ownFromServer = m.own;
}

function applyNode(entry, replace) {
  const s = entry.state;
  let n = model.nodes.get(s.node);
  if (!n || replace) {
    n = { track: [] };
    model.nodes.set(s.node, n);
  }
  n.state = s;
  n.positionTime = entry.position_time_s;
  n.trackTotal = entry.track_total;
  for (const p of entry.track) n.track.push(p);
}

function onState(m) {
  model.nodes.clear();
  applyHead(m);
  for (const e of m.nodes) applyNode(e, true);
  queueRender();
}

function onUpdate(m) {
  applyHead(m);
  for (const e of m.nodes) applyNode(e, false);
  queueRender();
}

function connect() {
  const es = new EventSource("/api/events");
  es.addEventListener("state", (ev) => { setConn("live"); onState(JSON.parse(ev.data)); });
  es.addEventListener("update", (ev) => { setConn("live"); onUpdate(JSON.parse(ev.data)); });
  es.onerror = () => setConn("lost");  // the browser retries by itself
}

function setConn(c) {
  document.body.dataset.connection = c;
  queueRender();
}

// ---- geometry

function position(n) {
  const p = n.state.position;
  return p ? { x: p.x_m, y: p.y_m, z: p.z_m } : null;
}

// Bearing from a to b, clockwise from the map's +y. The navigation frame is
// not north-referenced (docs/navigation.md: +x is where the boots pointed at
// alignment), so no compass points are shown.
function bearingDeg(a, b) {
  const d = (Math.atan2(b.x - a.x, b.y - a.y) * 180) / Math.PI;
  return (d + 360) % 360;
}
function niceStep(x) {
  const e = Math.pow(10, Math.floor(Math.log10(x)));
  for (const m of [1, 2, 5, 10]) if (m * e >= x) return m * e;
  return 10 * e;
}

function worldBounds() {
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  const add = (x, y) => { x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y); };
  for (const n of model.nodes.values()) {
    for (const p of n.track) add(p[1], p[2]);
    const q = position(n);
    if (q) add(q.x, q.y);
  }
  if (routeShown && route) for (const p of route.points) add(p.x_m, p.y_m);
  return x0 === Infinity ? null : { x0, y0, x1, y1 };
}

// The window keeps everything in with room for the labels, and moves only
// when something comes near its edge: a map that rescales at every frame
// cannot be read.
const MARGIN_X_PX = 150, MARGIN_Y_PX = 70;
function fitView(w, h) {
  const b = worldBounds();
  if (!b) return;
  if (view && view.w === w && view.h === h) {
    const k = w / view.span_m;
    const X = (x) => w / 2 + (x - view.cx) * k, Y = (y) => h / 2 - (y - view.cy) * k;
    if (X(b.x0) >= MARGIN_X_PX / 2 && X(b.x1) <= w - MARGIN_X_PX / 2 &&
        Y(b.y1) >= MARGIN_Y_PX / 2 && Y(b.y0) <= h - MARGIN_Y_PX / 2) return;
  }
  const bw = Math.max(b.x1 - b.x0, 1), bh = Math.max(b.y1 - b.y0, 1);
  // 20 % to grow into before the next refit; never closer than 20 m across.
  const k = Math.min((w - 2 * MARGIN_X_PX) / bw, (h - 2 * MARGIN_Y_PX) / bh, w / 20) / 1.2;
  view = { cx: (b.x0 + b.x1) / 2, cy: (b.y0 + b.y1) / 2, span_m: w / k, w, h };
}

// Labels beside their markers, moved down, up or to the left where they
// would cover one already placed or leave the map.
function placeLabel(placed, x, y, width, height, w, h) {
  const tries = [[24, -6], [24, 28], [24, -40], [-24 - width, -6], [-24 - width, 28], [-24 - width, -40],
                 [24, 62], [24, -74]];
  const box = (dx, dy) => ({ x0: x + dx, y0: y + dy - 14, x1: x + dx + width, y1: y + dy - 14 + height });
  const clear = (r) => r.x0 >= 0 && r.x1 <= w && r.y0 >= 0 && r.y1 <= h &&
      placed.every((q) => r.x1 <= q.x0 || r.x0 >= q.x1 || r.y1 <= q.y0 || r.y0 >= q.y1);
  for (const [dx, dy] of tries) {
    const r = box(dx, dy);
    if (clear(r)) { placed.push(r); return { dx, dy }; }
  }
  placed.push(box(24, -6));
  return { dx: 24, dy: -6 };
}

// ---- rendering

function queueRender() {
  if (renderQueued) return;
  renderQueued = true;
  requestAnimationFrame(() => { renderQueued = false; render(); });
}

function fmtClock(t) {
  if (t === null || t === undefined) return "–";
  if (t > 1e8) return new Date(t * 1000).toLocaleTimeString([], { hour12: false });
  const m = Math.floor(t / 60), s = t - m * 60;
  return `${String(m).padStart(2, "0")}:${s.toFixed(1).padStart(4, "0")}`;
}

function ownNode() {
  const seen = [...model.nodes.keys()].sort((a, b) => a - b);
  if (model.own !== null && model.nodes.has(model.own)) return model.own;
  if (model.ownFromServer !== null && model.nodes.has(model.ownFromServer)) return model.ownFromServer;
  return seen.length ? seen[0] : null;
}

// The one status a node shows, worst first.
function status(n) {
  const s = n.state.status;
  if (s.link === "stale") {
    const age = model.logTime - n.state.time_s;
    return { cls: "stale", text: "LINK LOST", sub: `${age.toFixed(0)} s, last known position` };
  }
  if (s.faults.length) return { cls: "fault", text: "FAULT", sub: s.faults.map((f) => FAULT_NAMES[f] || f).join(", ") };
  if (s.link === "errors") {
    const e = n.state.e2e_errors;
    const total = Object.values(e).reduce((a, b) => a + b, 0);
    return { cls: "errors", text: "E2E ERRORS", sub: `${total} so far` };
  }
  return { cls: "ok", text: "OK", sub: "" };
}

function renderHeader() {
  $("incident").textContent = model.incident || "–";
  const src = model.source;
  $("source").textContent = !src ? "–" : src.kind === "replay" ? `Replay ×${+src.speed.toFixed(2)}` : `Live ${src.name}`;
  $("clock").textContent = fmtClock(model.logTime);
  $("clock-label").textContent = model.logTime > 1e8 ? "Time" : "Log time";
  const conn = $("conn");
  const c = document.body.dataset.connection;
  let cls = c, text = c === "live" ? "LIVE" : c === "lost" ? "NO CONNECTION" : "CONNECTING";
  if (c === "live" && src && src.kind === "replay") text = "REPLAY";
  if (c === "live" && model.finished) { cls = "ended"; text = src && src.kind === "replay" ? "REPLAY ENDED" : "SOURCE STOPPED"; }
  conn.className = `conn ${cls}`;
  conn.textContent = text;
  document.body.dataset.logTime = model.logTime === null ? "" : model.logTime.toFixed(6);
  document.body.dataset.finished = String(model.finished);
}

function renderPanel(own) {
  const sel = $("own");
  const ids = [...model.nodes.keys()].sort((a, b) => a - b);
  if (sel.options.length !== ids.length || ids.some((n, i) => +sel.options[i].value !== n)) {
    sel.innerHTML = "";
    for (const n of ids) sel.add(new Option(name(n), String(n)));
  }
  if (own !== null) sel.value = String(own);
  document.body.dataset.own = own === null ? "" : String(own);
  $("route-btn").disabled = own === null;

  const body = $("nodes").tBodies[0];
  const ownPos = own !== null ? position(model.nodes.get(own)) : null;
  const rows = new Map([...body.rows].map((r) => [+r.dataset.node, r]));
  for (const [n, r] of rows) if (!model.nodes.has(n)) r.remove();
  for (const n of ids) {
    const node = model.nodes.get(n);
    let r = rows.get(n);
    if (!r) {
      r = body.insertRow();
      r.dataset.node = String(n);
      for (let i = 0; i < 5; ++i) r.insertCell();
      r.cells[2].className = r.cells[3].className = r.cells[4].className = "num";
      r.addEventListener("click", () => { model.own = n; routeChanged(); queueRender(); });
    }
    body.appendChild(r);  // keeps the rows in node order
    const p = position(node);
    const st = status(node);
    r.className = n === own ? "own" : "";
    r.dataset.x = p ? p.x.toFixed(3) : "";
    r.dataset.y = p ? p.y.toFixed(3) : "";
    r.dataset.time = node.positionTime === null ? "" : node.positionTime.toFixed(6);
    r.dataset.link = node.state.status.link;
    r.dataset.faults = node.state.status.faults.join(",");
    r.dataset.points = String(node.drawnPoints || 0);
    r.cells[0].innerHTML = `<span class="who"><span class="swatch" style="background:${colour(n)}"></span>${name(n)}</span>`;
    r.cells[1].innerHTML = `<span class="badge ${st.cls}">${st.text}</span>` +
        (st.sub ? `<span class="sub">${st.sub}</span>` : "");
    if (n === own || !p || !ownPos) {
      r.cells[2].textContent = n === own ? "own" : "–";
      r.cells[3].textContent = n === own ? "" : "–";
    } else {
      const b = bearingDeg(ownPos, p);
      const d = Math.hypot(p.x - ownPos.x, p.y - ownPos.y);
      const dz = p.z - ownPos.z;
      r.cells[2].innerHTML = `${String(Math.round(b) % 360).padStart(3, "0")}°` +
          (Math.abs(dz) >= 1 ? `<span class="sub">${dz > 0 ? "▲" : "▼"} ${Math.abs(dz).toFixed(1)} m</span>` : "");
      r.cells[3].textContent = `${d < 10 ? d.toFixed(1) : d.toFixed(0)} m`;
    }
    const age = model.logTime - node.state.time_s;
    r.cells[4].textContent = age < 1 ? "now" : `${age.toFixed(0)} s`;
  }

  const info = $("route-info");
  info.hidden = !(routeShown && route);
  if (routeShown && route) {
    $("route-title").textContent = `Route back for ${name(route.node)}: ${route.route_m.toFixed(0)} m` +
        (route.walked_m > route.route_m + 0.5 ? ` (walked ${route.walked_m.toFixed(0)} m)` : "");
    const legs = $("legs");
    legs.innerHTML = "";
    route.legs.forEach((l, i) => {
      const li = document.createElement("li");
      const last = i === route.legs.length - 1;
      const turn = Math.abs(l.turn_deg) < 10 ? "straight on" :
          `turn ${l.turn_deg > 0 ? "left" : "right"} ${Math.abs(l.turn_deg).toFixed(0)}°`;
      li.textContent = `${l.distance_m.toFixed(l.distance_m < 10 ? 1 : 0)} m, ` + (last ? "entry point" : turn);
      legs.appendChild(li);
    });
  }
  const inp = model.input;
  $("input-info").textContent = inp ?
      `${inp.frames} frames · ${inp.e2e_errors} E2E errors and timeouts · ${inp.malformed} unreadable lines` +
      (inp.error ? ` · ${inp.error}` : "") : "";
}

function renderMap(own) {
  const map = $("map");
  const w = map.clientWidth, h = map.clientHeight;
  if (!w || !h) return;
  map.setAttribute("viewBox", `0 0 ${w} ${h}`);
  fitView(w, h);
  $("empty").hidden = model.nodes.size > 0;
  const grid = $("grid"), tracks = $("tracks"), markers = $("markers"), overlay = $("overlay"), rt = $("route");
  for (const g of [grid, tracks, markers, overlay, rt]) g.replaceChildren();
  if (!view) return;
  const k = w / view.span_m;  // px per metre
  const sx = (x) => w / 2 + (x - view.cx) * k;
  const sy = (y) => h / 2 - (y - view.cy) * k;

  // Metre grid, labelled along the top and left edges.
  const step = niceStep(view.span_m / 12);
  const wx0 = view.cx - w / 2 / k, wx1 = view.cx + w / 2 / k, wy0 = view.cy - h / 2 / k, wy1 = view.cy + h / 2 / k;
  for (let x = Math.ceil(wx0 / step) * step; x <= wx1; x += step) {
    svg("line", { x1: sx(x), x2: sx(x), y1: 0, y2: h, class: "grid-line" + (Math.abs(x) < 1e-9 ? " axis" : "") }, grid);
    if (sx(x) < w - 70) svg("text", { x: sx(x) + 3, y: 13, class: "grid-label" }, grid).textContent = `${+x.toFixed(1)} m`;
  }
  for (let y = Math.ceil(wy0 / step) * step; y <= wy1; y += step) {
    svg("line", { x1: 0, x2: w, y1: sy(y), y2: sy(y), class: "grid-line" + (Math.abs(y) < 1e-9 ? " axis" : "") }, grid);
    if (sy(y) > 24 && sy(y) < h - 56) svg("text", { x: 4, y: sy(y) - 3, class: "grid-label" }, grid).textContent = `${+y.toFixed(1)} m`;
  }

  const ids = [...model.nodes.keys()].sort((a, b) => a - b);
  // Tracks below every marker; the own node's last so it is on top.
  const order = ids.filter((n) => n !== own).concat(own !== null ? [own] : []);
  for (const n of order) {
    const node = model.nodes.get(n);
    const pts = node.track.map((p) => `${sx(p[1]).toFixed(1)},${sy(p[2]).toFixed(1)}`);
    const p = position(node);
    if (p) pts.push(`${sx(p.x).toFixed(1)},${sy(p.y).toFixed(1)}`);
    node.drawnPoints = pts.length;
    svg("polyline", {
      id: `track-${n}`, class: "track" + (node.state.status.link === "stale" ? " stale" : ""),
      stroke: colour(n), points: pts.join(" "), "data-points": pts.length,
    }, tracks);
    if (node.track.length) {
      const e = node.track[0];
      svg("rect", { x: sx(e[1]) - 6, y: sy(e[2]) - 6, width: 12, height: 12, class: "entry" }, tracks);
    }
  }
  // One "Entry" label at the own node's first point (where the way back ends).
  if (own !== null && model.nodes.get(own).track.length) {
    const e = model.nodes.get(own).track[0];
    svg("text", { x: sx(e[1]) + 10, y: sy(e[2]) + 18, class: "entry-label" }, tracks).textContent = "Entry";
  }

  if (routeShown && route && route.points.length > 1) {
    const pts = route.points.map((q) => `${sx(q.x_m).toFixed(1)},${sy(q.y_m).toFixed(1)}`).join(" ");
    svg("polyline", { points: pts, class: "route-halo" }, rt);
    svg("polyline", { id: "route-line", points: pts, class: "route-line", "data-points": route.points.length }, rt);
    for (let i = 1; i + 1 < route.points.length; ++i)
      svg("circle", { cx: sx(route.points[i].x_m), cy: sy(route.points[i].y_m), r: 5, class: "route-turn" }, rt);
  }

  // Markers first, then the labels over them all (placed around the markers).
  const placed = [];
  const labels = [];
  for (const n of order) {
    const node = model.nodes.get(n);
    const p = position(node);
    if (!p) continue;
    const st = status(node);
    const g = svg("g", { id: `marker-${n}`, class: `marker ${st.cls}`, "data-node": n }, markers);
    const x = sx(p.x), y = sy(p.y);
    placed.push({ x0: x - 20, y0: y - 20, x1: x + 20, y1: y + 20 });
    const sig = node.state.sigma_h_m;
    // The uncertainty only where it is bigger than the marker itself.
    if (sig !== null && sig * k > 12) svg("circle", { cx: x, cy: y, r: sig * k, fill: colour(n), class: "sigma" }, g);
    // Heading: 0 = +x (east), counter-clockwise; screen y points down.
    const hd = (node.state.position.heading_deg * Math.PI) / 180;
    const hx = Math.cos(hd), hy = -Math.sin(hd);
    svg("path", {
      d: `M${x + hx * 22},${y + hy * 22} L${x - hy * 8},${y + hx * 8} L${x + hy * 8},${y - hx * 8} Z`,
      fill: colour(n), class: "heading",
    }, g);
    svg("circle", { cx: x, cy: y, r: n === own ? 10 : 8, fill: colour(n), class: "dot" }, g);
    if (n === own) svg("circle", { cx: x, cy: y, r: 15, class: "own-ring" }, g);
    if (st.cls === "stale" || st.cls === "fault") svg("circle", { cx: x, cy: y, r: 19, class: "alarm-ring" }, g);
    else if (st.cls === "errors") svg("circle", { cx: x, cy: y, r: 19, class: "warn-ring" }, g);
    labels.push({ n, g, x, y, st, text: name(n) + (n === own ? " (own)" : "") });
  }
  for (const l of labels) {
    // Drawn first, measured, then moved to where it covers nothing.
    const t = svg("text", { x: 0, y: 0, class: "label", fill: colour(l.n) }, l.g);
    t.textContent = l.text;
    let status = null;
    if (l.st.cls !== "ok") {
      status = svg("tspan", { x: 0, dy: 16, class: `status ${l.st.cls}` }, t);
      status.textContent = l.st.cls === "stale" ?
          `${l.st.text} ${(model.logTime - model.nodes.get(l.n).state.time_s).toFixed(0)} s` : l.st.text;
    }
    const bb = t.getBBox();
    const { dx, dy } = placeLabel(placed, l.x, l.y, bb.width + 4, bb.height + 2, w, h);
    t.setAttribute("x", l.x + dx);
    t.setAttribute("y", l.y + dy);
    if (status) status.setAttribute("x", l.x + dx);
  }

  // Scale bar (bottom left) and the map's +y (top right): the start frame, not north.
  const bar_m = niceStep(view.span_m / 6);
  const bx = 20, by = h - 24, bw = bar_m * k;
  svg("rect", { x: bx, y: by, width: bw, height: 6, class: "scale-bar" }, overlay);
  svg("rect", { x: bx, y: by - 6, width: 2, height: 12, class: "scale-bar" }, overlay);
  svg("rect", { x: bx + bw - 2, y: by - 6, width: 2, height: 12, class: "scale-bar" }, overlay);
  svg("text", { x: bx, y: by - 10, class: "scale-text", id: "scale-label" }, overlay).textContent = `${bar_m} m`;
  svg("path", { d: `M${w - 30},${28} l-9,22 l9,-6 l9,6 Z`, class: "north" }, overlay);
  svg("text", { x: w - 30, y: 66, class: "north-text" }, overlay).textContent = "+y";
}

function render() {
  const own = ownNode();
  renderHeader();
  renderMap(own);
  renderPanel(own);
}

// ---- the way back

async function fetchRoute() {
  const own = ownNode();
  if (own === null) return;
  try {
    const r = await fetch(`/api/retrace?node=${own}`, { cache: "no-store" });
    if (!r.ok) return;
    const j = await r.json();
    if (routeShown && j.node === ownNode()) { route = j; queueRender(); }
  } catch (e) {
    // The connection badge already says it; the next refresh retries.
  }
}

function routeChanged() {
  route = null;
  if (routeShown) fetchRoute();
}

$("route-btn").addEventListener("click", () => {
  routeShown = !routeShown;
  const b = $("route-btn");
  b.classList.toggle("on", routeShown);
  b.textContent = routeShown ? "Hide route" : "Route back";
  document.body.dataset.route = routeShown ? "shown" : "";
  clearInterval(routeTimer);
  route = null;
  if (routeShown) {
    fetchRoute();
    routeTimer = setInterval(fetchRoute, 2000);
  }
  queueRender();
});
$("own").addEventListener("change", (ev) => { model.own = +ev.target.value; routeChanged(); queueRender(); });
window.addEventListener("resize", () => { view = null; queueRender(); });

connect();
