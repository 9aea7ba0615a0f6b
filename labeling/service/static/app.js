// The labelling page: asks for the token once, then shows one unit of work at a time.
"use strict";

const TOKEN_KEY = "coactive.token";
const $ = (id) => document.getElementById(id);
let token = localStorage.getItem(TOKEN_KEY);
let mode = ["likert", "rerank", "pairwise"].includes(location.hash.slice(1))
  ? location.hash.slice(1) : "likert";
let current = null;   // the unit on screen (the /api/next answer)
let busy = false;     // a POST is in flight: ignore keys and clicks
let syncTimer = null;

function detailText(data) {
  if (!data) return "";
  const d = data.detail;
  if (Array.isArray(d)) return d.map((e) => `${(e.loc || []).slice(1).join(".")}: ${e.msg}`).join("; ");
  return typeof d === "string" ? d : JSON.stringify(d);
}

async function api(method, path, body) {
  const opts = { method, headers: { Authorization: `Bearer ${token}` } };
  if (body !== undefined) {
    opts.headers["Content-Type"] = "application/json";
    opts.body = JSON.stringify(body);
  }
  const res = await fetch(path, opts);
  let data = null;
  if (res.status !== 204) { try { data = await res.json(); } catch (e) { data = null; } }
  if (res.status === 401) { askToken("Your token was not accepted: " + detailText(data)); }
  return { status: res.status, data };
}

function setStatus(text, isError = false) {
  const s = $("status");
  s.textContent = text;
  s.className = isError ? "error" : "";
}

function askToken(message = "") {
  $("login-error").textContent = message;
  const dlg = $("login");
  if (!dlg.open) dlg.showModal();
  $("token-input").focus();
}

$("login-form").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const candidate = $("token-input").value.trim();
  if (!candidate) return;
  const res = await fetch("/api/me", { headers: { Authorization: `Bearer ${candidate}` } });
  if (res.status !== 200) {
    let data = null; try { data = await res.json(); } catch (e) { /* not JSON */ }
    $("login-error").textContent = "That token was not accepted. " + detailText(data);
    return;
  }
  const me = await res.json();
  token = candidate;
  localStorage.setItem(TOKEN_KEY, token);
  $("login").close();
  start(me);
});

$("logout").addEventListener("click", () => {
  localStorage.removeItem(TOKEN_KEY);
  token = null;
  $("token-input").value = "";
  askToken();
});

function showView(name) {
  for (const v of ["likert", "rerank", "pairwise"]) $("view-" + v).classList.toggle("hidden", v !== name);
  $("done").classList.toggle("hidden", name !== "done");
  $("context").classList.toggle("hidden", name === "done");
  for (const b of document.querySelectorAll(".mode")) b.classList.toggle("active", b.dataset.mode === mode);
}

function showContext(u) {
  $("item").textContent = u.item;
  const chips = $("attributes");
  chips.replaceChildren();
  const attrs = u.attributes.length ? u.attributes : ["no special care"];
  for (const a of attrs) {
    const c = document.createElement("span");
    c.textContent = a;
    if (!u.attributes.length) c.className = "chip none";
    chips.appendChild(c);
  }
  $("objects").textContent = u.objects.length
    ? u.objects.map((o) => o.attributes.length ? `${o.name} (${o.attributes.join(", ")})` : o.name).join(", ")
    : "nothing";
  $("person").textContent = u.person_near ? "yes, a person is near" : "no";
  $("description").textContent = u.description || "";
  $("progress").textContent = u.progress ? u.progress.text : "";
}

async function load() {
  clearInterval(syncTimer);
  setStatus("");
  const { status, data } = await api("GET", `/api/next?mode=${mode}`);
  if (status === 204) { current = null; $("progress").textContent = ""; showView("done"); return; }
  if (status !== 200) { setStatus(`Could not load the next item: ${detailText(data)}`, true); return; }
  current = data;
  showContext(data);
  if (mode === "likert") {
    $("likert-video").src = data.video_url;
  } else if (mode === "rerank") {
    renderRerank(data);
  } else {
    renderPairwise(data);
  }
  showView(mode);
}

function renderRerank(u) {
  $("rerank-top").src = u.top.video_url;
  const list = $("ranking");
  list.replaceChildren();
  for (const c of u.ranking) {
    const li = document.createElement("li");
    const head = document.createElement("div");
    head.innerHTML = `<span class="rank">#${c.rank}</span>`;
    const v = document.createElement("video");
    Object.assign(v, { src: c.video_url, muted: true, loop: true, autoplay: true, playsInline: true });
    li.append(head, v);
    if (c.trajectory_id === u.top.trajectory_id) {
      li.className = "is-top";
      head.append(" (the current top)");
    } else {
      const b = document.createElement("button");
      b.textContent = "This one is better than the top";
      b.className = "pick";
      b.dataset.id = c.trajectory_id;
      b.addEventListener("click", () => sendRerank(c.trajectory_id));
      li.append(b);
    }
    list.appendChild(li);
  }
}

function renderPairwise(u) {
  const l = $("pair-left"), r = $("pair-right");
  l.src = u.left.video_url; r.src = u.right.video_url;
  let ready = 0;
  const go = () => { if (++ready === 2) playBoth(); };
  l.addEventListener("canplay", go, { once: true });
  r.addEventListener("canplay", go, { once: true });
}

function playBoth() {
  // Two trajectories of the same task, started together and kept within a tenth of a second.
  const l = $("pair-left"), r = $("pair-right");
  l.currentTime = 0; r.currentTime = 0;
  l.play().catch(() => {}); r.play().catch(() => {});
  clearInterval(syncTimer);
  syncTimer = setInterval(() => {
    if (Math.abs(l.currentTime - r.currentTime) > 0.1 && r.duration && l.currentTime < r.duration) {
      r.currentTime = l.currentTime;
    }
  }, 200);
}
$("pair-replay").addEventListener("click", playBoth);

async function post(path, body, what) {
  if (busy || !current) return;
  busy = true;
  for (const b of document.querySelectorAll("main button")) b.disabled = true;
  try {
    const { status, data } = await api("POST", path, body);
    if (status === 201 || status === 200) { await load(); setStatus(`Saved ${what}.`); }
    else if (status === 409) { await load(); setStatus(detailText(data) + " — showing the next one.", true); }
    else setStatus(`Not saved: ${detailText(data)}`, true);
  } catch (e) {
    setStatus(`Not saved (network problem): ${e}`, true);
  } finally {
    busy = false;
    for (const b of document.querySelectorAll("main button")) b.disabled = false;
  }
}

function rate(r) {
  if (mode !== "likert" || !current) return;
  post("/api/ratings", { trajectory_id: current.trajectory_id, rating: r }, `rating ${r}`);
}
function sendRerank(pick) {
  post("/api/rerank", { task_id: current.task_id, shown_id: current.top.trajectory_id, feedback_id: pick },
       "your pick");
}
function sendPair(pref) {
  if (mode !== "pairwise" || !current) return;
  post("/api/pairwise", { shown_id: current.left.trajectory_id, other_id: current.right.trajectory_id,
                          preference: pref }, "your comparison");
}
function skip() {
  if (!current) return;
  const body = mode === "likert" ? { mode, trajectory_id: current.trajectory_id }
    : mode === "rerank" ? { mode, task_id: current.task_id }
    : { mode, trajectory_id: current.left.trajectory_id, other_id: current.right.trajectory_id };
  post("/api/skip", body, "skip");
}

for (const b of document.querySelectorAll(".rate")) b.addEventListener("click", () => rate(Number(b.dataset.rating)));
for (const b of document.querySelectorAll(".pref")) b.addEventListener("click", () => sendPair(b.dataset.pref));
$("rerank-none").addEventListener("click", () => current && sendRerank(current.top.trajectory_id));
for (const id of ["skip-likert", "skip-rerank", "skip-pairwise"]) $(id).addEventListener("click", skip);
for (const b of document.querySelectorAll(".mode")) {
  b.addEventListener("click", () => { mode = b.dataset.mode; location.hash = mode; load(); });
}

document.addEventListener("keydown", (ev) => {
  if ($("login").open || busy || ev.ctrlKey || ev.metaKey || ev.altKey) return;
  if (mode === "likert" && /^[1-5]$/.test(ev.key)) { rate(Number(ev.key)); ev.preventDefault(); }
  else if (ev.key === "s" || ev.key === "S") { skip(); ev.preventDefault(); }
  else if (mode === "pairwise" && ev.key === "ArrowLeft") { sendPair("better"); ev.preventDefault(); }
  else if (mode === "pairwise" && ev.key === "ArrowRight") { sendPair("worse"); ev.preventDefault(); }
  else if (mode === "pairwise" && ev.key === "ArrowDown") { sendPair("equal"); ev.preventDefault(); }
});

function start(me) {
  $("who").textContent = `Signed in as ${me.name}`;
  if (!me.can_label) { setStatus("This token reads statistics only (GET /api/stats).", true); return; }
  load();
}

(async () => {
  if (!token) { askToken(); return; }
  const { status, data } = await api("GET", "/api/me");
  if (status === 200) start(data);
})();
