// The last 30 s of goals, measured joints and orientation error (uPlot, vendored).
// The lines are those the stream carries: measured joints always; goals and the
// orientation error where serve sends them.

import { JOINT_COLOURS as COLOURS } from "./view3d.js";

const WINDOW_S = 30;
const REDRAW_MS = 200;

export class History {
  constructor(element) {
    this.element = element;
    this.plot = null;
    this.lines = null;
    this.columns = null;
    this.drawn = 0;
  }

  /**
   * Add one sample at `t` seconds: `measured` and `goals` in degrees by axis name
   * (goals may be absent), `error` in degrees (or absent).
   */
  add(t, measured, goals, error) {
    if (!this.plot) this.setup(Object.keys(measured), Boolean(goals), error != null);
    const row = [t, ...this.lines.map((line) => line.value(measured, goals, error) ?? null)];
    row.forEach((v, i) => this.columns[i].push(v));
    const old = this.columns[0].findIndex((v) => v >= t - WINDOW_S);
    if (old > 0) this.columns.forEach((column) => column.splice(0, old));
    const now = performance.now();
    if (now - this.drawn > REDRAW_MS) {
      this.drawn = now;
      this.plot.setData(this.columns);
    }
  }

  setup(names, withGoals, withError) {
    this.lines = [];
    names.forEach((name, i) => {
      if (withGoals) {
        this.lines.push({ value: (m, g) => g[name],
          series: { label: `${name} goal`, stroke: COLOURS[i], dash: [6, 4], scale: "deg" } });
      }
      this.lines.push({ value: (m) => m[name],
        series: { label: `${name} measured`, stroke: COLOURS[i], width: 2, scale: "deg" } });
    });
    const axes = [{}, { scale: "deg", label: "°" }];
    if (withError) {
      this.lines.push({ value: (m, g, e) => e,
        series: { label: "orientation error", stroke: "#7048e8", scale: "err" } });
      axes.push({ scale: "err", side: 1, label: "error °", grid: { show: false } });
    }
    this.columns = [[], ...this.lines.map(() => [])];
    this.plot = new window.uPlot({
      width: Math.max(300, this.element.clientWidth),
      height: 240,
      series: [{}, ...this.lines.map((line) => line.series)],
      scales: { x: { time: true }, deg: {}, err: {} },
      axes,
      legend: { live: false },
    }, this.columns, this.element);
  }
}
