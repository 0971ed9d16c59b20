// A virtual joystick for rate control, for mouse and touch alike (pointer events).
// Right pans right, up tilts up. A deadband around the centre and an expo curve give
// fine control near the middle; letting go, or losing the link, stops the turn.

export const DEADBAND = 0.08;
export const EXPO = 0.5;
const REPEAT_MS = 100; // serve lets a rate lapse after 0.5 s: repeat well inside that

/** Stick deflection (-1..1) to rate fraction: zero inside the deadband, then expo. */
export function shaped(v) {
  const magnitude = Math.min(1, Math.abs(v));
  if (magnitude <= DEADBAND) return 0;
  const x = (magnitude - DEADBAND) / (1 - DEADBAND);
  return Math.sign(v) * ((1 - EXPO) * x + EXPO * x * x * x);
}

export class Joystick {
  /**
   * `onRate(pan, tilt)` gets rate fractions while held, repeated; `onRelease()` once on
   * letting go (or on `release()`, e.g. when the connection drops).
   */
  constructor(pad, knob, { onRate, onRelease }) {
    this.pad = pad;
    this.knob = knob;
    this.onRate = onRate;
    this.onRelease = onRelease;
    this.deflection = null;
    this.timer = null;
    pad.style.touchAction = "none"; // a drag steers; it does not scroll the page
    pad.addEventListener("pointerdown", (e) => this.grab(e));
    pad.addEventListener("pointermove", (e) => this.move(e));
    pad.addEventListener("pointerup", () => this.release());
    pad.addEventListener("pointercancel", () => this.release());
    pad.addEventListener("lostpointercapture", () => this.release());
  }

  get held() {
    return this.deflection !== null;
  }

  grab(event) {
    event.preventDefault();
    this.pad.setPointerCapture(event.pointerId);
    this.move(event, true);
    this.timer = setInterval(() => this.send(), REPEAT_MS);
  }

  move(event, force = false) {
    if (!this.held && !force) return;
    const box = this.pad.getBoundingClientRect();
    const radius = box.width / 2;
    let x = (event.clientX - box.left - radius) / radius;
    let y = (box.top + box.height / 2 - event.clientY) / radius;
    const length = Math.hypot(x, y);
    if (length > 1) [x, y] = [x / length, y / length];
    this.deflection = [x, y];
    this.knob.style.transform = `translate(${x * radius * 0.75}px, ${-y * radius * 0.75}px)`;
    this.pad.setAttribute("aria-valuetext", `pan ${shaped(x).toFixed(2)}, tilt ${shaped(y).toFixed(2)}`);
    this.send();
  }

  send() {
    if (this.held) this.onRate(shaped(this.deflection[0]), shaped(this.deflection[1]));
  }

  /** Let go: stop repeating, centre the knob, tell the owner once. */
  release() {
    if (!this.held) return;
    clearInterval(this.timer);
    this.timer = null;
    this.deflection = null;
    this.knob.style.transform = "";
    this.pad.setAttribute("aria-valuetext", "still");
    this.onRelease();
  }
}
