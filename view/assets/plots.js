// Line plots on a canvas against the robot clock, sharing one cursor (a vertical line).
"use strict";
window.TT = window.TT || {};

TT.COLOURS = ["#cf222e", "#1a7f37", "#1f6feb", "#9a6700", "#8250df", "#bf3989"];

TT.Plot = class {
  constructor(parent, title, columns, onPick) {
    this.title = title;
    this.columns = columns;
    this.canvas = document.createElement("canvas");
    this.canvas.dataset.plot = title;
    parent.appendChild(this.canvas);
    this.t = [];
    this.v = [];
    this.cursor = null;
    this.range = null;
    this.canvas.addEventListener("click", (e) => {
      if (!onPick || !this.t.length) return;
      const box = this.canvas.getBoundingClientRect();
      const [t0, t1] = this.xRange();
      const x = (e.clientX - box.left - this.padL) / (box.width - this.padL - 6);
      onPick(t0 + Math.min(1, Math.max(0, x)) * (t1 - t0));
    });
  }

  setData(t, v) { this.t = t; this.v = v; }

  append(rows, keepS) {
    for (const r of rows) { this.t.push(r[0]); this.v.push(r.slice(1)); }
    if (keepS && this.t.length) {
      const tMin = this.t[this.t.length - 1] - keepS;
      let k = 0;
      while (k < this.t.length && this.t[k] < tMin) k++;
      if (k > 0) { this.t.splice(0, k); this.v.splice(0, k); }
    }
  }

  xRange() {
    if (this.range) return this.range;
    if (!this.t.length) return [0, 1];
    const a = this.t[0], b = this.t[this.t.length - 1];
    return [a, b > a ? b : a + 1];
  }

  draw() {
    const c = this.canvas, dpr = window.devicePixelRatio || 1;
    const w = c.clientWidth, h = c.clientHeight;
    if (c.width !== Math.round(w * dpr)) { c.width = Math.round(w * dpr); c.height = Math.round(h * dpr); }
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    this.padL = 46;
    const top = 16, bottom = h - 14, right = w - 6;
    let lo = Infinity, hi = -Infinity;
    for (const row of this.v) for (const x of row) if (x !== null && isFinite(x)) { lo = Math.min(lo, x); hi = Math.max(hi, x); }
    if (!isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-9) { hi += 0.5; lo -= 0.5; }
    const [t0, t1] = this.xRange();
    const X = (t) => this.padL + (t - t0) / (t1 - t0) * (right - this.padL);
    const Y = (y) => bottom - (y - lo) / (hi - lo) * (bottom - top);
    g.strokeStyle = "#d0d7de"; g.lineWidth = 1;
    g.strokeRect(this.padL, top, right - this.padL, bottom - top);
    g.fillStyle = "#57606a"; g.font = "10px system-ui";
    g.fillText(hi.toPrecision(3), 2, top + 8);
    g.fillText(lo.toPrecision(3), 2, bottom);
    g.fillText(t0.toFixed(2) + " s", this.padL, h - 2);
    g.fillText(t1.toFixed(2) + " s", right - 44, h - 2);
    if (lo < 0 && hi > 0) { g.beginPath(); g.moveTo(this.padL, Y(0)); g.lineTo(right, Y(0)); g.stroke(); }
    let legend = this.padL + 4;
    const ncol = this.v.length ? this.v[0].length : this.columns.length;
    for (let k = 0; k < ncol; k++) {
      g.strokeStyle = TT.COLOURS[k % TT.COLOURS.length]; g.lineWidth = 1.2;
      g.beginPath();
      let pen = false;
      for (let n = 0; n < this.t.length; n++) {
        const y = this.v[n][k];
        if (y === null || !isFinite(y)) { pen = false; continue; }
        const px = X(this.t[n]), py = Y(y);
        if (pen) g.lineTo(px, py); else { g.moveTo(px, py); pen = true; }
      }
      g.stroke();
      g.fillStyle = g.strokeStyle;
      const label = this.columns[k] || ("c" + k);
      g.fillText(label, legend, top - 4);
      legend += g.measureText(label).width + 8;
    }
    g.fillStyle = "#1f2328"; g.font = "600 10px system-ui";
    g.fillText(this.title, right - g.measureText(this.title).width - 2, top - 4);
    if (this.cursor !== null) {
      g.strokeStyle = "#24292f"; g.lineWidth = 1; g.setLineDash([3, 3]);
      g.beginPath(); g.moveTo(X(this.cursor), top); g.lineTo(X(this.cursor), bottom); g.stroke();
      g.setLineDash([]);
    }
  }
};
