// mrtm explore: draws the views the server computes (mrtm.traces.views).
// The URL's hash names the view: #step=K (a trace), #path=0.3.1 (a scenario), &as=P.
"use strict";

let view = null;
let step = 0;

function hashParams() {
  const out = {};
  for (const part of location.hash.replace(/^#/, "").split("&")) {
    if (!part) continue;
    const [k, v] = part.split("=");
    try {
      out[decodeURIComponent(k)] = decodeURIComponent(v || "");
    } catch (e) {
      showError(`ignored a malformed part of the address: ${part}`);
    }
  }
  return out;
}

function setHash(params) {
  const text = Object.entries(params)
    .filter(([, v]) => v !== "" && v !== undefined && v !== null)
    .map(([k, v]) => `${encodeURIComponent(k)}=${encodeURIComponent(v)}`).join("&");
  if (location.hash.replace(/^#/, "") !== text) location.hash = text;
}

function el(tag, attrs, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (k === "class") e.className = v; else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c);
  return e;
}

function showError(text) {
  const box = document.getElementById("error");
  box.hidden = !text;
  box.textContent = text || "";
}

async function load() {
  const p = hashParams();
  const query = new URLSearchParams();
  if (p.path) query.set("path", p.path);
  if (p.as) query.set("as", p.as);
  const res = await fetch(`/api/view?${query}`);
  const data = await res.json();
  if (!res.ok) { showError(data.error); return; }
  showError("");
  view = data;
  const last = view.steps.length - 1;
  step = view.mode === "scenario" ? last : Math.min(Math.max(parseInt(p.step || "0", 10) || 0, 0), last);
  draw();
}

function draw() {
  const s = view.steps[step];
  const last = view.steps.length - 1;
  document.body.dataset.mode = view.mode;
  document.body.dataset.step = String(step);
  document.getElementById("title").textContent = view.mode === "trace"
    ? `${view.source}: ${view.property} under ${view.profile}`
    : `scenario ${view.scenario} under ${view.profile}`;
  let summary = view.mode === "trace"
    ? `${view.verdict}` + (view.violated_at !== null && view.violated_at !== undefined ? ` at step ${view.violated_at}` : "")
    : `${view.path.length} actions chosen; ${view.enabled.length} enabled now`;
  if (view.loop !== null && view.loop !== undefined) summary += `; a lasso: steps ${view.loop}.. repeat forever`;
  if (view.compared_with) {
    summary += `; replayed as ${view.profile} (the trace's rule: ${view.compared_with}); ` +
      (view.diverges_at === null ? "the beliefs never diverge" : `the beliefs diverge at state ${view.diverges_at}`);
  }
  document.getElementById("summary").textContent = summary + ` (${view.n} robots, ${view.treasures} treasure(s), ${view.chargers} charger(s))` +
    (view.notes && view.notes.length ? `. Note: ${view.notes.join("; ")}.` : "");
  document.getElementById("position").textContent = `${step} / ${last}`;
  const scrub = document.getElementById("scrubber");
  scrub.max = String(last);
  scrub.value = String(step);
  document.getElementById("step-no").textContent = view.world === "sim" ? `(state ${step})` : s.step < 0 ? "start" : String(s.step);
  document.getElementById("action").textContent = s.action;
  document.getElementById("step-facts").textContent =
    `iteration ${s.iteration}, clock ${s.clock}, links ${s.links.map(l => l.join("-")).join(" ") || "none"}, ` +
    `${s.disagreements} wrong belief(s)`;
  const viol = document.getElementById("violation");
  viol.hidden = !s.violated.length;
  viol.textContent = s.violated.length
    ? `violated here: ${s.violated.join(", ")}` + (s.first_violation ? ` (the trace's ${view.property}: first violation)` : "") +
      ". " + s.violated.map(p => `${p}: ${view.descriptions[p] || ""}`).join(" ")
    : "";
  drawBeliefs(s);
  drawExchange(s);
  drawEnabled();
  drawArena(s);
  drawMonitors(s);
  const sel = document.getElementById("as");
  if (!sel.options.length) {
    sel.append(el("option", { value: "" }, "(its own rule)"));
    for (const name of view.profiles) sel.append(el("option", { value: name }, name));
  }
  sel.value = view.compared_with ? view.profile : "";
  document.getElementById("as-label").hidden = view.mode !== "trace" || view.world === "sim";
  document.getElementById("back").hidden = view.mode !== "scenario";
  document.getElementById("find").hidden = view.mode !== "scenario";
  for (const id of ["first", "prev", "next", "last", "scrubber"]) {
    document.getElementById(id).disabled = view.mode !== "trace";
  }
}

function drawBeliefs(s) {
  const t = document.getElementById("beliefs");
  t.replaceChildren();
  const head = el("tr", {}, el("th", {}, "R \\ S"));
  for (let m = 0; m < view.n; m++) head.append(el("th", {}, `robot ${m}`));
  t.append(head);
  s.cells.forEach((row, r) => {
    const tr = el("tr", {}, el("th", {}, `robot ${r}`));
    row.forEach((c, m) => {
      const cls = [s.wrong[r][m] ? "wrong" : "", s.changed[r][m] ? "changed" : ""].join(" ").trim();
      tr.append(el("td", { class: cls, "data-r": r, "data-s": m }, c + (s.wrong[r][m] ? " *" : "")));
    });
    t.append(tr);
  });
}

function drawExchange(s) {
  const panel = document.getElementById("exchange-panel");
  panel.hidden = !s.exchange;
  if (!s.exchange) return;
  const [i, j] = s.exchange.robots;
  const t = document.getElementById("exchange");
  t.replaceChildren(el("tr", {}, el("th", {}, "about"), el("th", {}, `robot ${i} before`),
    el("th", {}, `robot ${j} before`), el("th", {}, "they differ in"),
    el("th", {}, `robot ${i} after`), el("th", {}, `robot ${j} after`)));
  for (const slot of s.exchange.slots) {
    const [a, b] = slot.before, [x, y] = slot.after;
    t.append(el("tr", {}, el("th", {}, `robot ${slot.about}`),
      el("td", {}, `${a.cell} (p${a.priority}, d${a.distance})`),
      el("td", {}, `${b.cell} (p${b.priority}, d${b.distance})`),
      el("td", {}, (slot.differ_in.join(", ") || "nothing") + (slot.contested ? "; contested pick" : "")),
      el("td", { class: slot.changed[0] ? "changed" : "" }, x.cell),
      el("td", { class: slot.changed[1] ? "changed" : "" }, y.cell)));
  }
  if (s.exchange.pick_conflict) {
    t.append(el("tr", {}, el("td", { colspan: "6" }, `robots ${i} and ${j} both pick the same treasure: the rule decides who keeps it`)));
  }
}

function drawEnabled() {
  const panel = document.getElementById("enabled-panel");
  panel.hidden = view.mode !== "scenario";
  if (view.mode !== "scenario") return;
  const box = document.getElementById("enabled");
  box.replaceChildren();
  view.enabled.forEach((name, k) => {
    const b = el("button", { "data-index": k }, name);
    b.addEventListener("click", () => setHash({ path: [...view.path, k].join(".") }));
    box.append(b);
  });
}

const NS = "http://www.w3.org/2000/svg";

function svgEl(tag, attrs, text) {
  const e = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

// The simulator's arena in metres: places, the robots' poses, links, and a dashed
// line from each robot to where its own receipt sends it.
function drawPhysical(svg, s) {
  const a = view.arena;
  const W = 320, H = 240, pad = 12;
  const sx = (W - 2 * pad) / (a.x[1] - a.x[0]), sy = (H - 2 * pad) / (a.y[1] - a.y[0]);
  const k = Math.min(sx, sy);
  const X = x => pad + (x - a.x[0]) * k, Y = y => H - pad - (y - a.y[0]) * k;
  svg.setAttribute("data-world", "sim");
  svg.append(svgEl("rect", { x: X(a.x[0]), y: Y(a.y[1]), width: (a.x[1] - a.x[0]) * k,
    height: (a.y[1] - a.y[0]) * k, fill: "none", stroke: "#999" }));
  for (const p of a.places) {
    const mark = { treasure: "#e69f00", charger: "#0072b2", collection: "#009e73" }[p.kind];
    svg.append(svgEl("rect", { x: X(p.x) - 7, y: Y(p.y) - 7, width: 14, height: 14, fill: mark,
      "data-place": `${p.kind}-${p.id}` }));
    svg.append(svgEl("text", { x: X(p.x), y: Y(p.y) - 10, "text-anchor": "middle", "font-size": "11" },
      { treasure: "T", charger: "C", collection: "drop" }[p.kind] + (p.kind === "collection" ? "" : p.id)));
  }
  for (const [i, j] of s.links) {
    svg.append(svgEl("line", { x1: X(s.poses[i][0]), y1: Y(s.poses[i][1]), x2: X(s.poses[j][0]),
      y2: Y(s.poses[j][1]), stroke: "#0072b2", "stroke-width": "2" }));
  }
  s.poses.forEach((xy, r) => {
    const h = s.heading[r];
    if (h) {
      svg.append(svgEl("line", { x1: X(xy[0]), y1: Y(xy[1]), x2: X(h[0]), y2: Y(h[1]),
        stroke: "#555", "stroke-dasharray": "4 3" }));
    }
    svg.append(svgEl("circle", { cx: X(xy[0]), cy: Y(xy[1]), r: 9, fill: s.robots[r].silent ? "#bbb" : "#fff",
      stroke: "#111", "data-robot": r }));
    svg.append(svgEl("text", { x: X(xy[0]), y: Y(xy[1]) + 4, "text-anchor": "middle", "font-size": "11",
      "font-weight": "bold" }, String(r)));
  });
}

function drawArena(s) {
  const svg = document.getElementById("arena");
  const ns = NS;
  svg.replaceChildren();
  if (view.world === "sim") { drawPhysical(svg, s); return; }
  const pos = s.robots.map((_, k) => {
    const a = -Math.PI / 2 + 2 * Math.PI * k / view.n;
    return [160 + 80 * Math.cos(a), 105 + 70 * Math.sin(a)];
  });
  for (const [a, b] of s.links) {
    const line = document.createElementNS(ns, "line");
    line.setAttribute("x1", pos[a][0]); line.setAttribute("y1", pos[a][1]);
    line.setAttribute("x2", pos[b][0]); line.setAttribute("y2", pos[b][1]);
    line.setAttribute("stroke", "#0072b2"); line.setAttribute("stroke-width", "3");
    svg.append(line);
  }
  s.robots.forEach((r, k) => {
    const c = document.createElementNS(ns, "circle");
    c.setAttribute("cx", pos[k][0]); c.setAttribute("cy", pos[k][1]); c.setAttribute("r", "22");
    c.setAttribute("fill", r.silent ? "#bbb" : "#fff"); c.setAttribute("stroke", "#111");
    svg.append(c);
    // the id inside the circle, the own task beneath it: labels never overlap the links' ends
    const id = document.createElementNS(ns, "text");
    id.setAttribute("x", pos[k][0]); id.setAttribute("y", pos[k][1] + 6);
    id.setAttribute("text-anchor", "middle"); id.setAttribute("font-size", "18");
    id.setAttribute("font-weight", "bold");
    id.textContent = String(k);
    svg.append(id);
    const task = document.createElementNS(ns, "text");
    task.setAttribute("x", pos[k][0]); task.setAttribute("y", pos[k][1] + 40);
    task.setAttribute("text-anchor", "middle"); task.setAttribute("font-size", "14");
    task.setAttribute("paint-order", "stroke"); task.setAttribute("stroke", "#fff");
    task.setAttribute("stroke-width", "4");
    task.textContent = r.silent ? `${r.own} (silent)` : r.own;
    svg.append(task);
  });
}

function drawMonitors(s) {
  const ul = document.getElementById("monitors");
  ul.replaceChildren();
  const bad = new Set(s.violated);
  if (view.world !== "sim") {  // the simulator's monitor reports the violation only
    ul.append(el("li", {}, `waiting (iterations IDLE on an orphaned treasure): ${s.waiting.join(", ")}`));
    ul.append(el("li", {}, `stable window (iterations): ${s.stable_window}`));
  }
  const firsts = view.steps.map((x, k) => [k, x.violated]).filter(([, v]) => v.length);
  for (const name of [...bad]) ul.append(el("li", { class: "bad" }, `${name}: violated at this step`));
  if (firsts.length && !bad.size) {
    const [k, v] = firsts[0];
    ul.append(el("li", {}, `first violation in this run: ${v.join(", ")} at state ${k}`));
  }
}

function go(k) {
  if (!view || view.mode !== "trace") return;
  step = Math.min(Math.max(k, 0), view.steps.length - 1);
  const p = hashParams();
  p.step = String(step);
  setHash(p);
  draw();
}

document.getElementById("first").addEventListener("click", () => go(0));
document.getElementById("prev").addEventListener("click", () => go(step - 1));
document.getElementById("next").addEventListener("click", () => go(step + 1));
document.getElementById("last").addEventListener("click", () => go(view.steps.length - 1));
document.getElementById("scrubber").addEventListener("input", (e) => go(parseInt(e.target.value, 10)));
document.getElementById("as").addEventListener("change", (e) => {
  const p = hashParams(); p.as = e.target.value; setHash(p);
});
document.getElementById("back").addEventListener("click", () => {
  setHash({ path: view.path.slice(0, -1).join(".") });
});
document.getElementById("find").addEventListener("click", async () => {
  const button = document.getElementById("find");
  button.disabled = true; button.textContent = "searching...";
  const res = await fetch(`/api/find?path=${view.path.join(".")}`);
  const data = await res.json();
  button.disabled = false; button.textContent = "find a counterexample from here";
  if (!res.ok) { showError(data.error); return; }
  if (!data.found) {
    showError(data.exhausted
      ? `no violation is reachable from here (all ${data.states} states searched)`
      : `no violation within ${data.states} states from here (the search's budget; not exhaustive)`);
    return;
  }
  setHash({ path: data.path.join(".") });
});
document.addEventListener("keydown", (e) => {
  // a focused slider or menu handles its own keys (the slider would step twice)
  if (!view || e.target.tagName === "SELECT" || e.target.tagName === "INPUT") return;
  if (e.key === "ArrowRight") go(step + 1);
  else if (e.key === "ArrowLeft") go(step - 1);
  else if (e.key === "Home") go(0);
  else if (e.key === "End") go(view.steps.length - 1);
  else if (e.key === "Backspace" && view && view.mode === "scenario") setHash({ path: view.path.slice(0, -1).join(".") });
});
window.addEventListener("hashchange", () => {
  const p = hashParams();
  if (view && view.mode === "trace" && (p.as || "") === (view.compared_with ? view.profile : "")) {
    go(parseInt(p.step || "0", 10) || 0);
  } else {
    load();
  }
});
load();
