// The last 30 s of goals, measured joints and orientation error (uPlot, vendored).

const WINDOW_S = 30;
const COLOURS = ["#d9480f", "#2f9e44", "#1971c2"];
const REDRAW_MS = 200;

export class History {
  constructor(element) {
    this.element = element;
    this.names = null;
    this.columns = null;
    this.plot = null;
    this.drawn = 0;
  }

  /** Start the plot for the axes `names` (base to camera). */
  setup(names) {
    this.names = names;
    this.columns = [[], ...names.flatMap(() => [[], []]), []];
    const series = [{}];
    names.forEach((name, i) => {
      series.push({ label: `${name} goal`, stroke: COLOURS[i], dash: [6, 4], scale: "deg" });
      series.push({ label: `${name} measured`, stroke: COLOURS[i], width: 2, scale: "deg" });
    });
    series.push({ label: "orientation error", stroke: "#7048e8", scale: "err" });
    const width = Math.max(300, this.element.clientWidth);
    this.plot = new window.uPlot({
      width,
      height: 240,
      series,
      scales: { x: { time: true }, deg: {}, err: {} },
      axes: [{}, { scale: "deg", label: "°" }, { scale: "err", side: 1, label: "error °", grid: { show: false } }],
      legend: { live: false },
    }, this.columns, this.element);
  }

  /**
   * Add one sample at `t` seconds: `measured` and `goals` in degrees by axis name
   * (goals may be absent), `error` in degrees (or null).
   */
  add(t, measured, goals, error) {
    if (!this.plot) return;
    const [time, ...rest] = this.columns;
    time.push(t);
    this.names.forEach((name, i) => {
      rest[2 * i].push(goals ? goals[name] : null);
      rest[2 * i + 1].push(measured[name]);
    });
    rest[rest.length - 1].push(error ?? null);
    const old = time.findIndex((v) => v >= t - WINDOW_S);
    if (old > 0) this.columns.forEach((column) => column.splice(0, old));
    const now = performance.now();
    if (now - this.drawn > REDRAW_MS) {
      this.drawn = now;
      this.plot.setData(this.columns);
    }
  }
}
