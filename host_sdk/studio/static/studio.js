/* DoraHand Studio: the page. Everything it knows comes from the studio's server, which speaks
 * to the hand only through host_sdk. Every state arrives on the websocket (nothing is sampled or
 * thinned): the page buffers each one and redraws once per animation frame. Validation of
 * targets is the SDK's, on the server: a refusal comes back with the SDK's message. */
"use strict";

const $ = (sel) => document.querySelector(sel);
const $$ = (sel) => Array.from(document.querySelectorAll(sel));
const el = (tag, attrs = {}, ...kids) => {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "text") e.textContent = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v);
  }
  for (const k of kids) e.append(k);
  return e;
};
const svg = (tag, attrs = {}) => {
  const e = document.createElementNS("http://www.w3.org/2000/svg", tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  return e;
};
const fmt = (v, d = 1) => (v === null || v === undefined || !isFinite(v)) ? "–" : v.toFixed(d);

const params = new URLSearchParams(location.search);
const TOKEN = params.get("token");
const COLORS = ["#2563eb", "#dc2626", "#16a34a", "#9333ea", "#ea580c", "#0891b2", "#ca8a04", "#db2777"];
const QUANTITIES = [
  ["pos", "position", "°"], ["vel", "speed", "°/s"], ["cur", "current", "mA"], ["force", "force", "mN"],
];

const studio = window.studio = {
  page: null, info: null, layout: null, lease: null, controls: false,
  stats: { received: 0, gapsN: 0, gapsSeq: 0, lastN: null, lastSeq: null, latencies: [],
           firstT: null, lastT: null, rateWindow: [] },
  buf: { t: [], pos: [], vel: [], cur: [], force: [] },
  last: null, plots: [], windowS: 2, cpaRuns: [], cpaShown: new Set(), strategy: null,
  config: null, dirty: true,
};

/* ---------------------------------------------------------------- the API */

async function api(method, path, body) {
  const headers = { "content-type": "application/json" };
  if (studio.page) headers["x-studio-page"] = studio.page;
  if (TOKEN) headers["x-studio-token"] = TOKEN;
  const res = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  let data = null;
  const type = res.headers.get("content-type") || "";
  data = type.includes("json") ? await res.json() : await res.text();
  if (!res.ok) {
    const msg = (data && data.error) || `${res.status} ${res.statusText}`;
    const err = new Error(msg); err.status = res.status; throw err;
  }
  return data;
}

function showError(sel, err) { $(sel).textContent = err ? (err.message || String(err)) : ""; }

async function act(errSel, fn) {
  showError(errSel, null);
  try { return await fn(); } catch (e) { showError(errSel, e); return undefined; }
}

/* ---------------------------------------------------------------- the stream */

function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const q = TOKEN ? `?token=${encodeURIComponent(TOKEN)}` : "";
  const ws = new WebSocket(`${proto}//${location.host}/ws${q}`);
  studio.ws = ws;
  ws.onmessage = (ev) => onMessage(JSON.parse(ev.data));
  ws.onclose = () => {
    setConn("down", "studio unreachable: reconnecting…");
    studio.page = null;
    setTimeout(connect, 1000);
  };
}

function onMessage(msg) {
  switch (msg.type) {
    case "state": onState(msg); break;
    case "hello": onHello(msg); break;
    case "lease": onLease(msg); break;
    case "event":
      addEvent(msg);
      if (msg.kind === "connection_lost") setConn("down", "hand link lost: reconnecting…");
      if (msg.kind === "reconnected") setConn("up", "connected");
      if (msg.kind.startsWith("finger_") || msg.kind === "reconnected") refreshInfo();
      break;
    case "strategy": showStrategy(msg); break;
    case "cpa_run": refreshCpaRuns(); break;
    case "report_rate": $("#rate").textContent = msg.hz; break;
  }
}

function onState(s) {
  const st = studio.stats;
  const now = Date.now();
  st.received += 1;
  if (st.lastN !== null && s.n > st.lastN + 1) st.gapsN += s.n - st.lastN - 1;
  if (st.lastSeq !== null && s.seq > st.lastSeq + 1) st.gapsSeq += s.seq - st.lastSeq - 1;
  st.lastN = s.n; st.lastSeq = s.seq;
  st.latencies.push(now - s.rx);
  if (st.latencies.length > 20000) st.latencies.splice(0, 10000);
  st.rateWindow.push(now);
  while (st.rateWindow.length && st.rateWindow[0] < now - 2000) st.rateWindow.shift();
  const b = studio.buf;
  if (b.t.length && s.t < b.t[b.t.length - 1]) for (const k of Object.keys(b)) b[k].length = 0;  // the hand restarted
  b.t.push(s.t);
  for (const [k] of QUANTITIES) b[k].push(s[k]);
  const keepFrom = s.t - 10.5;  // the largest window, with margin
  let drop = 0;
  while (drop < b.t.length && b.t[drop] < keepFrom) drop++;
  if (drop) for (const k of Object.keys(b)) b[k].splice(0, drop);
  studio.last = s;
  studio.dirty = true;
}

function onHello(msg) {
  studio.page = msg.page;
  if (msg.info.connected) setConn("up", "connected"); else setConn("down", "hand link lost: reconnecting…");
  applyInfo(msg.info);
  $("#events").textContent = "";
  for (const e of msg.events) addEvent(e);
  onLease(msg.info.lease);
  refreshCpaRuns();
  api("GET", "/api/strategy").then(showStrategy).catch(() => {});
}

function setConn(state, text) { const c = $("#conn"); c.dataset.state = state; c.textContent = text; }

async function refreshInfo() {
  try { applyInfo(await api("GET", "/api/info")); } catch (e) { /* the next event retries */ }
}

/* ---------------------------------------------------------------- the hand's description */

function applyInfo(info) {
  const first = !studio.layout || studio.layout.product !== info.layout.product;
  studio.info = info;
  studio.layout = info.layout;
  $("#product").textContent = `${info.product} (protocol ${info.protocol})`;
  $("#url").textContent = info.url;
  $("#rate").textContent = info.report_rate_hz;
  $("#rate-input").value = info.report_rate_hz || 60;
  $("#main-version").textContent = info.main_version;
  const boards = info.versions ? Object.entries(info.versions.boards)
    .map(([n, v]) => `${n} ${v.firmware} (config ${v.config_version} ${v.config_name}, ${v.config_state})`).join("; ") : "–";
  $("#board-versions").textContent = boards;
  if (first) buildLayout(info.layout);
  buildGestures(info.gestures);
}

function buildLayout(layout) {
  const tbody = $("#joints tbody"); tbody.textContent = "";
  const targets = $("#targets tbody"); targets.textContent = "";
  const cpaJoint = $("#cpa-joint"); cpaJoint.textContent = "";
  layout.joints.forEach((j, i) => {
    const tr = el("tr", { id: `joint-${j.alias}`, "data-finger": j.moves_finger, "data-board": j.finger });
    tr.append(el("td", { text: `${j.alias} ${j.name}` }));
    for (const k of ["mode", "pos", "vel", "cur", "force"]) tr.append(el("td", { class: k, text: "–" }));
    tbody.append(tr);
    const row = el("tr", { id: `target-${j.alias}`, "data-board": j.finger });
    const slider = el("input", { type: "range", step: "any", "data-joint": j.alias, class: "slider" });
    const number = el("input", { type: "number", step: "any", "data-joint": j.alias, class: "value", value: "0" });
    slider.addEventListener("input", () => { number.value = (+slider.value).toFixed(1); if ($("#live-slide").checked) sendJoint(j.alias); });
    number.addEventListener("keydown", (e) => { if (e.key === "Enter") sendJoint(j.alias); });
    const grp = el("input", { type: "checkbox", class: "grp", "data-joint": j.alias });
    const rev = el("input", { type: "checkbox", class: "rev", "data-joint": j.alias });
    grp.addEventListener("change", groupRange); rev.addEventListener("change", groupRange);
    row.append(el("td", {}, grp), el("td", {}, rev));
    row.append(el("td", { text: `${j.alias} ${j.name}` }), el("td", {}, slider), el("td", {}, number),
               el("td", { class: "range muted" }), el("td", {}, el("button", { text: "Send", class: "send", "data-joint": j.alias, onclick: () => sendJoint(j.alias) })));
    targets.append(row);
    cpaJoint.append(el("option", { value: j.alias, text: `${j.alias} ${j.name}` }));
    j.index = i;
  });
  applyMode();
  groupRange();
  buildTactile(layout);
  buildPlots(layout);
  const fingerSel = $("#config-finger"); fingerSel.textContent = "";
  for (const f of layout.fingers) fingerSel.append(el("option", { value: f, text: f }));
  fingerSel.value = layout.fingers.includes("left") ? "left" : layout.fingers[0];
  $("#cpa-joint").value = layout.joints.some((j) => j.alias === "L0") ? "L0" : layout.joints[0].alias;
}

function applyMode() {
  const mode = $("#mode").value;
  for (const j of studio.layout.joints) {
    const lim = j.limits[mode];
    const row = $(`#target-${j.alias}`);
    const [slider, number, send] = [row.querySelector(".slider"), row.querySelector(".value"), row.querySelector(".send")];
    row.querySelector(".range").textContent = lim ? `[${lim.min}, ${lim.max}] ${lim.unit}` : `no ${mode} mode`;
    slider.disabled = number.disabled = send.disabled = !lim;
    if (lim) { slider.min = lim.min; slider.max = lim.max; }
    const s = studio.last;
    const v = mode === "position" && s && s.pos[j.index] !== null ? s.pos[j.index] : 0;
    slider.value = v; number.value = v.toFixed(1);
  }
}

/* The group slider (the vendor's "all, selected, reversed joints"): one value for every joint
 * ticked "group", negated for those ticked "rev"; its range is what all of them accept. */
function groupJoints() {
  const mode = $("#mode").value;
  return studio.layout.joints.filter((j) => j.limits[mode] && $(`#target-${j.alias} .grp`).checked)
    .map((j) => ({ j, rev: $(`#target-${j.alias} .rev`).checked, lim: j.limits[mode] }));
}

function groupRange() {
  const sel = groupJoints(); const slider = $("#group-slider");
  $("#group-unit").textContent = { position: "°", velocity: "°/s", current: "mA", force: "mN" }[$("#mode").value];
  let lo = -Infinity, hi = Infinity;
  for (const { rev, lim } of sel) {
    lo = Math.max(lo, rev ? -lim.max : lim.min); hi = Math.min(hi, rev ? -lim.min : lim.max);
  }
  const ok = sel.length > 0 && lo <= hi;
  slider.disabled = $("#btn-send-group").disabled = !ok;
  $("#group-note").textContent = !sel.length ? "tick joints to move them together" : ok ? `${sel.map((x) => (x.rev ? "−" : "") + x.j.alias).join(" ")}` : "no value suits every ticked joint";
  if (ok) { slider.min = lo; slider.max = hi; if (+slider.value < lo || +slider.value > hi) slider.value = Math.max(lo, Math.min(hi, 0)); }
}

function groupSlide() {
  const v = +$("#group-slider").value; $("#group-value").textContent = v.toFixed(1);
  for (const { j, rev } of groupJoints()) {
    const x = rev ? -v : v;
    $(`#target-${j.alias} .slider`).value = x; $(`#target-${j.alias} .value`).value = x.toFixed(1);
  }
  if ($("#live-slide").checked) sendGroup();
}

function sendGroup() {
  const t = {}; for (const { j } of groupJoints()) t[j.alias] = targetOf(j.alias);
  return Object.keys(t).length ? send(t) : undefined;
}

function buildGestures(g) {
  const box = $("#gestures"); box.textContent = "";
  for (const x of g.valid) box.append(el("button", { text: x.name, title: x.description, "data-gesture": x.name,
    onclick: () => act("#control-error", () => api("POST", "/api/gesture", { name: x.name })) }));
  $("#gesture-note").textContent = `${g.note}; not on this hand: ${g.invalid.join(", ")}`;
}

/* ---------------------------------------------------------------- the lease */

function onLease(l) {
  studio.lease = l;
  const mine = !!studio.page && l.controller === studio.page;
  studio.controls = mine;
  const banner = $("#lease-banner");
  banner.dataset.role = mine ? "control" : "watch";
  let text;
  if (mine) text = "this page controls the hand";
  else if (l.controller) text = "watching: another studio page controls the hand";
  else if (l.hand_role === "other") text = `watching: ${l.holder || "another client"} controls the hand`;
  else text = "watching: nobody controls the hand";
  banner.textContent = text;
  $("#btn-acquire").disabled = mine || !!l.controller || l.hand_role === "other";
  $("#btn-takeover").disabled = mine;
  $("#btn-giveback").disabled = !mine;
  $("#control-set").disabled = !mine;
  $("#control-watch").hidden = mine;
  $("#control-watch").textContent = `This page is ${text}. Take control to command the hand (STOP always works).`;
  for (const b of $$(".needs-control")) b.disabled = !mine;
}

/* ---------------------------------------------------------------- commands */

function targetOf(alias) { return $(`#target-${alias} .value`).value; }

async function send(targets) {
  const mode = $("#mode").value;
  const clean = {};
  for (const [k, v] of Object.entries(targets)) clean[k] = v === "" ? null : Number(v);
  return act("#control-error", () => api("POST", "/api/command", { mode, targets: clean }));
}

function sendJoint(alias) { return send({ [alias]: targetOf(alias) }); }

function sendAll() {
  const mode = $("#mode").value;
  const present = new Set(studio.last ? studio.last.present : []);
  const t = {};
  for (const j of studio.layout.joints) if (j.limits[mode] && present.has(j.finger)) t[j.alias] = targetOf(j.alias);
  return send(t);
}

async function stopAll() {
  try { await api("POST", "/api/stop", {}); notice("STOP sent"); } catch (e) { notice(`STOP failed: ${e.message}`); }
}

function notice(text) {
  const n = $("#notice"); n.textContent = text; n.hidden = false;
  clearTimeout(notice.timer); notice.timer = setTimeout(() => { n.hidden = true; }, 3000);
}

/* ---------------------------------------------------------------- live view */

function addEvent(e) {
  const t = e.t === null || e.t === undefined ? "" : `${e.t.toFixed(3)} s `;
  const li = el("li", { "data-kind": e.kind, text: `${t}${e.kind}: ${e.detail}` });
  const list = $("#events"); list.prepend(li);
  while (list.children.length > 300) list.lastChild.remove();
}

/* DOM writes only where a value changed: a layout of the page per frame is what the websocket
 * handler would otherwise wait behind. */
function setAttr(node, key, value) { const v = String(value); if (node.getAttribute(key) !== v) node.setAttribute(key, v); }
function setText(node, text) { if (node.textContent !== text) node.textContent = text; }
function setData(node, key, value) { const v = String(value); if (node.dataset[key] !== v) node.dataset[key] = v; }

function renderLive() {
  const s = studio.last; const layout = studio.layout;
  if (!s || !layout) return;
  const present = new Set(s.present); const reporting = new Set(s.reporting);
  const chips = $("#fingers");
  if (chips.children.length !== layout.fingers.length) {
    chips.textContent = "";
    for (const f of layout.fingers) chips.append(el("span", { class: "finger-chip", id: `finger-${f}`, text: f }));
  }
  layout.fingers.forEach((f, i) => setData(chips.children[i], "present", !present.has(f) ? "0" : reporting.has(f) ? "1" : "booting"));
  layout.joints.forEach((j, i) => {
    const tr = $(`#joint-${j.alias}`);
    setData(tr, "absent", s.pos[i] === null ? "1" : "0");
    setData($(`#target-${j.alias}`), "absent", present.has(j.finger) ? "0" : "1");
    const c = tr.children;
    setText(c[1], s.mode[i] || "–");
    setText(c[2], fmt(s.pos[i], 2)); setData(c[2], "value", s.pos[i] === null ? "" : s.pos[i]);
    setText(c[3], fmt(s.vel[i], 1)); setText(c[4], fmt(s.cur[i], 0)); setText(c[5], fmt(s.force[i], 0));
  });
  const faults = Object.entries(s.faults).filter(([, v]) => v.length).map(([k, v]) => `${k}: ${v.join(", ")}`);
  setText($("#faults"), faults.length ? `faults — ${faults.join("; ")}` : "");
  const st = studio.stats; const now = performance.now();
  if (!renderLive.statsAt || now - renderLive.statsAt > 250) {  // counters: 4 times a second
    renderLive.statsAt = now;
    const lat = st.latencies.slice(-600).sort((a, b) => a - b);
    const p99 = lat.length ? lat[Math.min(lat.length - 1, Math.ceil(0.99 * lat.length) - 1)] : NaN;
    setText($("#rate-measured"), (st.rateWindow.length / 2).toFixed(0));
    setText($("#stream-stats"), `${st.received} states, ${st.gapsN} dropped by the studio, ${st.gapsSeq} lost before it; latency p99 ${fmt(p99, 1)} ms`);
  }
  renderTactile(s, present);
}

/* the drawing of the hand: palm in the middle, left and right fingers above, the middle finger below */
const FINGER_GEOMETRY = {
  left: { x: 110, y: 120, dir: -1 }, right: { x: 250, y: 120, dir: -1 }, middle: { x: 180, y: 210, dir: 1 },
};
const LINK_LEN = 50; const LINK_W = 34;

function buildTactile(layout) {
  const root = $("#tactile"); root.textContent = "";
  const palm = svg("g", { id: "touch-palm", class: "finger" });
  palm.append(svg("rect", { class: "link", x: 80, y: 120, width: 200, height: 90, rx: 14 }));
  const t = svg("text", { x: 290, y: 170, class: "name" }); t.textContent = "palm"; palm.append(t);
  root.append(palm);
  for (const f of layout.fingers) {
    if (f === "palm") continue;
    const g = FINGER_GEOMETRY[f]; if (!g) continue;
    const grp = svg("g", { id: `touch-${f}`, class: "finger" });
    ["proximal", "distal"].forEach((m, k) => {
      const y0 = g.dir < 0 ? g.y - (k + 1) * (LINK_LEN + 4) : g.y + k * (LINK_LEN + 4);
      grp.append(svg("rect", { class: "link", x: g.x - LINK_W / 2, y: y0, width: LINK_W, height: LINK_LEN, rx: 6, id: `link-${f}_${m}` }));
      const label = svg("text", { x: g.x + LINK_W / 2 + 4, y: y0 + LINK_LEN / 2 + 4, id: `force-${f}_${m}` });
      grp.append(label);
    });
    const name = svg("text", { x: g.x - 18, y: g.dir < 0 ? g.y - 2 * (LINK_LEN + 4) - 6 : g.y + 2 * (LINK_LEN + 4) + 14, class: "name" });
    name.textContent = f; grp.append(name);
    root.append(grp);
  }
  for (const m of layout.modules) root.append(svg("circle", { class: "marker", id: `marker-${m.name}`, r: 0, cx: 0, cy: 0 }));
}

function renderTactile(s, present) {
  for (const m of studio.layout.modules) {
    const marker = $(`#marker-${m.name}`); const d = s.tactile[m.name];
    const grp = $(`#touch-${m.finger}`);
    if (grp && grp.classList.contains("absent") === present.has(m.finger)) grp.classList.toggle("absent", !present.has(m.finger));
    const label = $(`#force-${m.name}`);
    if (!d || d.f === null || d.f < 100) { setAttr(marker, "r", "0"); if (label) setText(label, ""); continue; }
    const r = 3 + 14 * Math.sqrt(Math.min(1, d.f / m.range_mn));
    let cx, cy;
    if (m.palm) {
      cx = 80 + 200 * (d.at[0] === null ? 0.5 : d.at[0]);
      cy = 120 + 90 * (d.at.length > 1 && d.at[1] !== null ? 1 - d.at[1] : 0.5);
    } else {
      const link = $(`#link-${m.name}`); if (!link) continue;
      const x = +link.getAttribute("x"), y = +link.getAttribute("y");
      const g = FINGER_GEOMETRY[m.finger];
      const frac = d.at[0] === null ? 0.5 : d.at[0];
      cx = x + LINK_W / 2;
      cy = g.dir < 0 ? y + LINK_LEN * (1 - frac) : y + LINK_LEN * frac;  // 0 at the module's base
    }
    setAttr(marker, "cx", cx.toFixed(1)); setAttr(marker, "cy", cy.toFixed(1)); setAttr(marker, "r", r.toFixed(1));
    if (label) setText(label, `${(d.f / 1000).toFixed(2)} N`);
  }
}

function buildPlots(layout) {
  const box = $("#plots"); box.textContent = ""; studio.plots = [];
  const width = Math.max(480, box.clientWidth - 10);
  for (const [key, title, unit] of QUANTITIES) {
    const div = el("div", { id: `plot-${key}` });
    box.append(el("div", { class: "plot-title", text: `${title} (${unit})` }), div);
    const series = [{ label: "t (s)" }];
    layout.joints.forEach((j, i) => series.push({ label: j.alias, stroke: COLORS[i % COLORS.length], width: 1.5, spanGaps: false }));
    const u = new uPlot({ width, height: 150, series, legend: { live: false },
      scales: { x: { time: false } }, axes: [{}, { size: 50 }] }, [[], ...layout.joints.map(() => [])], div);
    studio.plots.push([key, u]);
  }
}

function renderPlots() {
  const b = studio.buf; if (!b.t.length) return;
  const tEnd = b.t[b.t.length - 1]; const from = tEnd - studio.windowS;
  let i0 = 0; while (i0 < b.t.length && b.t[i0] < from) i0++;
  const t = b.t.slice(i0);
  for (const [key, u] of studio.plots) {
    const rows = b[key].slice(i0);
    const data = [t];
    for (let j = 0; j < studio.layout.joints.length; j++) data.push(rows.map((r) => r[j]));
    u.setData(data);
  }
}

/* Redraw at most RENDER_HZ times a second, and the plots only while the Live tab shows: drawing
 * four canvases costs the page's one thread the time its websocket handler needs (every state is
 * still buffered as it arrives, so nothing is lost by drawing less often). */
const RENDER_HZ = 30;
let lastRender = 0;
function frame(now) {
  if (studio.dirty && now - lastRender >= 1000 / RENDER_HZ - 1) {
    studio.dirty = false; lastRender = now;
    try {
      // the plots first: uPlot reads the layout, and after the DOM writes of renderLive that
      // read would force a layout of the whole page in every frame
      if ($("#tab-live").classList.contains("active")) renderPlots();
      renderLive();
    } catch (e) { console.error(e); }
  }
  requestAnimationFrame(frame);
}

/* ---------------------------------------------------------------- strategies */

function showStrategy(s) {
  studio.strategy = s;
  $("#strategy-state").textContent = s.state;
  $("#strategy-progress").textContent = s.state === "running" || s.state === "paused"
    ? `node ${s.step + 1}/${s.steps.length}, pass ${s.rep + 1}${s.repeat ? "/" + s.repeat : ""}` : "";
  if (s.error) $("#strategy-error").textContent = s.error;
  const tb = $("#strategy-steps tbody"); tb.textContent = "";
  s.steps.forEach((st, i) => {
    const tr = el("tr", { class: i === s.step ? "current" : "" });
    tr.append(el("td", { text: st.name }), el("td", { text: st.mode }),
      el("td", { text: Object.entries(st.targets).map(([k, v]) => `${k}=${v.toFixed(1)}`).join(" ") }),
      el("td", { text: (st.duration_s * 1000).toFixed(0) }));
    tb.append(tr);
  });
}

async function loadStrategy() {
  let doc;
  try { doc = JSON.parse($("#strategy-text").value); } catch (e) { showError("#strategy-error", new Error(`not valid JSON: ${e.message}`)); return; }
  const name = $("#strategy-file").files[0] ? $("#strategy-file").files[0].name : "pasted";
  const s = await act("#strategy-error", () => api("POST", "/api/strategy/load", { document: doc, name }));
  if (s) showStrategy(s);
}

/* ---------------------------------------------------------------- config */

const shown = (v) => (typeof v === "number" ? +v.toPrecision(7) : v);

async function readConfig() {
  const f = $("#config-finger").value;
  const c = await act("#config-error", () => api("GET", `/api/config/${f}`));
  if (!c) return;
  studio.config = c;
  const tb = $("#config-table tbody"); tb.textContent = "";
  for (const [name, raw] of Object.entries(c.values)) {
    const p = c.params[name]; const v = shown(raw);
    c.values[name] = v;  // float32 values to 7 significant digits: what the board stores
    const input = el("input", { type: "number", step: "any", value: v, "data-param": name });
    if (p.access !== "rw") input.disabled = true;
    const tr = el("tr", { "data-param": name });
    input.addEventListener("input", () => tr.classList.toggle("changed", Number(input.value) !== c.values[name]));
    tr.append(el("td", { text: name }), el("td", {}, input), el("td", { text: String(v) }), el("td", { text: p.unit }),
      el("td", { text: `${shown(p.min)} … ${shown(p.max)}` }), el("td", { text: String(shown(p.default)) }), el("td", { class: "what", text: p.description }));
    tb.append(tr);
  }
  $("#config-diff").textContent = c.factory_diff.length
    ? `differs from the factory: ${c.factory_diff.map((d) => `${d.name} ${d.value} (factory ${d.was})`).join(", ")}` : "all factory defaults";
}

function editedConfig(onlyChanged) {
  const out = {};
  for (const input of $$("#config-table input[data-param]")) {
    if (input.disabled) continue;
    const name = input.dataset.param; const v = input.value === "" ? null : Number(input.value);
    if (!onlyChanged || !studio.config || v !== studio.config.values[name]) out[name] = v;
  }
  return out;
}

function download(name, text, type) {
  const a = el("a", { href: URL.createObjectURL(new Blob([text], { type })), download: name });
  document.body.append(a); a.click(); a.remove();
}

/* ---------------------------------------------------------------- CPA */

const LOOP_UNITS = { position: "°", velocity: "°/s", current: "mA", force: "mN" };

async function refreshCpaRuns() {
  try {
    const r = await api("GET", "/api/cpa/runs");
    studio.cpaRuns = r.runs;
    if (r.runs.length && !studio.cpaShown.size) studio.cpaShown.add(r.runs[r.runs.length - 1].id);
    showCpa();
  } catch (e) { /* shown on the next run */ }
}

function showCpa() {
  const tb = $("#cpa-runs tbody"); tb.textContent = "";
  for (const r of studio.cpaRuns.slice().reverse()) {
    const m = r.metrics || {};
    const cb = el("input", { type: "checkbox" }); cb.checked = studio.cpaShown.has(r.id);
    cb.addEventListener("change", () => { if (cb.checked) studio.cpaShown.add(r.id); else studio.cpaShown.delete(r.id); drawCpa(); });
    const tr = el("tr", { id: `cpa-run-${r.id}`, "data-run": r.id });
    const cell = (k, v, d) => { const td = el("td", { class: k, text: r.metrics ? fmt(v, d) : "–" }); td.dataset.value = v === null || v === undefined ? "" : v; return td; };
    tr.append(el("td", {}, cb), el("td", { text: r.id }), el("td", { text: r.joint }), el("td", { text: r.loop }),
      el("td", { text: `${fmt(r.y0, 1)} → ${r.target} ${r.unit}` }),
      cell("rise", m.rise_time_s, 3), cell("peak", m.peak_time_s, 3), cell("overshoot", m.overshoot_pct, 1),
      cell("settling", m.settling_time_s, 3), cell("static", m.static_error, 2),
      el("td", { class: "muted", text: Object.entries(r.gains).map(([k, v]) => `${k}=${+v.toPrecision(3)}`).join(" ") }),
      el("td", {}, el("a", { href: `/api/cpa/runs/${r.id}.csv${TOKEN ? "?token=" + TOKEN : ""}`, text: "CSV" })));
    if (r.error) tr.title = r.error;
    tb.append(tr);
  }
  drawCpa();
}

async function drawCpa() {
  const box = $("#cpa-plot");
  const shown = studio.cpaRuns.filter((r) => studio.cpaShown.has(r.id));
  box.textContent = "";
  if (!shown.length) return;
  const full = await Promise.all(shown.map((r) => api("GET", `/api/cpa/runs/${r.id}`)));
  // one time axis (s from each run's step) on a common grid: uPlot wants aligned x values
  const xs = Array.from(new Set(full.flatMap((r) => r.t.map((t) => +(t - r.t0).toFixed(4))))).sort((a, b) => a - b);
  const data = [xs];
  const series = [{ label: "t (s)" }];
  full.forEach((r, i) => {
    const map = new Map(r.t.map((t, k) => [+(t - r.t0).toFixed(4), r.y[k]]));
    data.push(xs.map((x) => (map.has(x) ? map.get(x) : null)));
    series.push({ label: `run ${r.id} (${r.joint} ${r.loop})`, stroke: COLORS[i % COLORS.length], width: 1.5, spanGaps: true });
    data.push(xs.map(() => r.target));
    series.push({ label: `target ${r.id}`, stroke: COLORS[i % COLORS.length], dash: [4, 4], width: 1 });
  });
  const marks = full[full.length - 1];
  const u = new uPlot({ width: Math.max(480, box.clientWidth || 700), height: 300, series, scales: { x: { time: false } },
    hooks: { draw: [(u) => drawMarks(u, marks)] } }, data, box);
  studio.cpaPlot = u;
}

function drawMarks(u, r) {
  const m = r.metrics; if (!m) return;
  const ctx = u.ctx; ctx.save();
  const line = (t, label, color) => {
    if (t === null || t === undefined) return;
    const x = u.valToPos(t, "x", true);
    ctx.strokeStyle = color; ctx.setLineDash([3, 3]); ctx.beginPath();
    ctx.moveTo(x, u.bbox.top); ctx.lineTo(x, u.bbox.top + u.bbox.height); ctx.stroke();
    ctx.fillStyle = color; ctx.fillText(label, x + 3, u.bbox.top + 12);
  };
  line(m.peak_time_s, `peak ${fmt(m.peak_time_s, 3)} s, +${fmt(m.overshoot_pct, 1)} %`, "#b91c1c");
  line(m.settling_time_s, `settled ${fmt(m.settling_time_s, 3)} s`, "#15803d");
  const band = Math.abs(m.step) * m.band;
  ctx.setLineDash([]); ctx.fillStyle = "rgba(21,128,61,.08)";
  const y1 = u.valToPos(r.target + band, "y", true), y2 = u.valToPos(r.target - band, "y", true);
  ctx.fillRect(u.bbox.left, Math.min(y1, y2), u.bbox.width, Math.abs(y2 - y1));
  ctx.restore();
}

async function runCpa() {
  const body = { joint: $("#cpa-joint").value, loop: $("#cpa-loop").value, target: Number($("#cpa-target").value),
    duration_s: Number($("#cpa-duration").value), band: Number($("#cpa-band").value) / 100 };
  $("#btn-cpa-run").disabled = true;
  try {
    const r = await act("#cpa-error", () => api("POST", "/api/cpa/run", body));
    if (r) { studio.cpaShown.add(r.id); if (r.error) showError("#cpa-error", new Error(r.error)); await refreshCpaRuns(); }
  } finally { $("#btn-cpa-run").disabled = !studio.controls; }
}

async function readGains() {
  const r = await act("#cpa-error", () => api("GET", `/api/cpa/gains?joint=${$("#cpa-joint").value}&loop=${$("#cpa-loop").value}`));
  if (r) for (const input of $$("#cpa-gains input")) input.value = r.gains[input.dataset.gain] ?? "";
}

async function writeGains() {
  const gains = {};
  for (const input of $$("#cpa-gains input")) if (input.value !== "") gains[input.dataset.gain] = Number(input.value);
  const r = await act("#cpa-error", () => api("POST", "/api/cpa/gains", { joint: $("#cpa-joint").value, loop: $("#cpa-loop").value, gains }));
  if (r) notice("gains written (not saved to flash)");
}

/* ---------------------------------------------------------------- bus */

const sigText = (sig) => typeof sig === "string" ? sig
  : Object.entries(sig).map(([k, v]) => `${k}=${typeof v === "number" ? +v.toPrecision(4) : v}`).join(" ");

async function refreshBus() {
  let b;
  try { b = await api("GET", "/api/bus"); } catch (e) { $("#bus-status").textContent = e.message; return; }
  if (!b.available) { $("#bus-status").textContent = `Bus view ${b.reason}.`; $("#bus-view").hidden = true; return; }
  $("#bus-view").hidden = false;
  $("#bus-status").textContent = `${b.source}: ${b.bitrate / 1000} kbit/s, load ${b.load_pct.toFixed(1)} %, ${b.frames} frames, ${b.error_frames} error frames (${b.error_frames_per_s.toFixed(1)}/s)`;
  const mt = $("#bus-messages tbody"); mt.textContent = "";
  for (const m of b.messages) mt.append(el("tr", {}, el("td", { text: m.name }), el("td", { text: `0x${m.id.toString(16).toUpperCase()}` }),
    el("td", { text: m.count }), el("td", { text: m.rate_hz.toFixed(1) }), el("td", { text: m.load_pct.toFixed(2) }),
    el("td", { class: "muted", text: sigText(m.signals) })));
  const nt = $("#bus-nodes tbody"); nt.textContent = "";
  for (const n of b.nodes || []) nt.append(el("tr", { "data-state": n.state }, el("td", { text: n.name }), el("td", { text: n.state }), el("td", { text: n.tec }), el("td", { text: n.rec })));
  const ft = $("#bus-frames tbody"); ft.textContent = "";
  for (const f of b.recent.slice().reverse()) ft.append(el("tr", {}, el("td", { text: f.t.toFixed(4) }), el("td", { text: f.name }), el("td", { text: f.data }), el("td", { class: "muted", text: sigText(f.signals) })));
}

/* ---------------------------------------------------------------- wiring */

function wire() {
  for (const b of $$("#tabs button")) b.addEventListener("click", () => {
    $$("#tabs button").forEach((x) => x.classList.toggle("active", x === b));
    $$(".tab").forEach((t) => t.classList.toggle("active", t.id === `tab-${b.dataset.tab}`));
    if (b.dataset.tab === "cpa") drawCpa();
    studio.dirty = true;
  });
  $("#btn-stop").addEventListener("click", stopAll);
  document.addEventListener("keydown", (e) => { if (e.key === "Escape") stopAll(); });
  $("#btn-acquire").addEventListener("click", () => act("#control-error", async () => onLease(await api("POST", "/api/lease/acquire", {}))).then(() => { if ($("#control-error").textContent) notice($("#control-error").textContent); }));
  $("#btn-takeover").addEventListener("click", () => act("#control-error", async () => onLease(await api("POST", "/api/lease/acquire", { take_over: true }))));
  $("#btn-giveback").addEventListener("click", () => act("#control-error", async () => onLease(await api("POST", "/api/lease/release", {}))));
  $("#mode").addEventListener("change", () => { applyMode(); groupRange(); });
  $("#group-slider").addEventListener("input", groupSlide);
  $("#btn-send-group").addEventListener("click", sendGroup);
  $("#btn-save-log").addEventListener("click", () => {
    const lines = Array.from($("#events").children).reverse().map((li) => li.textContent);
    download(`dorahand-events-${new Date().toISOString().replace(/[:.]/g, "-")}.txt`, lines.join("\n") + "\n", "text/plain");
  });
  $("#btn-send-all").addEventListener("click", sendAll);
  $("#btn-reset").addEventListener("click", () => act("#control-error", () => api("POST", "/api/reset", {})));
  $("#btn-release").addEventListener("click", () => act("#control-error", () => api("POST", "/api/release", {})));
  $("#btn-rate").addEventListener("click", () => act("#control-error", () => api("POST", "/api/report-rate", { hz: Number($("#rate-input").value) })));
  $("#window-s").addEventListener("change", () => { studio.windowS = Number($("#window-s").value); studio.dirty = true; });
  $("#strategy-file").addEventListener("change", async () => { const f = $("#strategy-file").files[0]; if (f) { $("#strategy-text").value = await f.text(); loadStrategy(); } });
  $("#btn-strategy-load").addEventListener("click", loadStrategy);
  $("#btn-strategy-run").addEventListener("click", () => act("#strategy-error", async () => showStrategy(await api("POST", "/api/strategy/run", { repeat: Number($("#strategy-repeat").value) }))));
  $("#btn-strategy-pause").addEventListener("click", () => act("#strategy-error", async () => showStrategy(await api("POST", "/api/strategy/pause", {}))));
  $("#btn-strategy-resume").addEventListener("click", () => act("#strategy-error", async () => showStrategy(await api("POST", "/api/strategy/resume", {}))));
  $("#btn-strategy-stop").addEventListener("click", () => act("#strategy-error", async () => showStrategy(await api("POST", "/api/strategy/stop", {}))));
  $("#btn-config-read").addEventListener("click", readConfig);
  $("#btn-config-diff").addEventListener("click", async () => {
    const f = $("#config-finger").value;
    const d = await act("#config-error", () => api("POST", `/api/config/${f}/diff`, { values: editedConfig(false) }));
    if (d) $("#config-diff").textContent = d.changes.length ? `writing would change: ${d.changes.map((c) => `${c.name} ${c.was} → ${c.value} ${c.unit}`).join(", ")}` : "the board holds these values";
  });
  $("#btn-config-write").addEventListener("click", async () => {
    const f = $("#config-finger").value;
    const values = editedConfig($("#config-only-changed").checked);
    const r = await act("#config-error", () => api("POST", `/api/config/${f}/write`, { values, save: $("#config-save").checked }));
    if (r) { notice(`configuration written to ${f}${$("#config-save").checked ? " and saved" : ""}`); readConfig(); }
  });
  $("#btn-config-save").addEventListener("click", async () => {
    const f = $("#config-finger").value;
    const doc = await act("#config-error", () => api("POST", `/api/config/${f}/document`, { values: editedConfig(false) }));
    if (doc) download(`${f}-config.json`, JSON.stringify(doc, null, 2) + "\n", "application/json");
  });
  $("#config-load").addEventListener("change", async () => {
    const file = $("#config-load").files[0]; if (!file) return;
    let doc; try { doc = JSON.parse(await file.text()); } catch (e) { showError("#config-error", new Error(`not valid JSON: ${e.message}`)); return; }
    const c = await act("#config-error", () => api("POST", "/api/config/parse", { document: doc }));
    if (!c) return;
    if (!studio.config) await readConfig();
    for (const [name, v] of Object.entries(c.values)) {
      const input = $(`#config-table input[data-param="${name}"]`);
      if (input) { input.value = v; input.dispatchEvent(new Event("input")); }
    }
    notice(`loaded ${Object.keys(c.values).length} values from ${file.name}: Diff, then Write`);
  });
  $("#btn-rtkp").addEventListener("click", async () => {
    const r = await act("#config-error", () => api("GET", `/api/rtkp/${$("#config-finger").value}`));
    if (r) $("#rtkp").textContent = `runtime key parameters of ${r.finger}: ` + Object.entries(r.values).map(([k, v]) => `${k} = ${+v.toPrecision(4)}`).join(", ");
  });
  $("#cpa-loop").addEventListener("change", () => { $("#cpa-unit").textContent = LOOP_UNITS[$("#cpa-loop").value]; });
  $("#btn-cpa-run").addEventListener("click", runCpa);
  $("#btn-gains-read").addEventListener("click", readGains);
  $("#btn-gains-write").addEventListener("click", writeGains);
  refreshBus();
  setInterval(() => { if ($("#tab-bus").classList.contains("active")) refreshBus(); }, 1000);
  api("GET", "/api/stability").then((b) => { $("#stability-status").textContent = b.reason; }).catch(() => {});
}

wire();
connect();
requestAnimationFrame(frame);
