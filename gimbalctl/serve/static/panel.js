// The panel: shows serve's status stream and steers through serve's API, nothing more.

import { Api, ApiError, accessToken } from "./api.js";
import { Joystick } from "./joystick.js";
import { History } from "./plot.js";
import { MechanismView, apply, linkFrames } from "./view3d.js";

const STREAM_HZ = 20;
const LOCK_WARN_DEG = 15; // joint rates grow like 1/cos: about 4x this close to the lock
const STEPS = { 1: 0.5, 2: 1, 3: 5, 4: 15 };
// key -> the jog it asks for, as `gimbalctl jog` (and its interactive mode) spells it
const JOGS = {
  ArrowLeft: ["pan", 1, "base"], ArrowRight: ["pan", -1, "base"],
  ArrowUp: ["tilt", -1, "camera"], ArrowDown: ["tilt", 1, "camera"],
  "[": ["roll", -1, "camera"], "]": ["roll", 1, "camera"],
};

const $ = (id) => document.getElementById(id);
const api = new Api(accessToken());
const view = new MechanismView($("scene"));
const recent = new History($("plot"));
let latest = null;
let step = 5;

/**
 * Jog key presses in turn, each step waited for: like the interactive jog, the camera
 * heads for the sum of the steps asked for. Stop and home drop the steps not yet begun.
 */
const jogs = {
  chain: Promise.resolve(),
  epoch: 0,
  add(body) {
    const epoch = this.epoch;
    this.chain = this.chain.then(() => epoch === this.epoch
      && act(() => api.call("jog", { ...body, wait: true })));
  },
  dropQueued() {
    this.epoch += 1;
  },
};

function showError(message) {
  const box = $("error");
  box.textContent = message ? `gimbalctl: error: ${message}` : "";
  box.hidden = !message;
}

/** Run an API action; its error, in serve's words, goes to the error line. */
async function act(action) {
  try {
    const answer = await action();
    showError("");
    return answer;
  } catch (error) {
    if (!(error instanceof ApiError)) throw error;
    showError(error.message);
    return null;
  }
}

const fixed = (values, digits) => values.map((v) => v.toFixed(digits)).join(", ");

/**
 * Show a stream message: its status record; its fault (serve's words) when the loop stopped
 * on one; goals and orientation error, for the plot, where it carries them.
 */
function showMessage({ status, fault, goal_deg: goals, orientation_error_deg: error }) {
  if (fault) showError(fault);
  showStatus(status);
  recent.add(Date.now() / 1000, status.joints_deg, goals, error);
}

/** Show a status record (the one `status --json` prints). */
function showStatus(status) {
  latest = status;
  const names = Object.keys(status.joints_deg);
  const joints = names.map((n) => status.joints_deg[n]);
  $("name").textContent = status.name;
  $("quaternion").textContent = fixed(status.quaternion, 4);
  $("sequence").textContent = status.sequence;
  $("euler").textContent = `${fixed(status.euler_deg, 2)} °`;
  $("joints").textContent = names.map((n, i) => `${n} ${joints[i].toFixed(2)}°`).join("  ");
  const { azimuth, elevation } = status.pointing_deg;
  $("pointing").textContent = `${fixed([azimuth, elevation], 2)} °`;
  // A pan-tilt head: two joints, no roll to give; its lock is the keyhole (pan undefined).
  const head = names.length === 2;
  $("residual-row").hidden = !head;
  $("roll-residual").textContent = `${status.roll_residual_deg.toFixed(2)}°`;
  $("roll-keys").hidden = head;
  $("stabilise").textContent = status.stabilise;
  $("stabilise-axes").textContent = Object.entries(status.stabilise_axes)
    .map(([axis, mode]) => `${axis} ${mode}`).join(", ") || "–";
  $("earth").textContent = status.earth ? `${fixed(status.earth.euler_deg, 2)} °` : "–";
  const lock = status.lock_distance_deg;
  const where = head ? "the keyhole" : "gimbal lock";
  $("lock").value = lock;
  $("lock-name").textContent = where;
  $("lock-text").textContent = `${lock.toFixed(1)}°`;
  const warning = $("lock-warning");
  warning.hidden = lock >= LOCK_WARN_DEG;
  warning.textContent = `near ${where}: ${lock.toFixed(1)}° away, the `
    + `${head ? "pan turns" : "joints turn"} fast here`;
  view.show(status.sequence, joints.map((d) => (d * Math.PI) / 180));
  showServos(status.servos);
}

function showServos(servos) {
  const rows = servos.map((s) => {
    const row = document.createElement("tr");
    const cells = [s.servo_id, s.axis, s.model, `${s.temperature_c.toFixed(0)} °C`,
      `${s.voltage_v.toFixed(1)} V`, `${s.load_pct.toFixed(1)} %`, s.torque_on ? "on" : "off",
      s.hardware_errors.join(", ") || "–"];
    for (const text of cells) {
      const cell = document.createElement("td");
      cell.textContent = text;
      row.append(cell);
    }
    if (s.hardware_errors.length) row.className = "fault";
    return row;
  });
  $("servo-rows").replaceChildren(...rows);
}

function setLink(text, ok) {
  const link = $("link");
  link.textContent = text;
  link.className = ok ? "up" : "down";
}

const stream = api.stream(STREAM_HZ, {
  onStatus: showMessage,
  onAnswer: (answer) => {
    // what serve last took from this page: the operator sees a stop land
    if (answer.type === "stop") $("steering").textContent = "stopped";
    else if (answer.type === "rate" && joystick.held) $("steering").textContent = "turning";
  },
  onOpen: () => setLink("connected", true),
  onClose: () => {
    setLink("connection lost: stopped steering", false);
    joystick.release(); // serve lets the last rate lapse; the stick must not resume it
  },
  onError: showError,
});

/** Brake: on the stream, behind any rate already sent; over HTTP when the stream is down. */
function brake() {
  if (!stream.stop()) act(() => api.call("stop", {}));
}

/** Stop, whatever is steering: queued jog steps are dropped, a held stick lets go. */
function stop() {
  jogs.dropQueued();
  if (joystick.held) joystick.release();
  else brake();
}

const joystick = new Joystick($("joystick"), $("knob"), {
  onRate: (pan, tilt) => {
    if (!latest) return;
    const top = Number($("max-rate").value) || 0;
    // pan about the base's up axis (the horizon stays level), tilt about the camera's left
    const names = Object.keys(latest.joints_deg);
    const joints = names.map((n) => (latest.joints_deg[n] * Math.PI) / 180);
    const left = apply(linkFrames(latest.sequence, joints).at(-1), [0, 1, 0]);
    const rate = left.map((v, i) => -tilt * top * v + (i === 2 ? -pan * top : 0));
    stream.rate(rate, "base");
  },
  onRelease: brake,
});

function numbersIn(text) {
  return text.split(",").map((s) => s.trim()).map((s) => (s !== "" && Number.isFinite(Number(s)) ? Number(s) : s));
}

/** Show the plan of a goto's answer; a refused goto (no answer) planned nothing. */
function showPlan(answer) {
  const plan = answer && (answer.planned || answer);
  $("plan").textContent = plan && plan.duration_s !== undefined
    ? `${plan.duration_s.toFixed(2)} s on the ${plan.path} path` : "–";
}

for (const form of document.querySelectorAll("#goto form")) {
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    const kind = form.dataset.kind;
    const body = { [kind]: numbersIn(form.elements[kind].value) };
    if (form.elements.order && form.elements.order.value.trim()) body.order = form.elements.order.value.trim();
    for (const [id, key] of [["speed", "speed"], ["duration", "duration"]]) {
      if ($(id).value !== "") body[key] = Number($(id).value);
    }
    showPlan(await act(() => api.call("goto", body)));
  });
}

async function home() {
  jogs.dropQueued();
  showPlan(await act(() => api.call("home", {})));
}

$("home").addEventListener("click", home);
$("stop").addEventListener("click", stop);
$("torque-on").addEventListener("click", () => act(() => api.call("torque", { on: true })));
$("torque-off").addEventListener("click", () => act(() => api.call("torque", { on: false })));
$("stabilise-on").addEventListener("click", () => act(() => api.call("stabilise", { on: true })));
$("stabilise-off").addEventListener("click", () => act(() => api.call("stabilise", { on: false })));

document.addEventListener("keydown", (event) => {
  if (event.target instanceof HTMLInputElement || event.ctrlKey || event.metaKey || event.altKey) return;
  const jog = JOGS[event.key];
  if (jog) {
    const [axis, sign, frame] = jog;
    jogs.add({ axis, degrees: sign * step, frame });
  } else if (event.key in STEPS) {
    step = STEPS[event.key];
    $("step").textContent = String(step);
  } else if (event.key === " ") {
    stop();
  } else if (event.key === "h") {
    home();
  } else {
    return;
  }
  event.preventDefault();
});

addEventListener("pagehide", () => stream.close());
// A token pasted into an open tab changes only the fragment: start again with it.
addEventListener("hashchange", () => /token=/.test(location.hash) && location.reload());
act(async () => showStatus(await api.call("status")));
