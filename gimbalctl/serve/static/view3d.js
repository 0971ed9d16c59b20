// A live 3-D drawing of the mechanism on a 2-D canvas: base, the joints in the config's
// axis order (three, or a pan-tilt head's two), the camera and its field of view. Canvas 2-D rather than WebGL,
// so it draws the same on any phone, in a headless browser and without a GPU.
// Frames are REP-103 (x forward, y left, z up); a joint turns right-handed about its axis.

const UNIT = { x: [1, 0, 0], y: [0, 1, 0], z: [0, 0, 1] };
export const JOINT_COLOURS = ["#d9480f", "#2f9e44", "#1971c2"]; // base to camera, also in the plot
const FOV_DEG = [60, 34]; // the drawn field of view: a 16:9 lens of 60° across

/** The rotation matrix of `angle` radians about unit vector `axis` (rows). */
function rotation(axis, angle) {
  const [x, y, z] = axis;
  const c = Math.cos(angle), s = Math.sin(angle), t = 1 - c;
  return [
    [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
    [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
    [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
  ];
}

function multiply(a, b) {
  return a.map((row) => [0, 1, 2].map((j) => row[0] * b[0][j] + row[1] * b[1][j] + row[2] * b[2][j]));
}

export function apply(m, v) {
  return m.map((row) => row[0] * v[0] + row[1] * v[1] + row[2] * v[2]);
}

const add = (a, b) => a.map((v, i) => v + b[i]);
const scale = (a, k) => a.map((v) => v * k);

/**
 * Each joint's frame (base to camera) for `sequence` ("ZYX") and `joints` (radians): one
 * per joint given, so the last is the camera's (a pan-tilt head's two: no roll).
 */
export function linkFrames(sequence, joints) {
  const frames = [];
  let m = rotation(UNIT.z, 0);
  for (let i = 0; i < joints.length; i += 1) {
    m = multiply(m, rotation(UNIT[sequence[i].toLowerCase()], joints[i]));
    frames.push(m);
  }
  return frames;
}

export class MechanismView {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.azimuth = -0.6; // the viewer's place around the base, radians
    this.elevation = 0.45;
    this.state = null;
    this.orbitOnDrag();
  }

  /** Draw the mechanism for `sequence` and `joints` (radians, base to camera; a ring each). */
  show(sequence, joints) {
    this.state = { sequence, joints };
    this.draw();
  }

  orbitOnDrag() {
    let last = null;
    this.canvas.addEventListener("pointerdown", (e) => {
      last = [e.clientX, e.clientY];
      this.canvas.setPointerCapture(e.pointerId);
    });
    this.canvas.addEventListener("pointermove", (e) => {
      if (!last) return;
      this.azimuth -= (e.clientX - last[0]) * 0.01;
      this.elevation = Math.max(-1.4, Math.min(1.4, this.elevation + (e.clientY - last[1]) * 0.01));
      last = [e.clientX, e.clientY];
      this.draw();
    });
    const end = () => { last = null; };
    this.canvas.addEventListener("pointerup", end);
    this.canvas.addEventListener("pointercancel", end);
  }

  /** Screen position and depth of a world point, for a viewer orbiting the base. */
  project(p) {
    const { width, height } = this.canvas;
    const view = multiply(rotation(UNIT.y, this.elevation), rotation(UNIT.z, -this.azimuth));
    // The viewer stands 6 units out along the view's x axis, looking back: its right is +y.
    const [depth, right, up] = apply(view, p);
    const distance = 6 - depth;
    const f = Math.min(width, height) * 2.1;
    return [width / 2 + (f * right) / distance, height * 0.66 - (f * up) / distance, distance];
  }

  polyline(points, colour, width = 2, fill = null) {
    const { ctx } = this;
    ctx.beginPath();
    points.map((p) => this.project(p)).forEach(([x, y], i) => (i ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
    if (fill) {
      ctx.closePath();
      ctx.fillStyle = fill;
      ctx.fill();
    }
    ctx.strokeStyle = colour;
    ctx.lineWidth = width;
    ctx.stroke();
  }

  /** A ring about `axis` (world) at `centre`: shows where a joint turns. */
  ring(centre, frame, axisLetter, radius, colour) {
    const axis = UNIT[axisLetter];
    const u = axis[0] ? UNIT.y : UNIT.x;
    const w = [axis[1] * u[2] - axis[2] * u[1], axis[2] * u[0] - axis[0] * u[2], axis[0] * u[1] - axis[1] * u[0]];
    const points = [];
    for (let k = 0; k <= 32; k += 1) {
      const a = (k / 32) * 2 * Math.PI;
      points.push(add(centre, apply(frame, add(scale(u, radius * Math.cos(a)), scale(w, radius * Math.sin(a))))));
    }
    this.polyline(points, colour, 3);
    this.polyline([add(centre, apply(frame, scale(axis, -radius * 1.4))),
      add(centre, apply(frame, scale(axis, radius * 1.4)))], colour, 1);
  }

  draw() {
    const { ctx, canvas } = this;
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    this.drawGround();
    if (!this.state) return;
    const { sequence, joints } = this.state;
    const frames = linkFrames(sequence, joints);
    const pivot = [0, 0, 1];
    this.polyline([[0, 0, 0.1], pivot], "#495057", 6); // the post from the base to the joints
    frames.forEach((frame, i) => {
      const parent = i ? frames[i - 1] : rotation(UNIT.z, 0);
      this.ring(pivot, parent, sequence[i].toLowerCase(), 0.75 - 0.17 * i, JOINT_COLOURS[i]);
    });
    this.drawCamera(pivot, frames[frames.length - 1]);
  }

  drawGround() {
    const r = 0.9;
    this.polyline([[-r, -r, 0], [r, -r, 0], [r, r, 0], [-r, r, 0]], "#868e96", 1, "rgba(134,142,150,0.15)");
    this.polyline([[0, 0, 0], [1.6, 0, 0]], "#c92a2a", 2); // base x: forward
    this.polyline([[0, 0, 0], [0, 1.6, 0]], "#2b8a3e", 2); // base y: left
  }

  drawCamera(centre, frame) {
    const at = (x, y, z) => add(centre, apply(frame, [x, y, z]));
    const [h, v] = FOV_DEG.map((d) => Math.tan((d * Math.PI) / 360));
    const body = [[-0.35, 0.2, 0.14], [0.25, 0.2, 0.14], [0.25, -0.2, 0.14], [-0.35, -0.2, 0.14]];
    this.polyline(body.map(([x, y, z]) => at(x, y, z)), "#212529", 2, "rgba(33,37,41,0.55)");
    this.polyline(body.map(([x, y, z]) => at(x, y, -z)), "#212529", 2, "rgba(33,37,41,0.35)");
    body.forEach(([x, y, z]) => this.polyline([at(x, y, z), at(x, y, -z)], "#212529", 2));
    const lensRing = [];
    for (let k = 0; k <= 16; k += 1) {
      const a = (k / 16) * 2 * Math.PI;
      lensRing.push(at(0.25, 0.1 * Math.cos(a), 0.1 * Math.sin(a)));
    }
    this.polyline(lensRing, "#f08c00", 2, "rgba(240,140,0,0.6)");
    const reach = 0.9;
    const corners = [[1, 1], [1, -1], [-1, -1], [-1, 1]].map(([a, b]) => at(reach, a * h * reach, b * v * reach));
    const lens = at(0.25, 0, 0);
    corners.forEach((c) => this.polyline([lens, c], "#f08c00", 1));
    this.polyline(corners, "#f08c00", 2, "rgba(240,140,0,0.18)");
    this.polyline([at(reach, 0, v * reach), at(reach, 0, v * reach * 1.25)], "#f08c00", 2); // up
  }
}
