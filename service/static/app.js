// The page at /: a form for a trajectory problem, its feasible set, a point picked in it, and the point's check.
// Every number is sent as exact text and every yes or no shown comes from the service; floats here only place
// things on the screen, and are labelled ≈ where they are shown.

const $ = (selector, root = document) => root.querySelector(selector);
const $$ = (selector, root = document) => [...root.querySelectorAll(selector)];

class ApiError extends Error {
  constructor(status, code, message, detail) {
    super(message);
    this.status = status;
    this.code = code;
    this.detail = detail;
  }
}

// The only place the page talks to the service.
async function api(method, path, body) {
  let response;
  try {
    response = await fetch(path, {
      method,
      headers: body === undefined ? {} : { "content-type": "application/json" },
      body: body === undefined ? undefined : JSON.stringify(body),
    });
  } catch (e) {
    throw new ApiError(0, "network", `the service did not answer (${e.message})`, {});
  }
  if (!response.ok) {
    let error = null;
    try {
      error = (await response.json()).error;
    } catch {
      // not the service's error envelope (a proxy's page, say): reported by status below
    }
    if (error && error.code) throw new ApiError(response.status, error.code, error.message, error.detail || {});
    throw new ApiError(response.status, `http_${response.status}`, response.statusText || "request failed", {});
  }
  return response;
}

const json = async (method, path, body) => (await api(method, path, body)).json();
const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (["value", "checked", "hidden", "disabled", "textContent"].includes(k)) e[k] = v;
    else e.setAttribute(k, v);
  }
  e.append(...children);
  return e;
}

const state = {
  models: new Map(),
  example: null, // the vehicle request of the API's documentation
  request: null, // the request of the set shown
  set: null,
  axes: null, // where the plot's data lie in its image (the X-Plot-Axes header)
  checks: 0, // a newer check supersedes an older one still in flight
};

// ---------------------------------------------------------------- errors

function showError(e) {
  const error = e instanceof ApiError ? e : new ApiError(0, "page_error", String(e && e.message ? e.message : e), {});
  const where = error.status ? `HTTP ${error.status}` : error.where;
  $("#error-title").textContent = where ? `${error.code} (${where}):` : `${error.code}:`;
  $("#error-message").textContent = error.message;
  $("#error-detail").textContent = JSON.stringify(error.detail, null, 2);
  $("#error details").hidden = !error.detail || Object.keys(error.detail).length === 0;
  $("#error").hidden = false;
  if (!(e instanceof ApiError)) console.error(e);
}

const hideError = () => { $("#error").hidden = true; };

// ---------------------------------------------------------------- exact text

const list = (text) => text.split(",").map((s) => s.trim()).filter((s) => s !== "");

// A float approximation of exact text, to place a marker (never to decide anything).
function approxOf(text) {
  const m = /^\s*(-?[\d.]+(?:e-?\d+)?)\s*\/\s*([\d.]+(?:e-?\d+)?)\s*$/i.exec(text);
  return m ? Number(m[1]) / Number(m[2]) : Number(text);
}

// A click's float position as a rounded decimal: the point picked is this exact decimal.
function decimal(value, span) {
  const digits = Math.max(0, Math.min(12, Math.ceil(-Math.log10(span / 1000))));
  let s = value.toFixed(digits);
  if (s.includes(".")) s = s.replace(/0+$/, "").replace(/\.$/, "");
  return s === "-0" ? "0" : s;
}

const approx = (x) => (typeof x === "number" ? el("span", { class: "approx" }, `≈ ${Number(x.toPrecision(6))}`) : "");

// An exact number of the service: a rational, or a real root of a polynomial isolated in an interval
// (shown folded: such a polynomial can fill the screen).
function exactNode(v) {
  if (v === null || v === undefined) return el("span", {}, "—");
  if (v.exact !== undefined && v.exact !== null && v.exact.length <= 40) {
    return el("span", {}, el("code", { class: "exact" }, v.exact), " ", approx(v.approx));
  }
  const text = v.exact ?? `root ${v.index} of ${v.poly}${v.interval ? ` in [${v.interval.join(", ")}]` : ""}`;
  return el("details", { class: "exact" }, el("summary", {}, approx(v.approx), v.exact ? " (rational)" : " (algebraic)"),
    el("code", {}, text));
}

function rootNode(r) {
  return el("span", {}, "root ", String(r.index), " of ", el("code", {}, r.poly), " ",
    approx(r.approx));
}

function conditionNode(c) {
  if (c.equals) return el("span", {}, `${c.var} = `, rootNode(c.equals));
  const parts = [];
  for (const [side, strictOp, closedOp, key] of [["lower", ">", "≥", "max"], ["upper", "<", "≤", "min"]]) {
    const b = c[side];
    if (!b) continue;
    const roots = b[key] ? b[key].map((r) => [r, r.closed]) : [[b, c[`${side}_closed`]]];
    for (const [r, closed] of roots) parts.push(el("span", {}, `${c.var} ${closed ? closedOp : strictOp} `, rootNode(r)));
  }
  if (!parts.length) return el("span", {}, `${c.var} unbounded`);
  return el("span", {}, ...parts.flatMap((p, i) => (i ? [" and ", p] : [p])));
}

// ---------------------------------------------------------------- the problem form

function defaultsFor(model) {
  return {
    horizon: "1",
    flat_outputs: Object.fromEntries(model.flat_outputs.map((y) => [y, { degree: 3, initial: ["0"], final: ["1"] }])),
    constraints: Object.keys(model.signals).map((signal) => ({ signal })),
  };
}

function constraintRow(c = {}) {
  const row = el("tr", {},
    el("td", {}, el("input", { name: "signal", list: "signal-names", value: c.signal ?? "", size: 10 })),
    el("td", {}, el("input", { name: "lower", value: c.lower ?? "", size: 6, placeholder: "none" })),
    el("td", {}, el("input", { name: "upper", value: c.upper ?? "", size: 6, placeholder: "none" })),
    el("td", {}, el("input", { name: "strict", type: "checkbox", checked: Boolean(c.strict) })),
    el("td", {}, el("button", { type: "button", class: "remove", title: "remove this bound" }, "✕")));
  $(".remove", row).addEventListener("click", () => row.remove());
  return row;
}

function fillForm(model, preset) {
  $("#model").value = model.name;
  $("#model-description").textContent = model.description ?? "";
  $("#model-signals").textContent = Object.entries(model.signals).map(([k, v]) => `${k} = ${v}`).join(";  ");
  $("#signal-names").replaceChildren(...Object.keys(model.signals).map((s) => el("option", { value: s })));
  const params = $("#parameters");
  params.replaceChildren(el("legend", {}, "Parameters"), ...model.parameters.map((p) => el("label", {},
    `${p.name}${p.unit ? ` (${p.unit})` : ""} `,
    el("input", { name: p.name, "data-parameter": p.name, value: preset.parameters?.[p.name] ?? p.default ?? "", size: 8 }))));
  params.hidden = model.parameters.length === 0;
  $("#horizon").value = preset.horizon ?? "1";
  $("#outputs").replaceChildren(el("legend", {}, "Flat outputs (Bézier curves)"), ...model.flat_outputs.map((y) => {
    const spec = preset.flat_outputs?.[y] ?? { degree: 3, initial: ["0"], final: ["1"] };
    return el("div", { class: "output", "data-output": y }, el("strong", {}, y), " ",
      el("label", {}, "degree ", el("input", { name: "degree", type: "number", min: 1, value: spec.degree, size: 3 })),
      el("label", {}, " initial ", el("input", { name: "initial", value: (spec.initial ?? []).join(", "), size: 8,
        title: "values of y, y', y'', ... at t = 0, comma-separated" })),
      el("label", {}, " final ", el("input", { name: "final", value: (spec.final ?? []).join(", "), size: 8,
        title: "values of y, y', y'', ... at t = T, comma-separated" })));
  }));
  $("#constraints tbody").replaceChildren(...(preset.constraints ?? []).map(constraintRow));
  $("#keep").value = (preset.keep ?? []).join(", ");
  $("#method").value = preset.method ?? "auto";
  $("#semantics").value = preset.semantics ?? "control_polygon";
  $("#time-budget").value = preset.options?.time_budget ?? "";
}

function buildRequest() {
  const req = { model: $("#model").value, horizon: $("#horizon").value.trim() };
  const parameters = Object.fromEntries($$("[data-parameter]").filter((i) => i.value.trim() !== "")
    .map((i) => [i.dataset.parameter, i.value.trim()]));
  if (Object.keys(parameters).length) req.parameters = parameters;
  req.flat_outputs = Object.fromEntries($$(".output").map((div) => {
    const degree = $("[name=degree]", div).value.trim();
    // the service validates the degree; text that is not an integer goes as is, for its error message
    return [div.dataset.output, { degree: /^\d+$/.test(degree) ? Number(degree) : degree,
      initial: list($("[name=initial]", div).value), final: list($("[name=final]", div).value) }];
  }));
  req.constraints = $$("#constraints tbody tr").map((row) => {
    const c = { signal: $("[name=signal]", row).value.trim() };
    for (const side of ["lower", "upper"]) {
      const v = $(`[name=${side}]`, row).value.trim();
      if (v !== "") c[side] = v;
    }
    c.strict = $("[name=strict]", row).checked;
    return c;
  }).filter((c) => c.signal !== "" && (c.lower !== undefined || c.upper !== undefined));
  const keep = list($("#keep").value);
  if (keep.length) {
    req.keep = keep;
    req.variables = keep; // the first kept control point is the plot's horizontal axis
  }
  req.method = $("#method").value;
  if ($("#semantics").value !== "control_polygon") req.semantics = $("#semantics").value;
  const budget = $("#time-budget").value.trim();
  if (budget !== "") req.options = { time_budget: Number(budget) };
  return req;
}

// ---------------------------------------------------------------- the feasible set

function showJob(job) {
  const p = job.progress ?? {};
  const parts = [job.status];
  if (job.phase && job.phase !== job.status) parts.push(job.phase);
  if (p.level !== null && p.level !== undefined) parts.push(`level ${p.level}`);
  if (p.factors !== null && p.factors !== undefined) parts.push(`${p.factors} projection factors`);
  if (p.cells !== null && p.cells !== undefined) parts.push(`${p.cells} cells`);
  if (typeof p.elapsed === "number") parts.push(`${p.elapsed.toFixed(1)} s`);
  const status = $("#job-status");
  status.textContent = `Job ${job.job_id}: ${parts.join(", ")}`;
  status.dataset.status = job.status;
  const bar = $("#job-progress");
  if (job.status === "done" || job.status === "failed") {
    bar.max = 1;
    bar.value = 1;
  } else {
    bar.removeAttribute("value"); // indeterminate: a job does not know how much is left
  }
}

async function waitForJob(url) {
  let delay = 150;
  for (;;) {
    const job = await json("GET", url);
    showJob(job);
    if (job.status === "done") return job;
    if (job.status === "failed") {
      const e = job.error ?? {};
      const error = new ApiError(0, e.code ?? "job_failed", e.message ?? "the job failed", e.detail ?? {});
      error.where = "the job failed";
      throw error;
    }
    await sleep(delay);
    delay = Math.min(1000, delay * 1.5);
  }
}

function variablesOf(set) {
  return set.qe ? set.qe.free_variables : (set.boxes?.variables ?? set.free_variables ?? []);
}

function flag(name, value, text) {
  return el("li", { "data-flag": name, "data-value": String(value) }, text);
}

function showSet(set) {
  state.set = set;
  const qe = set.qe;
  const flags = [flag("method", set.method, `method ${set.method}`),
    flag("exact", Boolean(set.exact), set.exact ? "exact set" : `certified boxes, not exact${set.exact_stopped ? ` (${set.exact_stopped})` : ""}`)];
  if (qe) {
    flags.push(flag("empty", Boolean(qe.empty), qe.empty ? "empty: no such trajectory" : "not empty"),
      flag("cells", qe.cells.length, `${qe.cells.length} cell${qe.cells.length === 1 ? "" : "s"}`));
  }
  if (set.boxes) {
    flags.push(flag("inner", set.boxes.inner.length, `${set.boxes.inner.length} inner boxes (proved feasible)`),
      flag("undecided", set.boxes.undecided.length, `${set.boxes.undecided.length} undecided boxes`));
  }
  if (set.horizon) flags.push(flag("horizon", set.horizon.infimum, `minimum horizon ${set.horizon.infimum ?? "none"}`));
  $("#set-flags").replaceChildren(...flags);
  $("#set-formula pre").textContent = qe ? (qe.formula ?? `(${qe.formula_status})`) : "certified boxes: no formula";
  $("#set-cells ol").replaceChildren(...(qe?.cells ?? []).map((cell) => el("li", {},
    `dimension ${cell.dimension}: `, ...cell.conditions.flatMap((c, i) => (i ? ["; ", conditionNode(c)] : [conditionNode(c)])),
    el("br"), el("span", { class: "muted" }, "sample "), el("code", {}, cell.sample.map((s) => `${s.var} = ${s.exact}`).join(", ")))));
  $("#set-cells").hidden = !qe;
  $("#set-system pre").textContent = (set.system ?? []).join("\n");
  $("#set").hidden = false;

  const vars = variablesOf(set);
  $("#point-inputs").replaceChildren(...vars.map((v) => el("label", {}, `${v} = `,
    el("input", { name: v, "data-var": v, size: 14, placeholder: "e.g. 1/2 or 0.25" }))));
  $("#pick").disabled = !qe;
  $("#pick").title = qe ? "" : "points come from exact sets";
  const empty = Boolean(qe && qe.empty);
  $("#point-section").hidden = empty || vars.length === 0;
  $("#membership").textContent = "";
  $("#control-points").textContent = "";
  $("#check-section").hidden = true;
  const plottable = vars.length === 2;
  $("#set-figure").hidden = !plottable;
  $("#no-plot").hidden = plottable;
  $("#no-plot").textContent = plottable ? "" : `The plot shows two kept control points; this set has ${vars.length}`
    + " (choose them with \"Kept control points\"). Type a point below.";
  return plottable ? drawSet({}) : Promise.resolve();
}

async function drawSet(range) {
  const query = new URLSearchParams({ format: "svg", width: "720", ...range });
  const response = await api("GET", `/v1/trajectories/feasible-set/${encodeURIComponent(state.set.id)}/plot?${query}`);
  const img = $("#set-plot");
  img.dataset.axes = response.headers.get("X-Plot-Axes");
  state.axes = JSON.parse(img.dataset.axes);
  const old = img.src;
  img.src = URL.createObjectURL(await response.blob());
  if (old.startsWith("blob:")) URL.revokeObjectURL(old);
  await img.decode();
  const [xmin, xmax, ymin, ymax] = state.axes.window;
  for (const [k, v] of Object.entries({ xmin, xmax, ymin, ymax })) $(`#window [name=${k}]`).value = Number(v.toPrecision(4));
  $("#window .var-x").textContent = state.axes.x;
  $("#window .var-y").textContent = state.axes.y;
  img.dataset.ready = "true";
  placeMarker();
}

// Image fractions (from the top-left) of a data point, and back.
function toImage(x, y) {
  const [x0, x1, y0, y1] = state.axes.window;
  const [l, t, r, b] = state.axes.box;
  return [l + ((x - x0) / (x1 - x0)) * (r - l), t + ((y1 - y) / (y1 - y0)) * (b - t)];
}

function fromImage(fx, fy) {
  const [x0, x1, y0, y1] = state.axes.window;
  const [l, t, r, b] = state.axes.box;
  const u = (fx - l) / (r - l);
  const w = (fy - t) / (b - t);
  if (u < 0 || u > 1 || w < 0 || w > 1) return null;
  return [decimal(x0 + u * (x1 - x0), x1 - x0), decimal(y1 - w * (y1 - y0), y1 - y0)];
}

function placeMarker() {
  const marker = $("#marker");
  const point = readPoint();
  const ax = state.axes;
  if (!ax || !(ax.x in point) || !(ax.y in point)) {
    marker.hidden = true;
    return;
  }
  const [fx, fy] = toImage(approxOf(point[ax.x]), approxOf(point[ax.y]));
  marker.hidden = !(fx >= 0 && fx <= 1 && fy >= 0 && fy <= 1);
  marker.style.left = `${fx * 100}%`;
  marker.style.top = `${fy * 100}%`;
}

// ---------------------------------------------------------------- a point and its check

function readPoint() {
  return Object.fromEntries($$("#point-inputs [data-var]").map((i) => [i.dataset.var, i.value.trim()]));
}

function setPoint(point) {
  for (const i of $$("#point-inputs [data-var]")) if (i.dataset.var in point) i.value = point[i.dataset.var];
  placeMarker();
}

// The body of /v1/trajectories/plot: the problem of the set shown, with the checked control points.
function trajectoryBody(controlPoints) {
  const keys = ["model", "parameters", "symbolic_parameters", "horizon", "flat_outputs", "constraints", "semantics"];
  const body = Object.fromEntries(keys.filter((k) => k in state.request).map((k) => [k, state.request[k]]));
  return { ...body, control_points: controlPoints };
}

function boundsText(c) {
  const op = c.strict ? "<" : "≤";
  return `${c.lower ?? "−∞"} ${op} ${c.signal} ${op} ${c.upper ?? "+∞"}`;
}

const yesNo = (b) => el("span", { class: b ? "yes" : "no" }, b ? "yes" : "no");

function extremeNode(e) {
  if (!e) return el("span", {}, "—");
  return el("span", {}, exactNode(e), el("br"), "at t = ", exactNode(e.t));
}

function showReport(report) {
  const verdict = $("#verdict");
  verdict.dataset.satisfied = String(report.satisfied);
  verdict.className = report.satisfied ? "verdict yes" : "verdict no";
  verdict.textContent = report.satisfied
    ? "Feasible: every bound holds for every t in [0, T] (exact check)."
    : "Not feasible: a bound or a boundary condition fails (exact check; see below).";
  $("#report tbody").replaceChildren(...report.constraints.map((c) => {
    const fv = c.first_violation;
    const violation = fv
      ? el("span", {}, `${fv.bound} bound at t = `, exactNode(fv.t), fv.attained ? "" : " (fails just after)")
      : el("span", {}, "none");
    return el("tr", { "data-signal": c.signal, "data-satisfied": String(c.satisfied) },
      el("td", {}, c.signal), el("td", {}, boundsText(c)), el("td", {}, extremeNode(c.min)),
      el("td", {}, extremeNode(c.max)), el("td", {}, violation), el("td", {}, yesNo(c.satisfied)),
      el("td", {}, c.control_polygon_satisfied === undefined ? "—" : yesNo(c.control_polygon_satisfied)));
  }));
  $("#conditions tbody").replaceChildren(...(report.conditions ?? []).map((c) => el("tr", {},
    el("td", {}, c.output), el("td", {}, `${c.kind}, ${c.order === 0 ? "value" : `derivative ${c.order}`}`),
    el("td", {}, el("code", {}, String(c.expected))), el("td", {}, el("code", {}, String(c.actual))),
    el("td", {}, yesNo(c.satisfied)))));
  $("#control-points").textContent = Object.entries(report.control_points ?? {})
    .map(([y, cps]) => `control points of ${y}: (${cps.join(", ")})`).join("; ");
}

async function checkPoint() {
  const turn = ++state.checks;
  const set = state.set;
  const point = readPoint();
  hideError();
  $("#check-section").hidden = false;
  $("#verdict").textContent = "Checking…";
  $("#verdict").dataset.satisfied = "";
  $("#verdict").className = "verdict";
  $("#membership").textContent = "";
  $("#trajectory-plot").dataset.ready = "";
  try {
    const [inside, report] = await Promise.all([
      set.qe ? json("POST", `/v1/qe/${encodeURIComponent(set.qe.id)}/contains`, { points: [point] }) : null,
      json("POST", "/v1/trajectories/check", { feasible_set: set.id, point }),
    ]);
    if (turn !== state.checks) return;
    const where = Object.entries(point).map(([k, v]) => `${k} = ${v}`).join(", ");
    const membership = $("#membership");
    membership.dataset.inside = inside ? String(inside.contains[0]) : "";
    const semantics = state.request.semantics ?? "control_polygon";
    membership.textContent = inside
      ? `${where}: ${inside.contains[0] ? "inside" : "outside"} the exact feasible set (${semantics} semantics).`
      : `${where}: the set is certified boxes, so membership is left to the exact check below.`;
    if (inside && !inside.contains[0] && report.satisfied && semantics === "control_polygon") {
      // both answers are exact: the control-polygon set is a sufficient condition, smaller than the true set
      membership.append(" Its control polygon breaks a bound, yet the check shows the signals themselves keep them.");
    }
    showReport(report);
    const response = await api("POST", "/v1/trajectories/plot?format=svg", trajectoryBody(report.control_points));
    if (turn !== state.checks) return;
    const img = $("#trajectory-plot");
    const old = img.src;
    img.src = URL.createObjectURL(await response.blob());
    if (old.startsWith("blob:")) URL.revokeObjectURL(old);
    await img.decode();
    img.dataset.ready = "true";
  } catch (e) {
    if (turn === state.checks) {
      $("#verdict").textContent = "No answer: see the error above.";
      showError(e);
    }
  }
}

// ---------------------------------------------------------------- wiring

async function computeSet(event) {
  event.preventDefault();
  hideError();
  const button = $("#compute");
  button.disabled = true;
  const request = buildRequest();
  $("#request-json").textContent = JSON.stringify({ ...request, async: true }, null, 2);
  for (const id of ["#set", "#point-section", "#check-section"]) $(id).hidden = true;
  $("#set-plot").dataset.ready = "";
  state.axes = null;
  $("#job").hidden = false;
  $("#job-status").textContent = "Submitting…";
  $("#job-status").dataset.status = "";
  try {
    const accepted = await json("POST", "/v1/trajectories/feasible-set", { ...request, async: true });
    const job = await waitForJob(accepted.url);
    state.request = request;
    await showSet(await json("GET", job.result_url));
  } catch (e) {
    showError(e);
  } finally {
    button.disabled = false;
  }
}

async function pick() {
  hideError();
  try {
    const out = await json("POST", `/v1/trajectories/feasible-set/${encodeURIComponent(state.set.id)}/points`,
      { count: 1, strategy: $("#strategy").value });
    const p = out.points[0];
    if (!p) throw new ApiError(0, "no_point", "the set has no point to pick", {});
    setPoint(p.point);
    await checkPoint();
    if (p.margin_approx !== null && p.margin_approx !== undefined) {
      $("#membership").append(` Certified margin: a box of half-width ${p.margin} around it is inside `,
        approx(p.margin_approx), ".");
    }
  } catch (e) {
    showError(e);
  }
}

function clickPlot(event) {
  if (!state.axes) return;
  const rect = event.currentTarget.getBoundingClientRect();
  const xy = fromImage((event.clientX - rect.left) / rect.width, (event.clientY - rect.top) / rect.height);
  if (!xy) return; // outside the axes
  setPoint({ [state.axes.x]: xy[0], [state.axes.y]: xy[1] });
  checkPoint();
}

async function init() {
  $("#error-close").addEventListener("click", hideError);
  $("#problem").addEventListener("submit", computeSet);
  $("#add-constraint").addEventListener("click", () => $("#constraints tbody").append(constraintRow()));
  $("#model").addEventListener("change", () => {
    const model = state.models.get($("#model").value);
    fillForm(model, state.example?.model === model.name ? state.example : defaultsFor(model));
  });
  $("#set-plot").addEventListener("click", clickPlot);
  $("#point").addEventListener("submit", (e) => { e.preventDefault(); placeMarker(); checkPoint(); });
  $("#pick").addEventListener("click", pick);
  $("#window").addEventListener("submit", (e) => {
    e.preventDefault();
    const range = Object.fromEntries($$("#window input").map((i) => [i.name, i.value.trim()]).filter(([, v]) => v !== ""));
    drawSet(range).catch(showError);
  });
  try {
    const [models, spec] = await Promise.all([json("GET", "/v1/models"), json("GET", "/openapi.json")]);
    for (const m of models.models) state.models.set(m.name, m);
    $("#model").replaceChildren(...models.models.map((m) => el("option", { value: m.name }, m.name)));
    // the reference chapter's degree-3 vehicle, as the API documents it (service/examples.py)
    state.example = spec.paths["/v1/trajectories/feasible-set"]?.post?.requestBody?.content?.["application/json"]
      ?.examples?.vehicle?.value ?? null;
    const model = state.models.get(state.example?.model) ?? models.models[0];
    fillForm(model, state.example?.model === model.name ? state.example : defaultsFor(model));
    document.body.dataset.ready = "true";
  } catch (e) {
    showError(e);
  }
}

init();
