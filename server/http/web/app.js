// crushd's live page: the studies, and one study's force, fracture-area and PSD plots following
// its event stream. Plain JavaScript against the gateway's routes (docs/api.md, "HTTP"):
//   GET /v1/studies, /v1/studies/{s}, /v1/studies/{s}/jobs     JSON, proto3 JSON mapping
//   GET /v1/studies/{s}/events?after=K                         Server-Sent Events
//   GET /v1/studies/{s}/distribution?height=H|load=L           the aggregated PSD
//
// Access. With --token-file every /v1/ route needs "Authorization: Bearer <token>". EventSource
// cannot send headers, so the events are read with fetch() and a streamed body; the token the
// user gives is kept in sessionStorage (this tab only) and sent with every request.
//
// Units. The API is SI; the page shows u_z in mm, F in kN and A in cm^2.
"use strict";

const TOKEN_KEY = "crush.token";
const COLOURS = ["#1f5fbf", "#d9480f", "#2b8a3e", "#862e9c", "#e67700", "#0b7285", "#c2255c",
                 "#5c940d", "#364fc7", "#a61e4d"];
const RECONNECT_MS = 2000;

const $ = (id) => document.getElementById(id);

// --- Access -----------------------------------------------------------------------------------

class Unauthenticated extends Error {}

function authHeaders() {
  const token = sessionStorage.getItem(TOKEN_KEY);
  return token ? { Authorization: "Bearer " + token } : {};
}

async function getJson(path, signal) {
  const response = await fetch(path, { headers: authHeaders(), signal, cache: "no-store" });
  if (response.status === 401) throw new Unauthenticated("the server needs a token");
  const body = await response.json().catch(() => ({}));
  if (!response.ok) {
    const message = body.error ? body.error.message : response.statusText;
    throw new Error(`${path}: ${response.status} ${message}`);
  }
  return body;
}

function askForToken(why) {
  $("token-form").hidden = false;
  $("token-forget").hidden = true;
  setConnection("error", why);
  $("token-input").focus();
}

function setupTokenForm() {
  $("token-form").addEventListener("submit", (event) => {
    event.preventDefault();
    const token = $("token-input").value.trim();
    if (!token) return;
    sessionStorage.setItem(TOKEN_KEY, token);
    $("token-input").value = "";
    $("token-form").hidden = true;
    route();
  });
  $("token-forget").addEventListener("click", () => {
    sessionStorage.removeItem(TOKEN_KEY);
    route();
  });
  $("token-forget").hidden = !sessionStorage.getItem(TOKEN_KEY);
}

function setConnection(state, text) {
  const element = $("connection");
  element.dataset.state = state;
  element.textContent = text;
}

function showError(error) {
  if (error instanceof Unauthenticated) {
    askForToken(sessionStorage.getItem(TOKEN_KEY) ? "the token was refused" : error.message);
    return;
  }
  if (error.name === "AbortError") return;
  $("error").hidden = false;
  $("error").textContent = error.message;
}

// --- Formatting -------------------------------------------------------------------------------

const studyId = (name) => name.replace(/^studies\//, "");
const jobId = (name) => name.replace(/^studies\/[^/]+\/jobs\//, "");

function fixed(value, digits) {
  return value === undefined || value === null || Number.isNaN(value) ? "" : value.toFixed(digits);
}

function localTime(unixMs) {
  return new Date(Number(unixMs)).toLocaleString();
}

function element(tag, text, className) {
  const node = document.createElement(tag);
  if (text !== undefined) node.textContent = text;
  if (className) node.className = className;
  return node;
}

// --- Plots ------------------------------------------------------------------------------------

// Tick values of an axis: decades (and 2, 5 between them when few) on a log axis, 1-2-5 steps
// on a linear one.
function ticks(low, high, log) {
  if (log) {
    const out = [];
    const first = Math.floor(Math.log10(low));
    const last = Math.ceil(Math.log10(high));
    const few = last - first <= 2;
    for (let e = first; e <= last; ++e) {
      for (const m of few ? [1, 2, 5] : [1]) {
        const v = m * Math.pow(10, e);
        if (v >= low * 0.999 && v <= high * 1.001) out.push(v);
      }
    }
    return out;
  }
  const span = high - low || 1;
  const raw = span / 6;
  const magnitude = Math.pow(10, Math.floor(Math.log10(raw)));
  const step = [1, 2, 5, 10].map((m) => m * magnitude).find((s) => s >= raw);
  const out = [];
  for (let v = Math.ceil(low / step) * step; v <= high + step * 1e-9; v += step) {
    out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  }
  return out;
}

function tickLabel(value, log) {
  if (log) {
    const e = Math.round(Math.log10(value));
    if (Math.abs(value - Math.pow(10, e)) < 1e-12 * Math.abs(value)) {
      return e >= -2 && e <= 3 ? String(Math.pow(10, e)) : "1e" + e;
    }
    return String(Number(value.toPrecision(2)));
  }
  return String(Number(value.toPrecision(6)));
}

// The range of the finite (and, on a log axis, positive) values, padded on a linear axis.
function extent(values, log, forceZero) {
  const usable = values.filter((v) => Number.isFinite(v) && (!log || v > 0));
  if (usable.length === 0) return log ? [1e-3, 1] : [0, 1];
  let low = Math.min(...usable);
  let high = Math.max(...usable);
  if (log) {
    if (low === high) { low /= 10; high *= 10; }
    return [Math.pow(10, Math.floor(Math.log10(low))), Math.pow(10, Math.ceil(Math.log10(high)))];
  }
  if (forceZero) { low = Math.min(low, 0); high = Math.max(high, 0); }
  if (low === high) { high = low + 1; }
  const pad = (high - low) * 0.04;
  return [forceZero && low === 0 ? 0 : low - pad, high + pad];
}

// Draws line series on a canvas. spec: {x: {label, log, zero, range}, y: {label, log, zero,
// range, zeroBelow}, series: [{label, colour, points: [[x, y], ...]}], empty: text shown
// without data}. zero: the axis includes 0; range: fixed [low, high]; zeroBelow: on a log axis,
// y = 0 is drawn below the frame instead of left out. Returns the points drawn.
function drawPlot(canvas, spec) {
  const ratio = window.devicePixelRatio || 1;
  const width = canvas.clientWidth;
  const height = canvas.clientHeight;
  if (canvas.width !== Math.round(width * ratio) || canvas.height !== Math.round(height * ratio)) {
    canvas.width = Math.round(width * ratio);
    canvas.height = Math.round(height * ratio);
  }
  const g = canvas.getContext("2d");
  g.setTransform(ratio, 0, 0, ratio, 0, 0);
  g.clearRect(0, 0, width, height);
  g.font = "12px system-ui, 'DejaVu Sans', sans-serif";

  const margin = { left: 62, right: 14, top: 12, bottom: 42 };
  const plotWidth = width - margin.left - margin.right;
  const plotHeight = height - margin.top - margin.bottom;
  const xs = [];
  const ys = [];
  for (const s of spec.series) {
    for (const [x, y] of s.points) {
      if (Number.isFinite(x) && Number.isFinite(y) && (!spec.x.log || x > 0) &&
          (!spec.y.log || y > 0)) {
        xs.push(x);
        ys.push(y);
      }
    }
  }
  const [x0, x1] = spec.x.range || extent(xs, spec.x.log, spec.x.zero);
  const [y0, y1] = spec.y.range || extent(ys, spec.y.log, spec.y.zero);
  const scale = (v, a, b, log) => (log ? Math.log(v / a) / Math.log(b / a) : (v - a) / (b - a));
  const px = (x) => margin.left + scale(x, x0, x1, spec.x.log) * plotWidth;
  const py = (y) => margin.top + (1 - scale(y, y0, y1, spec.y.log)) * plotHeight;

  // Grid, ticks and labels.
  g.strokeStyle = "#e4e7ec";
  g.fillStyle = "#475467";
  g.lineWidth = 1;
  g.textAlign = "center";
  g.textBaseline = "top";
  for (const t of ticks(x0, x1, spec.x.log)) {
    const x = Math.round(px(t)) + 0.5;
    g.beginPath(); g.moveTo(x, margin.top); g.lineTo(x, margin.top + plotHeight); g.stroke();
    g.fillText(tickLabel(t, spec.x.log), x, margin.top + plotHeight + 5);
  }
  g.textAlign = "right";
  g.textBaseline = "middle";
  for (const t of ticks(y0, y1, spec.y.log)) {
    const y = Math.round(py(t)) + 0.5;
    g.beginPath(); g.moveTo(margin.left, y); g.lineTo(margin.left + plotWidth, y); g.stroke();
    g.fillText(tickLabel(t, spec.y.log), margin.left - 6, y);
  }
  g.strokeStyle = "#98a2b3";
  g.strokeRect(margin.left + 0.5, margin.top + 0.5, plotWidth, plotHeight);
  g.fillStyle = "#1d2430";
  g.textAlign = "center";
  g.textBaseline = "bottom";
  g.fillText(spec.x.label, margin.left + plotWidth / 2, height - 4);
  g.save();
  g.translate(14, margin.top + plotHeight / 2);
  g.rotate(-Math.PI / 2);
  g.textBaseline = "middle";
  g.fillText(spec.y.label, 0, 0);
  g.restore();

  // The series, clipped to the frame.
  g.save();
  g.beginPath();
  g.rect(margin.left, margin.top, plotWidth, plotHeight);
  g.clip();
  let drawn = 0;
  for (const s of spec.series) {
    g.strokeStyle = s.colour;
    g.lineWidth = 1.6;
    g.beginPath();
    let pen = false;
    for (const [x, rawY] of s.points) {
      // A cumulative fraction of 0 lies at -infinity on a log axis: draw it below the frame, so
      // that the curve rises from the bottom edge where it becomes positive.
      const y = spec.y.log && spec.y.zeroBelow && rawY === 0 ? y0 * 1e-3 : rawY;
      if (!Number.isFinite(x) || !Number.isFinite(y) || (spec.x.log && x <= 0) ||
          (spec.y.log && y <= 0)) {
        pen = false;
        continue;
      }
      if (pen) g.lineTo(px(x), py(y)); else g.moveTo(px(x), py(y));
      pen = true;
      ++drawn;
    }
    g.stroke();
  }
  g.restore();

  // Legend, top left inside the frame, on a white ground so that no curve runs through it.
  g.textAlign = "left";
  g.textBaseline = "middle";
  const entries = spec.series.filter((s) => s.label && s.points.length > 0);
  if (entries.length > 0) {
    const textWidth = Math.max(...entries.map((s) => g.measureText(s.label).width));
    g.fillStyle = "rgba(255, 255, 255, 0.85)";
    g.fillRect(margin.left + 4, margin.top + 3, textWidth + 36, entries.length * 16 + 2);
  }
  let row = 0;
  for (const s of entries) {
    const y = margin.top + 12 + row * 16;
    g.fillStyle = s.colour;
    g.fillRect(margin.left + 10, y - 1.5, 16, 3);
    g.fillStyle = "#1d2430";
    g.fillText(s.label, margin.left + 32, y);
    ++row;
  }
  if (drawn === 0 && spec.empty) {
    g.fillStyle = "#98a2b3";
    g.textAlign = "center";
    g.fillText(spec.empty, margin.left + plotWidth / 2, margin.top + plotHeight / 2);
  }
  return drawn;
}

// --- The studies ------------------------------------------------------------------------------

let page = null;  // the page being shown: {stop()}

function showStudies() {
  $("studies-page").hidden = false;
  const controller = new AbortController();
  let timer = null;
  const refresh = async () => {
    try {
      const studies = [];
      let token = "";
      do {  // every page: the listing is oldest first, the page shows the newest first
        const query = `pageSize=1000&pageToken=${encodeURIComponent(token)}`;
        const page = await getJson("/v1/studies?" + query, controller.signal);
        studies.push(...(page.studies || []));
        token = page.nextPageToken;
      } while (token);
      setConnection("ok", "connected");
      renderStudies(studies);
    } catch (error) {
      showError(error);
      if (error instanceof Unauthenticated) return;
    }
    timer = setTimeout(refresh, 3000);
  };
  refresh();
  return { stop: () => { controller.abort(); clearTimeout(timer); } };
}

function renderStudies(studies) {
  const body = $("studies").tBodies[0];
  body.replaceChildren();
  $("no-studies").hidden = studies.length > 0;
  // Newest first: the listing is oldest first (create time, id).
  for (const study of [...studies].reverse()) {
    const row = body.insertRow();
    const link = element("a", studyId(study.name));
    link.href = "#/" + study.name;
    row.insertCell().append(link);
    row.insertCell().textContent = (study.scene && study.scene.name) || "";
    const state = element("span", study.state, "state");
    state.dataset.state = study.state;
    row.insertCell().append(state);
    const done = study.jobsSucceeded + study.jobsFailed + study.jobsCancelled;
    row.insertCell().textContent = `${done} / ${study.jobCount}`;
    row.insertCell().textContent = localTime(study.createTimeUnixMs);
  }
}

// --- One study --------------------------------------------------------------------------------

// What the page knows of a study, built from its events: per job the loading samples and the
// last sample; the PSD targets recorded so far, with their latest aggregated distribution.
class StudyView {
  constructor(name) {
    this.name = name;
    this.study = null;
    this.jobs = new Map();  // job name -> {state, samples: [], last, colour}
    this.targets = new Map();  // "height 0.03" -> {trigger, target, distribution, stale}
    this.lastSequence = 0;
    this.ended = false;
    this.jobWarnings = [];  // of the finished jobs, as the last load() found them
    this.errors = [];  // error events
    this.controller = new AbortController();
    this.frame = 0;
    this.psdTimer = null;
  }

  job(name) {
    if (!this.jobs.has(name)) {
      this.jobs.set(name, { state: "QUEUED", samples: [], last: null,
                            colour: COLOURS[this.jobs.size % COLOURS.length] });
    }
    return this.jobs.get(name);
  }

  async start() {
    $("study-page").hidden = false;
    $("study-title").textContent = this.name;
    try {
      await this.load();
    } catch (error) {
      showError(error);
      return;
    }
    this.follow();
  }

  stop() {
    this.controller.abort();
    clearTimeout(this.psdTimer);
  }

  async load() {
    const [study, jobs] = await Promise.all([
      getJson("/v1/" + this.name, this.controller.signal),
      getJson("/v1/" + this.name + "/jobs?pageSize=1000", this.controller.signal),
    ]);
    this.study = study;
    this.jobWarnings = [];
    for (const job of jobs.jobs || []) {
      const known = this.job(job.name);
      known.state = job.state;
      known.sweepValue = job.sweepValue;
      for (const warning of job.warnings || []) {
        this.jobWarnings.push(`${jobId(job.name)}: ${warning}`);
      }
    }
    setConnection("ok", "connected");
    this.render();
  }

  // Reads the event stream from lastSequence on, and again after a dropped connection (a
  // restarted server, a proxy), until the "end" event says everything was sent.
  async follow() {
    while (!this.ended && !this.controller.signal.aborted) {
      try {
        await this.readStream();
      } catch (error) {
        if (this.controller.signal.aborted) return;
        if (error instanceof Unauthenticated) { showError(error); return; }
        $("stream-state").textContent = "stream interrupted; reconnecting";
      }
      if (!this.ended) await new Promise((done) => setTimeout(done, RECONNECT_MS));
    }
  }

  async readStream() {
    const path = `/v1/${this.name}/events?after=${this.lastSequence}`;
    const response = await fetch(path, { headers: authHeaders(), signal: this.controller.signal,
                                         cache: "no-store" });
    if (response.status === 401) throw new Unauthenticated("the server needs a token");
    if (!response.ok) throw new Error(`${path}: ${response.status}`);
    $("stream-state").textContent = "live";
    const reader = response.body.getReader();
    const decoder = new TextDecoder();
    let buffer = "";
    for (;;) {
      const { value, done } = await reader.read();
      if (done) break;
      buffer += decoder.decode(value, { stream: true }).replace(/\r\n?/g, "\n");
      let boundary;
      while ((boundary = buffer.indexOf("\n\n")) >= 0) {
        this.onBlock(buffer.slice(0, boundary));
        buffer = buffer.slice(boundary + 2);
      }
    }
  }

  // One SSE block: "id:", "event:" and "data:" lines; comment lines start with ':'.
  onBlock(block) {
    let kind = "message";
    let data = "";
    for (const line of block.split("\n")) {
      if (line.startsWith(":")) continue;
      const colon = line.indexOf(":");
      const field = colon < 0 ? line : line.slice(0, colon);
      const value = colon < 0 ? "" : line.slice(colon + 1).replace(/^ /, "");
      if (field === "event") kind = value;
      else if (field === "data") data += (data ? "\n" : "") + value;
    }
    if (kind === "end") {
      this.ended = true;
      $("stream-state").textContent = "";
      this.finish();
    } else if (kind === "error") {
      showError(new Error("event stream: " + data));
    } else if (kind === "message" && data) {
      this.onEvent(JSON.parse(data));
    }
  }

  onEvent(event) {
    this.lastSequence = Math.max(this.lastSequence, Number(event.sequence));
    if (event.job) {
      const job = this.job(event.job);
      if (event.state) job.state = event.state;
      if (event.sample) {
        job.last = event.sample;
        if (event.sample.plateDisplacement !== undefined) job.samples.push(event.sample);
      }
      if (event.error) this.errors.push(`${jobId(event.job)}: ${event.error}`);
    }
    if (event.psd) {
      const key = `${event.psd.trigger} ${event.psd.target}`;
      if (!this.targets.has(key)) {
        this.targets.set(key, { trigger: event.psd.trigger, target: event.psd.target,
                                distribution: null });
      }
      this.targets.get(key).stale = true;
      this.schedulePsd();
    }
    if (event.state && !event.job) this.study.state = event.state;
    this.scheduleRender();
  }

  // Each job's PSD notice changes the aggregate: fetch it again, at most twice a second.
  schedulePsd() {
    if (this.psdTimer) return;
    this.psdTimer = setTimeout(() => { this.psdTimer = null; this.loadPsds(); }, 500);
  }

  async loadPsds() {
    const sweep = this.study && this.study.sweep && this.study.sweep.values;
    const sweepQuery = sweep && sweep.length > 1 ? `&sweepValue=${sweep[0]}` : "";
    for (const entry of this.targets.values()) {
      if (!entry.stale) continue;
      entry.stale = false;
      const at = entry.trigger === "height" ? `height=${entry.target}` : `load=${entry.target}`;
      try {
        entry.distribution = await getJson(`/v1/${this.name}/distribution?${at}${sweepQuery}`,
                                           this.controller.signal);
      } catch (error) {
        showError(error);
      }
    }
    this.scheduleRender();
  }

  // The end of the stream: the final study and jobs, and the PSDs once more.
  async finish() {
    try {
      await this.load();
      for (const entry of this.targets.values()) entry.stale = true;
      await this.loadPsds();
    } catch (error) {
      showError(error);
    }
    document.body.dataset.studyFinished = "true";
  }

  scheduleRender() {
    if (this.frame) return;
    this.frame = requestAnimationFrame(() => { this.frame = 0; this.render(); });
  }

  render() {
    const study = this.study;
    if (!study) return;
    $("study-scene").textContent = (study.scene && study.scene.name) || "";
    const state = $("study-state");
    state.textContent = study.state;
    state.dataset.state = study.state;
    let done = 0;
    for (const job of this.jobs.values()) {
      if (["SUCCEEDED", "FAILED", "CANCELLED"].includes(job.state)) ++done;
    }
    $("study-summary").textContent = `${done} of ${study.jobCount} jobs finished`;
    this.renderJobs();
    this.renderPlots();
    // What needs reading now: errors, the jobs' warnings, and those of the PSDs shown (while the
    // study runs these say which realizations are not in the aggregate yet).
    const warnings = new Set([...this.errors, ...this.jobWarnings]);
    for (const entry of this.targets.values()) {
      for (const w of (entry.distribution && entry.distribution.warnings) || []) {
        warnings.add(`${targetLabel(entry)}: ${w}`);
      }
    }
    $("warnings").replaceChildren(...[...warnings].map((w) => element("li", w)));
  }

  // "0", or "0 (0.3)" with the job's sweep value when the study sweeps several values.
  jobLabel(name) {
    const sweep = this.study && this.study.sweep;
    const value = this.jobs.get(name).sweepValue;
    const swept = sweep && sweep.values && sweep.values.length > 1 && value !== undefined;
    return swept ? `${jobId(name)} (${value})` : jobId(name);
  }

  renderJobs() {
    const body = $("jobs").tBodies[0];
    body.replaceChildren();
    for (const [name, job] of this.jobs) {
      const row = body.insertRow();
      row.dataset.job = name;
      const swatch = element("span", undefined, "swatch");
      swatch.style.background = job.colour;
      row.insertCell().append(swatch);
      row.insertCell().textContent = this.jobLabel(name);
      const state = element("span", job.state, "state");
      state.dataset.state = job.state;
      row.insertCell().append(state);
      const last = job.last || {};
      const progress = job.state === "SUCCEEDED" ? 1 : last.progress || 0;
      const bar = element("span", undefined, "progress");
      const fill = element("span");
      fill.style.width = `${Math.round(progress * 100)}%`;
      bar.append(fill);
      const cell = row.insertCell();
      cell.append(bar, ` ${Math.round(progress * 100)}%`);
      const numbers = [
        last.plateDisplacement !== undefined ? fixed(last.plateDisplacement * 1e3, 2) : "",
        last.plateDisplacement !== undefined ? fixed(last.plateForcePeak / 1e3, 3) : "",
        fixed(last.fractureArea !== undefined ? last.fractureArea * 1e4 : undefined, 2),
        last.fragments !== undefined ? String(last.fragments) : "",
        fixed(last.stepsPerSecond, 0),
      ];
      for (const text of numbers) {
        const number = row.insertCell();
        number.textContent = text;
        number.className = "number";
      }
    }
  }

  renderPlots() {
    const jobs = [...this.jobs.entries()];
    const series = (value) => jobs.map(([name, job]) => ({
      label: "job " + this.jobLabel(name),
      colour: job.colour,
      points: job.samples.map((s) => [s.plateDisplacement * 1e3, value(s)]),
    }));
    const force = $("force-plot");
    // Under force control the applied F(t) of the ramp, the paper's F: the contact force drops
    // to 0 when grains give way and overshoots F(t) as the plate lands. Otherwise the peak since
    // the previous sample, not the force at the sample: a grain's force can rise and fall
    // between two samples, and the peak is the force it broke at.
    const applied = jobs.some(([, job]) => job.samples.some((s) => s.appliedLoad !== undefined));
    force.dataset.points = drawPlot(force, {
      x: { label: "plate displacement u_z (mm)", zero: true },
      y: { label: applied ? "applied load F(t) (kN)" : "peak plate force F (kN)", zero: true },
      series: series((s) => (applied ? s.appliedLoad : s.plateForcePeak) / 1e3),
      empty: "waiting for the loading to start",
    });
    const area = $("area-plot");
    area.dataset.points = drawPlot(area, {
      x: { label: "plate displacement u_z (mm)", zero: true },
      y: { label: "fracture area A (cm²)", zero: true },
      series: series((s) => s.fractureArea * 1e4),
      empty: "waiting for the loading to start",
    });

    const curves = [];
    let index = 0;
    for (const entry of this.targets.values()) {
      const d = entry.distribution;
      const colour = COLOURS[index++ % COLOURS.length];
      if (!d || !d.x) continue;
      curves.push({
        label: `${targetLabel(entry)}: ${plural(d.realizations, "realization")}, ` +
               plural(d.fragments, "fragment"),
        colour,
        points: d.x.map((x, i) => [x, d.cumulativeVolumeFraction[i]]),
      });
    }
    // x from the decade below the smallest fragment shown (at most 0.1, at least 1e-3: the
    // recipe's grid) to 1, so that a few large fragments are not squeezed against x = 1.
    let smallest = 0.1;
    for (const curve of curves) {
      const first = curve.points.find(([, cvf]) => cvf > 1e-4);
      if (first) smallest = Math.min(smallest, first[0]);
    }
    const sweep = this.study.sweep;
    if (sweep && sweep.values && sweep.values.length > 1) {
      $("psd-caption").textContent = "Fragment sizes: cumulative volume fraction, mean over the " +
        `realizations of ${sweep.field} = ${sweep.values[0]} (the first of ` +
        `${sweep.values.length} sweep values)`;
    }
    const psd = $("psd-plot");
    drawPlot(psd, {
      x: { label: "d / d_max", log: true,
           range: [Math.max(1e-3, Math.pow(10, Math.floor(Math.log10(smallest)))), 1] },
      y: { label: "cumulative volume fraction", log: true, range: [1e-4, 1.25], zeroBelow: true },
      series: curves,
      empty: "no PSD snapshot yet (outputs.psdHeights / psdLoads)",
    });
    psd.dataset.curves = curves.length;
  }
}

function plural(count, noun) {
  return `${count} ${noun}${count === 1 ? "" : "s"}`;
}

// The snapshot target of a PSD, as the scene names it (outputs.psdHeights / psdLoads).
function targetLabel(entry) {
  return entry.trigger === "height" ? `h ≤ ${entry.target * 1e3} mm`
                                    : `F ≥ ${entry.target / 1e3} kN`;
}

// --- Routing: #/ the studies, #/studies/{id} one study ----------------------------------------

function route() {
  if (page) page.stop();
  page = null;
  $("error").hidden = true;
  $("studies-page").hidden = true;
  $("study-page").hidden = true;
  $("token-forget").hidden = !sessionStorage.getItem(TOKEN_KEY);
  delete document.body.dataset.studyFinished;
  const match = location.hash.match(/^#\/(studies\/[A-Za-z0-9_-]+)$/);
  if (match) {
    const view = new StudyView(match[1]);
    page = view;
    view.start();
  } else {
    page = showStudies();
  }
}

window.addEventListener("hashchange", route);
window.addEventListener("resize", () => { if (page instanceof StudyView) page.render(); });
setupTokenForm();
route();
