/* slameval report renderer: plain JavaScript on <canvas>, no library, no network.
   Reads the embedded data (#slameval-data), draws the panels, and handles pan (drag), zoom
   (wheel), reset (double-click) and hover (tooltip with the values of the nearest point).
   Every text from the data is set with textContent, never parsed as HTML. */
(function () {
  "use strict";

  var D = JSON.parse(document.getElementById("slameval-data").textContent);
  var PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
                 "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
  var VIRIDIS = [[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141],
                 [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37]];
  var AX = { x: 0, y: 1, z: 2 };
  var tip = document.getElementById("tooltip");
  var api = { ready: false, plots: {}, errors: [] };
  window.slameval = api;

  // ------------------------------------------------------------------ helpers

  function dec(s, T) {
    if (s === null || s === undefined) return null;
    var bin = atob(s), n = bin.length, u = new Uint8Array(n);
    for (var i = 0; i < n; i++) u[i] = bin.charCodeAt(i);
    return new T(u.buffer);
  }

  function el(tag, cls, text) {
    var e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined && text !== null) e.textContent = String(text);
    return e;
  }

  function fmt(v) {
    if (v === null || v === undefined) return "\u2014";
    if (typeof v !== "number") return String(v);
    if (!isFinite(v)) return String(v);
    if (v === 0) return "0";
    var a = Math.abs(v);
    if (a >= 1e-4 && a < 1e6) return String(Number(v.toPrecision(6)));
    return v.toExponential(5).replace(/\.?0+e/, "e");
  }

  function colourOf(i) { return PALETTE[i % PALETTE.length]; }

  var JUMP_COLOURS = { tracking_failure: "#d62728", loop_closure: "#9467bd", unknown: "#ff7f0e" };

  function cross(c, x, y, r) {
    c.beginPath(); c.moveTo(x - r, y - r); c.lineTo(x + r, y + r); c.moveTo(x - r, y + r); c.lineTo(x + r, y - r);
    c.stroke();
  }

  // a curve's colour: its estimate's, grey for the reference of a trajectory page
  function lineColour(i) { return E[i].isRef ? "#777" : colourOf(i - (E[0].isRef ? 1 : 0)); }

  function cmap(t) {
    if (!(t >= 0)) t = 0;
    if (t > 1) t = 1;
    var x = t * (VIRIDIS.length - 1), i = Math.min(Math.floor(x), VIRIDIS.length - 2), f = x - i;
    var a = VIRIDIS[i], b = VIRIDIS[i + 1];
    return "rgb(" + Math.round(a[0] + f * (b[0] - a[0])) + "," + Math.round(a[1] + f * (b[1] - a[1])) + "," +
      Math.round(a[2] + f * (b[2] - a[2])) + ")";
  }

  function stampText(st, j) {
    if (!st) return null;
    var ns = String(st.ns[j]);
    while (ns.length < 9) ns = "0" + ns;
    return String(st.sec[j]) + "." + ns;
  }

  function breakSet(s) {
    // positions k where a line restarts after a gap (no segment from k - 1 to k)
    var out = {}, a = dec(s, Int32Array);
    if (a) for (var i = 0; i < a.length; i++) out[a[i]] = true;
    return out;
  }

  function decodeStamps(s) {
    return s ? { sec: dec(s.sec, Float64Array), ns: dec(s.ns, Int32Array) } : null;
  }

  function niceStep(range, count) {
    var raw = range / Math.max(count, 1), p = Math.pow(10, Math.floor(Math.log10(raw))), r = raw / p;
    return (r < 1.5 ? 1 : r < 3 ? 2 : r < 7 ? 5 : 10) * p;
  }

  function tickLabel(v, step) {
    if (Math.abs(v) < step * 1e-9) v = 0;
    var d = Math.max(0, Math.min(12, -Math.floor(Math.log10(step) + 1e-9)));
    var a = Math.abs(v);
    if (a !== 0 && (a >= 1e7 || a < 1e-5)) return v.toExponential(2);
    return v.toFixed(d);
  }

  // ------------------------------------------------------------------ tooltip

  function showTip(lines, attrs, cx, cy) {
    tip.textContent = "";
    for (var i = 0; i < lines.length; i++) {
      var row = el("div", i === 0 ? "tip-head" : "tip-row", lines[i]);
      tip.appendChild(row);
    }
    Object.keys(tip.dataset).forEach(function (k) { delete tip.dataset[k]; });
    Object.keys(attrs || {}).forEach(function (k) {
      if (attrs[k] !== null && attrs[k] !== undefined) tip.dataset[k] = String(attrs[k]);
    });
    tip.hidden = false;
    var w = tip.offsetWidth, h = tip.offsetHeight;
    var x = cx + 16, y = cy + 16;
    if (x + w > window.innerWidth - 4) x = cx - w - 16;
    if (y + h > window.innerHeight - 4) y = cy - h - 16;
    tip.style.left = Math.max(x, 2) + "px";
    tip.style.top = Math.max(y, 2) + "px";
  }

  function hideTip() { tip.hidden = true; }

  // ------------------------------------------------------------------ Plot: axes, pan, zoom, hover

  function Plot(host, o) {
    this.o = Object.assign({ equal: false, xlabel: "", ylabel: "", top: 0, xticks: null }, o);
    this.host = host;
    this.canvas = el("canvas", "main");
    this.overlay = el("canvas", "overlay");
    host.appendChild(this.canvas);
    host.appendChild(this.overlay);
    this.ctx = this.canvas.getContext("2d");
    this.octx = this.overlay.getContext("2d");
    this.m = { l: 64, r: 14, t: 10 + this.o.top, b: 42 };
    this.cx = 0; this.cy = 0; this.sx = 1; this.sy = 1;
    this.bounds = [0, 1, 0, 1];
    this.pending = false;
    this.size();
    this.bind();
  }

  Plot.prototype.size = function () {
    var dpr = window.devicePixelRatio || 1;
    this.w = Math.max(this.host.clientWidth, 120);
    this.h = Math.max(this.host.clientHeight, 120);
    [this.canvas, this.overlay].forEach(function (c) {
      c.width = Math.round(this.w * dpr); c.height = Math.round(this.h * dpr);
      c.style.width = this.w + "px"; c.style.height = this.h + "px";
    }, this);
    this.dpr = dpr;
    this.pw = Math.max(this.w - this.m.l - this.m.r, 10);
    this.ph = Math.max(this.h - this.m.t - this.m.b, 10);
  };

  Plot.prototype.home = function (b) { this.bounds = b; this.reset(); };

  Plot.prototype.reset = function () {
    var b = this.bounds, x0 = b[0], x1 = b[1], y0 = b[2], y1 = b[3];
    if (!(x1 > x0)) { x0 -= 0.5; x1 += 0.5; }
    if (!(y1 > y0)) { y0 -= 0.5; y1 += 0.5; }
    var px = (x1 - x0) * 0.04, py = (y1 - y0) * 0.06;
    this.sx = this.pw / (x1 - x0 + 2 * px);
    this.sy = this.ph / (y1 - y0 + 2 * py);
    if (this.o.equal) { this.sx = this.sy = Math.min(this.sx, this.sy); }
    this.cx = (x0 + x1) / 2; this.cy = (y0 + y1) / 2;
    this.render();
  };

  Plot.prototype.X = function (x) { return this.m.l + this.pw / 2 + (x - this.cx) * this.sx; };
  Plot.prototype.Y = function (y) { return this.m.t + this.ph / 2 - (y - this.cy) * this.sy; };
  Plot.prototype.invX = function (px) { return this.cx + (px - this.m.l - this.pw / 2) / this.sx; };
  Plot.prototype.invY = function (py) { return this.cy - (py - this.m.t - this.ph / 2) / this.sy; };

  Plot.prototype.render = function () {
    var self = this;
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(function () { self.pending = false; self.draw(); });
  };

  Plot.prototype.draw = function () {
    var c = this.ctx, m = this.m, pw = this.pw, ph = this.ph;
    c.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    c.clearRect(0, 0, this.w, this.h);
    c.font = "11px system-ui, sans-serif";
    c.lineWidth = 1;
    // grid and ticks
    var x0 = this.invX(m.l), x1 = this.invX(m.l + pw), y0 = this.invY(m.t + ph), y1 = this.invY(m.t);
    c.strokeStyle = "#e4e4e4"; c.fillStyle = "#444";
    c.textAlign = "center"; c.textBaseline = "top";
    var i, v, p;
    if (this.o.xticks) {
      for (i = 0; i < this.o.xticks.length; i++) {
        p = this.X(i);
        if (p < m.l - 1 || p > m.l + pw + 1) continue;
        c.fillText(this.o.xticks[i], p, m.t + ph + 5);
      }
    } else {
      var sx = niceStep(x1 - x0, pw / 80);
      for (v = Math.ceil(x0 / sx) * sx; v <= x1; v += sx) {
        p = Math.round(this.X(v)) + 0.5;
        c.beginPath(); c.moveTo(p, m.t); c.lineTo(p, m.t + ph); c.stroke();
        c.fillText(tickLabel(v, sx), p, m.t + ph + 5);
      }
    }
    var sy = niceStep(y1 - y0, ph / 40);
    c.textAlign = "right"; c.textBaseline = "middle";
    for (v = Math.ceil(y0 / sy) * sy; v <= y1; v += sy) {
      p = Math.round(this.Y(v)) + 0.5;
      c.beginPath(); c.moveTo(m.l, p); c.lineTo(m.l + pw, p); c.stroke();
      c.fillText(tickLabel(v, sy), m.l - 5, p);
    }
    // content, clipped to the plot area
    c.save();
    c.beginPath(); c.rect(m.l, m.t, pw, ph); c.clip();
    try { this.o.draw(c, this); } catch (e) { api.errors.push(String(e)); throw e; }
    c.restore();
    if (this.o.drawTop) {
      c.save();
      c.beginPath(); c.rect(m.l, 0, pw, m.t); c.clip();
      this.o.drawTop(c, this);
      c.restore();
    }
    // frame and labels
    c.strokeStyle = "#888"; c.lineWidth = 1;
    c.strokeRect(m.l + 0.5, m.t + 0.5, pw, ph);
    c.fillStyle = "#222"; c.font = "12px system-ui, sans-serif";
    c.textAlign = "center"; c.textBaseline = "bottom";
    c.fillText(this.o.xlabel, m.l + pw / 2, this.h - 3);
    c.save();
    c.translate(13, m.t + ph / 2); c.rotate(-Math.PI / 2);
    c.textBaseline = "middle"; c.fillText(this.o.ylabel, 0, 0);
    c.restore();
    api.lastRender = performance.now();
  };

  Plot.prototype.bind = function () {
    var self = this, drag = null, hoverEv = null, hoverPending = false;
    var cv = this.overlay;
    function local(ev) {
      var r = cv.getBoundingClientRect();
      return [ev.clientX - r.left, ev.clientY - r.top];
    }
    cv.addEventListener("mousedown", function (ev) {
      if (ev.button !== 0) return;
      drag = { x: ev.clientX, y: ev.clientY, cx: self.cx, cy: self.cy };
      hideTip(); self.clearOverlay();
      ev.preventDefault();
    });
    window.addEventListener("mousemove", function (ev) {
      if (!drag) return;
      self.cx = drag.cx - (ev.clientX - drag.x) / self.sx;
      self.cy = drag.cy + (ev.clientY - drag.y) / self.sy;
      self.render();
    });
    window.addEventListener("mouseup", function () { drag = null; });
    cv.addEventListener("wheel", function (ev) {
      ev.preventDefault();
      var q = local(ev), f = Math.exp(-ev.deltaY * (ev.deltaMode === 1 ? 0.05 : 0.0015));
      var x = self.invX(q[0]), y = self.invY(q[1]);
      self.sx *= f; self.sy *= f;
      self.cx = x - (q[0] - self.m.l - self.pw / 2) / self.sx;
      self.cy = y + (q[1] - self.m.t - self.ph / 2) / self.sy;
      hideTip(); self.clearOverlay();
      self.render();
    }, { passive: false });
    cv.addEventListener("dblclick", function () { self.reset(); });
    cv.addEventListener("mousemove", function (ev) {
      if (drag || !self.o.hover) return;
      hoverEv = ev;
      if (hoverPending) return;
      hoverPending = true;
      requestAnimationFrame(function () {
        hoverPending = false;
        var e = hoverEv, q = local(e);
        var hit = self.o.hover(q[0], q[1], self);
        self.clearOverlay();
        if (!hit) { hideTip(); return; }
        if (hit.mark) {
          var o = self.octx;
          o.beginPath(); o.arc(hit.mark[0], hit.mark[1], 5, 0, 2 * Math.PI);
          o.lineWidth = 2; o.strokeStyle = "#000"; o.fillStyle = hit.colour || "#fff";
          o.fill(); o.stroke();
        }
        showTip(hit.lines, hit.attrs, e.clientX, e.clientY);
      });
    });
    cv.addEventListener("mouseleave", function () { hideTip(); self.clearOverlay(); });
  };

  Plot.prototype.clearOverlay = function () {
    var o = this.octx;
    o.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    o.clearRect(0, 0, this.w, this.h);
  };

  Plot.prototype.resize = function () { this.size(); this.reset(); };

  // ------------------------------------------------------------------ panels

  var panels = document.getElementById("panels");

  function panel(id, title, wide) {
    var box = el("section", "panel" + (wide ? " wide" : ""));
    box.id = "panel-" + id;
    var head = el("div", "panel-head");
    head.appendChild(el("h3", null, title));
    var tools = el("div", "tools");
    head.appendChild(tools);
    box.appendChild(head);
    var host = el("div", "plot");
    box.appendChild(host);
    panels.appendChild(box);
    return { box: box, host: host, tools: tools, head: head };
  }

  function buttons(tools, names, current, onPick) {
    var group = el("div", "seg");
    names.forEach(function (n) {
      var b = el("button", n === current ? "on" : "", n);
      b.type = "button";
      b.dataset.value = n;
      b.addEventListener("click", function () {
        Array.prototype.forEach.call(group.children, function (c) { c.className = c === b ? "on" : ""; });
        onPick(n);
      });
      group.appendChild(b);
    });
    tools.appendChild(group);
    return group;
  }

  function statsKey(target, S) {
    // the line styles of rmse / median / mean with their values (one row per estimate)
    var key = el("div", "statskey");
    S.forEach(function (e) {
      if (!e.stats) return;
      var row = el("div", "row");
      if (S.length > 1) row.appendChild(el("span", "name", e.label + ":"));
      [["rmse", "solid"], ["median", "dashed"], ["mean", "dotted"]].forEach(function (s) {
        var item = el("span", "item");
        var ln = el("span", "ln " + s[1]);
        ln.style.borderTopColor = S.length > 1 ? colourOf(E.indexOf(e)) : "#111";
        item.appendChild(ln);
        item.appendChild(el("span", "v", s[0] + " " + fmt(e.stats[s[0]])));
        row.appendChild(item);
      });
      key.appendChild(row);
    });
    target.appendChild(key);
  }

  function legend(target) {
    if (D.estimates.length < 2) return;
    var lg = el("div", "legend");
    D.estimates.forEach(function (e, i) {
      var item = el("span", "item");
      var sw = el("span", "swatch");
      sw.style.background = lineColour(i);
      item.appendChild(sw);
      item.appendChild(el("span", "name", e.label));
      lg.appendChild(item);
    });
    target.appendChild(lg);
  }

  var E = D.estimates.map(function (e) {
    return {
      label: e.label, n: e.n, idx: dec(e.idx, Int32Array), ref: dec(e.ref, Float32Array),
      est: dec(e.est, Float32Array), val: dec(e.val, Float64Array), vmin: e.vmin, vmax: e.vmax,
      stamps: decodeStamps(e.stamps), vec: dec(e.vec, Float32Array), start: e.start, end: e.end,
      stats: e.stats || null, dots: !!e.dots, breaks: breakSet(e.breaks), isRef: !!e.isRef, jumps: e.jumps || [],
      series: e.series ? {
        n: e.series.n, at: dec(e.series.at, Int32Array), err: dec(e.series.err, Float64Array),
        t: dec(e.series.t, Float64Array), d: dec(e.series.d, Float64Array),
        stamps: decodeStamps(e.series.stamps), breaks: breakSet(e.series.breaks)
      } : null
    };
  });

  function trajectoryPanel() {
    var onPath = E.every(function (e) { return e.dots; });
    var P = panel("trajectory", D.metric === "trajectories" ? "Trajectories"
                  : onPath ? "Trajectory: " + D.title.split(",")[0] + " at each pair's start on the reference"
                  : "Trajectory: estimate" + (E.length > 1 ? "s" : "") + " over the reference", true);
    var byValue = E.length === 1 && E[0].val !== null;
    var REF = dec(D.refLine, Float32Array), REFBREAKS = breakSet(D.refBreaks);
    var note = el("p", "hint", D.originNote);
    note.id = "origin-note";
    P.box.insertBefore(note, P.host);
    var proj = D.proj || (function () {  // start with the plane the motion spans most (KITTI: xz)
      var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
      for (var k = 0; k < REF.length; k++) {
        var c = k % 3, v = REF[k];
        if (v < lo[c]) lo[c] = v; if (v > hi[c]) hi[c] = v;
      }
      var ext = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]], best = "xy", area = -1;
      [["xy", 0, 1], ["xz", 0, 2], ["yz", 1, 2]].forEach(function (o) {
        var a = ext[o[1]] * ext[o[2]];
        if (a > area * 1.5 || (area <= 0 && a > area)) { area = a; best = o[0]; }
      });
      return best;
    })();
    var withVal = E.filter(function (e) { return e.val !== null; });
    var vmin = Math.min.apply(null, withVal.map(function (e) { return e.vmin; }));
    var vmax = Math.max.apply(null, withVal.map(function (e) { return e.vmax; }));
    var bar = null;
    buttons(P.tools, ["xy", "xz", "yz"], proj, function (n) { proj = n; plot.o.xlabel = D.axisLabels[n[0]];
      plot.o.ylabel = D.axisLabels[n[1]]; plot.home(bounds()); });
    if (withVal.length) {
      buttons(P.tools, ["by value", "by estimate"], byValue ? "by value" : "by estimate", function (n) {
        byValue = n === "by value"; bar.hidden = !byValue; plot.render();
      });
      bar = el("div", "colourbar");
      var grad = el("canvas", "grad");
      grad.width = 160; grad.height = 10;
      var g = grad.getContext("2d");
      for (var i = 0; i < 160; i++) { g.fillStyle = cmap(i / 159); g.fillRect(i, 0, 1, 10); }
      bar.appendChild(el("span", "lo", fmt(vmin)));
      bar.appendChild(grad);
      bar.appendChild(el("span", "hi", fmt(vmax)));
      bar.appendChild(el("span", "what", D.colourLabel));
      bar.hidden = !byValue;
      P.box.insertBefore(bar, P.host);
    }
    legend(P.box);

    function bounds() {
      var a = AX[proj[0]], b = AX[proj[1]], x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
      E.forEach(function (e) {
        [e.ref, e.est].forEach(function (arr) {
          for (var k = 0; k < arr.length; k += 3) {
            var x = arr[k + a], y = arr[k + b];
            if (x < x0) x0 = x; if (x > x1) x1 = x; if (y < y0) y0 = y; if (y > y1) y1 = y;
          }
        });
      });
      return [x0, x1, y0, y1];
    }

    function polyline(c, p, arr, breaks) {
      var a = AX[proj[0]], b = AX[proj[1]], n = arr.length / 3;
      c.beginPath();
      for (var k = 0; k < n; k++) {
        var x = p.X(arr[3 * k + a]), y = p.Y(arr[3 * k + b]);
        if (k === 0 || breaks[k]) c.moveTo(x, y); else c.lineTo(x, y);
      }
      c.stroke();
    }

    function dots(c, p, e, ei) {
      var a = AX[proj[0]], b = AX[proj[1]], span = vmax - vmin || 1;
      for (var j = 0; j < e.idx.length; j++) {
        c.fillStyle = byValue ? cmap((e.val[j] - vmin) / span) : colourOf(ei);
        c.beginPath(); c.arc(p.X(e.est[3 * j + a]), p.Y(e.est[3 * j + b]), 2, 0, 2 * Math.PI); c.fill();
      }
    }

    function marker(c, p, pt, shape, fill) {
      if (!pt) return;
      var x = p.X(pt[AX[proj[0]]]), y = p.Y(pt[AX[proj[1]]]);
      c.beginPath();
      if (shape === "o") c.arc(x, y, 5, 0, 2 * Math.PI); else c.rect(x - 5, y - 5, 10, 10);
      c.fillStyle = fill; c.fill(); c.lineWidth = 1; c.strokeStyle = "#000"; c.stroke();
    }

    function draw(c, p) {
      var a = AX[proj[0]], b = AX[proj[1]];
      c.lineJoin = "round";
      c.setLineDash([5, 4]); c.strokeStyle = "#777"; c.lineWidth = 1.2;
      polyline(c, p, REF, REFBREAKS);
      c.setLineDash([]);
      E.forEach(function (e, ei) {
        if (e.dots) { dots(c, p, e, ei); return; }
        if (e.isRef) return;  // drawn as the reference line
        if (e.vec) {  // error vectors joining matched poses (thinned)
          c.strokeStyle = "rgba(214,39,40,0.55)"; c.lineWidth = 0.8;
          c.beginPath();
          for (var k = 0; k < e.vec.length; k += 6) {
            c.moveTo(p.X(e.vec[k + a]), p.Y(e.vec[k + b]));
            c.lineTo(p.X(e.vec[k + 3 + a]), p.Y(e.vec[k + 3 + b]));
          }
          c.stroke();
        }
        c.lineWidth = 1.8;
        if (byValue && e.val) {
          var bins = 48, paths = [], span = vmax - vmin || 1, n = e.idx.length;
          for (var q = 0; q < bins; q++) paths.push([]);
          for (var j = 0; j + 1 < n; j++) {
            if (e.breaks[j + 1]) continue;  // no segment across a gap
            var v = Math.max(e.val[j], e.val[j + 1]);
            var bi = Math.min(bins - 1, Math.max(0, Math.floor((v - vmin) / span * bins)));
            paths[bi].push(j);
          }
          for (q = 0; q < bins; q++) {
            if (!paths[q].length) continue;
            c.strokeStyle = cmap((q + 0.5) / bins);
            c.beginPath();
            var last = -2;
            for (var r = 0; r < paths[q].length; r++) {
              j = paths[q][r];
              if (j !== last + 1) c.moveTo(p.X(e.est[3 * j + a]), p.Y(e.est[3 * j + b]));
              c.lineTo(p.X(e.est[3 * j + 3 + a]), p.Y(e.est[3 * j + 3 + b]));
              last = j;
            }
            c.stroke();
          }
        } else {
          c.strokeStyle = lineColour(ei);
          polyline(c, p, e.est, e.breaks);
        }
      });
      E.forEach(function (e) {  // the diagnosis's jumps: a cross each, numbered
        e.jumps.forEach(function (j, k) {
          var x = p.X(j.pos[a]), y = p.Y(j.pos[b]);
          c.strokeStyle = "#000"; c.lineWidth = 4; cross(c, x, y, 6);
          c.strokeStyle = JUMP_COLOURS[j.kind] || JUMP_COLOURS.unknown; c.lineWidth = 2.2; cross(c, x, y, 6);
          c.fillStyle = "#111"; c.font = "11px system-ui, sans-serif"; c.textAlign = "left"; c.textBaseline = "bottom";
          c.fillText("J" + (k + 1), x + 7, y - 4);
        });
      });
      if (focus) {  // the event gone to from the summary
        var fj = E[focus.est].jumps[focus.jump];
        c.strokeStyle = "#000"; c.lineWidth = 2;
        c.beginPath(); c.arc(p.X(fj.pos[a]), p.Y(fj.pos[b]), 12, 0, 2 * Math.PI); c.stroke();
      }
      marker(c, p, D.refStart, "o", "#2ca02c");
      marker(c, p, D.refEnd, "s", "#d62728");
      E.forEach(function (e) { marker(c, p, e.start, "o", "#2ca02c"); marker(c, p, e.end, "s", "#d62728"); });
    }

    function hover(px, py, p) {
      var a = AX[proj[0]], b = AX[proj[1]], best = 144, hit = null;
      E.forEach(function (e, ei) {
        for (var j = 0; j < e.idx.length; j++) {
          var dx = p.X(e.est[3 * j + a]) - px, dy = p.Y(e.est[3 * j + b]) - py, d2 = dx * dx + dy * dy;
          if (d2 < best) { best = d2; hit = [ei, j]; }
        }
      });
      if (!hit) return null;
      var e = E[hit[0]], j = hit[1], k = e.idx[j], stamp = stampText(e.stamps, j);
      var lines = [e.label, "pose " + k + " of " + e.n + " matched"];
      if (stamp !== null) lines.push("stamp " + stamp + " s");
      if (e.val) lines.push(D.valueLabel + ": " + fmt(e.val[j]));
      return {
        lines: lines, colour: byValue && e.val ? cmap((e.val[j] - vmin) / (vmax - vmin || 1)) : colourOf(hit[0]),
        mark: [p.X(e.est[3 * j + a]), p.Y(e.est[3 * j + b])],
        attrs: { kind: "pose", est: hit[0], index: k, stamp: stamp, value: e.val ? String(e.val[j]) : null }
      };
    }

    var plot = new Plot(P.host, { equal: true, xlabel: D.axisLabels[proj[0]], ylabel: D.axisLabels[proj[1]],
                                  draw: draw, hover: hover });
    plot.home(bounds());
    api.plots.trajectory = plot;
    var focus = null;
    api.showEvent = function (ei, k) {  // centre the trajectory on jump k of estimate ei, zoomed in, ringed
      var j = E[ei].jumps[k], a = AX[proj[0]], b = AX[proj[1]];
      focus = { est: ei, jump: k };
      api.focused = { est: ei, jump: k, index: j.index };
      P.box.scrollIntoView({ block: "center" });
      plot.reset();
      plot.sx *= 4; plot.sy *= 4; plot.cx = j.pos[a]; plot.cy = j.pos[b];
      plot.render();
    };
    api.eventPoint = function (ei, k) {
      var j = E[ei].jumps[k], r = plot.overlay.getBoundingClientRect();
      return { x: r.left + plot.X(j.pos[AX[proj[0]]]), y: r.top + plot.Y(j.pos[AX[proj[1]]]) };
    };
    Array.prototype.forEach.call(document.querySelectorAll("a.event"), function (link) {
      link.addEventListener("click", function (ev) {
        ev.preventDefault();
        api.showEvent(Number(link.dataset.est), Number(link.dataset.jump));
      });
    });
    api.trajectoryPoint = function (ei, j) {
      var e = E[ei], r = plot.overlay.getBoundingClientRect(), a = AX[proj[0]], b = AX[proj[1]];
      return { x: r.left + plot.X(e.est[3 * j + a]), y: r.top + plot.Y(e.est[3 * j + b]), index: e.idx[j],
               shown: e.idx.length };
    };
    return plot;
  }

  function seriesPanel() {
    var S = E.filter(function (e) { return e.series; });
    if (!S.length) return null;
    var modes = D.hasStamps ? ["time", "distance", "index"] : ["distance", "index"];
    var mode = modes[0];
    var labels = { time: "time (s)", distance: "distance travelled (m)", index: "pose index" };
    var P = panel("errors", D.title + " over time, distance or index", true);
    buttons(P.tools, modes, mode, function (n) { mode = n; plot.o.xlabel = labels[n]; plot.home(bounds()); });
    legend(P.box);
    statsKey(P.box, S);

    function xs(s) {
      if (mode === "time") return s.t;
      if (mode === "distance") return s.d;
      return s.at;
    }

    function bounds() {
      var x0 = Infinity, x1 = -Infinity, y0 = 0, y1 = -Infinity;
      E.forEach(function (e) {
        if (!e.series) return;
        var x = xs(e.series), y = e.series.err;
        for (var k = 0; k < y.length; k++) {
          if (x[k] < x0) x0 = x[k]; if (x[k] > x1) x1 = x[k];
          if (y[k] > y1) y1 = y[k]; if (y[k] < y0) y0 = y[k];
        }
      });
      return [x0, x1, y0, y1];
    }

    function draw(c, p) {
      E.forEach(function (e, ei) {
        if (!e.series) return;
        var x = xs(e.series), y = e.series.err, col = colourOf(ei), br = e.series.breaks;
        c.strokeStyle = col; c.fillStyle = col; c.lineWidth = 1; c.lineJoin = "round";
        c.beginPath();
        for (var k = 0; k < y.length; k++) {
          if (k === 0 || br[k]) c.moveTo(p.X(x[k]), p.Y(y[k])); else c.lineTo(p.X(x[k]), p.Y(y[k]));
        }
        c.stroke();
        for (k = 0; k < y.length; k++) {  // a point alone between two gaps: a dot, which no line shows
          if ((k === 0 || br[k]) && (k + 1 === y.length || br[k + 1])) {
            c.beginPath(); c.arc(p.X(x[k]), p.Y(y[k]), 2, 0, 2 * Math.PI); c.fill();
          }
        }
        e.jumps.forEach(function (j, q) {  // the diagnosis's jumps: a vertical line each, numbered
          var jx = mode === "time" ? j.t : mode === "distance" ? j.d : j.index;
          if (jx === null) return;
          var px = Math.round(p.X(jx)) + 0.5;
          c.strokeStyle = JUMP_COLOURS[j.kind] || JUMP_COLOURS.unknown; c.lineWidth = 1.2;
          c.beginPath(); c.moveTo(px, p.m.t); c.lineTo(px, p.m.t + p.ph); c.stroke();
          c.fillStyle = "#111"; c.font = "11px system-ui, sans-serif"; c.textAlign = "left"; c.textBaseline = "top";
          c.fillText("J" + (q + 1), px + 3, p.m.t + 2);
        });
        if (!e.stats) return;
        [["rmse", []], ["median", [6, 4]], ["mean", [2, 3]]].forEach(function (s) {
          var yy = Math.round(p.Y(e.stats[s[0]])) + 0.5;
          c.setLineDash(s[1]); c.strokeStyle = E.length > 1 ? col : "#111"; c.lineWidth = 1.2;
          c.beginPath(); c.moveTo(p.m.l, yy); c.lineTo(p.m.l + p.pw, yy); c.stroke();
          c.setLineDash([]);
        });
      });
    }

    function hover(px, py, p) {
      var best = 144, hit = null;
      E.forEach(function (e, ei) {
        if (!e.series) return;
        var x = xs(e.series), y = e.series.err;
        for (var k = 0; k < y.length; k++) {
          var dx = p.X(x[k]) - px, dy = p.Y(y[k]) - py, d2 = dx * dx + dy * dy;
          if (d2 < best) { best = d2; hit = [ei, k]; }
        }
      });
      if (!hit) return null;
      var s = E[hit[0]].series, k = hit[1], stamp = stampText(s.stamps, k);
      var lines = [E[hit[0]].label, "pose " + s.at[k]];
      if (stamp !== null) lines.push("stamp " + stamp + " s");
      if (mode !== "index") lines.push(labels[mode] + ": " + fmt(xs(s)[k]));
      lines.push(D.title.split(",")[0] + ": " + fmt(s.err[k]));
      return { lines: lines, colour: colourOf(hit[0]), mark: [p.X(xs(s)[k]), p.Y(s.err[k])],
               attrs: { kind: "error", est: hit[0], index: s.at[k], stamp: stamp, value: String(s.err[k]) } };
    }

    var plot = new Plot(P.host, { xlabel: labels[mode], ylabel: "error (" + D.unit + ")", draw: draw, hover: hover });
    plot.home(bounds());
    api.plots.errors = plot;
    api.seriesPoint = function (ei, k) {
      var s = E[ei].series, r = plot.overlay.getBoundingClientRect();
      return { x: r.left + plot.X(xs(s)[k]), y: r.top + plot.Y(s.err[k]), index: s.at[k], shown: s.at.length };
    };
    return plot;
  }

  function drawBox(c, p, b, x, w, col, horizontal, band) {
    // horizontal: x is value axis, band = [y pixel top, height]; else vertical box at data x
    c.strokeStyle = "#222"; c.lineWidth = 1; c.fillStyle = col;
    if (horizontal) {
      var y0 = band[0], h = band[1], ym = y0 + h / 2;
      c.globalAlpha = 0.55; c.fillRect(p.X(b.q1), y0, p.X(b.q3) - p.X(b.q1), h); c.globalAlpha = 1;
      c.strokeRect(p.X(b.q1), y0, p.X(b.q3) - p.X(b.q1), h);
      c.beginPath();
      c.moveTo(p.X(b.lo), ym); c.lineTo(p.X(b.q1), ym); c.moveTo(p.X(b.q3), ym); c.lineTo(p.X(b.hi), ym);
      c.moveTo(p.X(b.lo), y0 + 2); c.lineTo(p.X(b.lo), y0 + h - 2);
      c.moveTo(p.X(b.hi), y0 + 2); c.lineTo(p.X(b.hi), y0 + h - 2);
      c.stroke();
      c.strokeStyle = "#d62728"; c.lineWidth = 2;
      c.beginPath(); c.moveTo(p.X(b.median), y0); c.lineTo(p.X(b.median), y0 + h); c.stroke();
      c.fillStyle = "#222";
      b.fliers.forEach(function (f) { c.beginPath(); c.arc(p.X(f), ym, 1.6, 0, 2 * Math.PI); c.fill(); });
      return;
    }
    var xl = p.X(x - w / 2), xr = p.X(x + w / 2), xm = p.X(x);
    c.globalAlpha = 0.55; c.fillRect(xl, p.Y(b.q3), xr - xl, p.Y(b.q1) - p.Y(b.q3)); c.globalAlpha = 1;
    c.strokeRect(xl, p.Y(b.q3), xr - xl, p.Y(b.q1) - p.Y(b.q3));
    c.beginPath();
    c.moveTo(xm, p.Y(b.q1)); c.lineTo(xm, p.Y(b.lo)); c.moveTo(xm, p.Y(b.q3)); c.lineTo(xm, p.Y(b.hi));
    var cap = (xr - xl) / 4;
    c.moveTo(xm - cap, p.Y(b.lo)); c.lineTo(xm + cap, p.Y(b.lo));
    c.moveTo(xm - cap, p.Y(b.hi)); c.lineTo(xm + cap, p.Y(b.hi));
    c.stroke();
    c.strokeStyle = "#d62728"; c.lineWidth = 2;
    c.beginPath(); c.moveTo(xl, p.Y(b.median)); c.lineTo(xr, p.Y(b.median)); c.stroke();
    c.fillStyle = "#222";
    b.fliers.forEach(function (f) { c.beginPath(); c.arc(xm, p.Y(f), 1.6, 0, 2 * Math.PI); c.fill(); });
  }

  function boxLines(label, b) {
    return [label, "median " + fmt(b.median) + ", mean " + fmt(b.mean),
            "quartiles " + fmt(b.q1) + " .. " + fmt(b.q3), "whiskers " + fmt(b.lo) + " .. " + fmt(b.hi),
            "min " + fmt(b.min) + ", max " + fmt(b.max), "n " + b.n];
  }

  function histogramPanel() {
    var H = D.histogram;
    if (!H) return null;
    var nb = H.boxes.length, band = 16, top = 10 + nb * (band + 4);
    var P = panel("distribution", "Distribution", false);
    legend(P.box);
    var edges = H.edges, several = H.counts.length > 1;
    var ymax = 0;
    H.counts.forEach(function (cs) { cs.forEach(function (v) { if (v > ymax) ymax = v; }); });

    function draw(c, p) {
      H.counts.forEach(function (cs, ei) {
        var col = colourOf(ei);
        if (!several) {
          c.fillStyle = col; c.globalAlpha = 0.7;
          for (var k = 0; k < cs.length; k++) {
            var x0 = p.X(edges[k]), x1 = p.X(edges[k + 1]);
            c.fillRect(x0, p.Y(cs[k]), Math.max(x1 - x0 - 0.5, 0.5), p.Y(0) - p.Y(cs[k]));
          }
          c.globalAlpha = 1;
        } else {
          c.strokeStyle = col; c.lineWidth = 1.5;
          c.beginPath(); c.moveTo(p.X(edges[0]), p.Y(0));
          for (var q = 0; q < cs.length; q++) {
            c.lineTo(p.X(edges[q]), p.Y(cs[q])); c.lineTo(p.X(edges[q + 1]), p.Y(cs[q]));
          }
          c.lineTo(p.X(edges[cs.length]), p.Y(0)); c.stroke();
        }
      });
      if (!several && E[0].stats) {
        [["rmse", []], ["median", [6, 4]], ["mean", [2, 3]]].forEach(function (s) {
          var xx = Math.round(p.X(E[0].stats[s[0]])) + 0.5;
          c.setLineDash(s[1]); c.strokeStyle = "#111"; c.lineWidth = 1.2;
          c.beginPath(); c.moveTo(xx, p.m.t); c.lineTo(xx, p.m.t + p.ph); c.stroke(); c.setLineDash([]);
        });
      }
    }

    function drawTop(c, p) {
      H.boxes.forEach(function (b, ei) {
        if (b) drawBox(c, p, b, 0, 0, colourOf(ei), true, [8 + ei * (band + 4), band]);
      });
    }

    function hover(px, py, p) {
      if (py < p.m.t) {
        var ei = Math.floor((py - 8) / (band + 4));
        var b = H.boxes[ei];
        if (!b || px < p.X(b.min) - 6 || px > p.X(b.max) + 6) return null;
        return { lines: boxLines(E[ei].label, b), attrs: { kind: "box", est: ei } };
      }
      var x = p.invX(px), k = -1;
      for (var q = 0; q < edges.length - 1; q++) if (x >= edges[q] && x <= edges[q + 1]) { k = q; break; }
      if (k < 0) return null;
      var lines = [fmt(edges[k]) + " .. " + fmt(edges[k + 1]) + " " + D.unit];
      H.counts.forEach(function (cs, i) { lines.push((several ? E[i].label + ": " : "") + cs[k] + " values"); });
      return { lines: lines, attrs: { kind: "bin", bin: k } };
    }

    var plot = new Plot(P.host, { xlabel: H.xlabel, ylabel: "count", top: top, draw: draw, drawTop: drawTop,
                                  hover: hover });
    plot.home([edges[0], edges[edges.length - 1], 0, ymax]);
    api.plots.distribution = plot;
    return plot;
  }

  function groupPanel(G, gi) {
    var P = panel("group-" + gi, G.title, false);
    legend(P.box);
    var nE = E.length, w = 0.8 / nE, y0 = Infinity, y1 = -Infinity;
    G.boxes.forEach(function (row) {
      row.forEach(function (b) {
        if (!b) return;
        var lo = Math.min(b.lo, b.fliers.length ? b.fliers[0] : b.lo);
        var hi = Math.max(b.hi, b.fliers.length ? b.fliers[b.fliers.length - 1] : b.hi);
        if (lo < y0) y0 = lo; if (hi > y1) y1 = hi;
      });
    });
    if (!isFinite(y0)) { y0 = 0; y1 = 1; }
    function pos(c, ei) { return c + (ei - (nE - 1) / 2) * w; }
    function draw(c, p) {
      G.boxes.forEach(function (row, ci) {
        row.forEach(function (b, ei) { if (b) drawBox(c, p, b, pos(ci, ei), w * 0.85, colourOf(ei), false); });
      });
    }
    function hover(px, py, p) {
      var x = p.invX(px), ci = Math.round(x);
      if (ci < 0 || ci >= G.boxes.length) return null;
      var ei = Math.round((x - ci) / w + (nE - 1) / 2);
      var b = G.boxes[ci][ei];
      if (!b || Math.abs(x - pos(ci, ei)) > w / 2) return null;
      return { lines: boxLines(E[ei].label + " @ " + G.categories[ci] + " (" + G.xlabel + ")", b),
               attrs: { kind: "box", est: ei, category: G.categories[ci] } };
    }
    var plot = new Plot(P.host, { xlabel: G.xlabel, ylabel: G.ylabel, xticks: G.categories, draw: draw,
                                  hover: hover });
    plot.home([-0.5, G.categories.length - 0.5, y0, y1]);
    api.plots["group-" + gi] = plot;
    return plot;
  }

  function curvePanel(C, ci) {
    var P = panel("curve-" + ci, C.title, false);
    legend(P.box);
    if (C.key) {  // the components drawn (x, y, z ...): their colours and dashes
      var key = el("div", "legend curve-key");
      C.key.forEach(function (k) {
        var item = el("span", "item"), sw = el("span", "swatch");
        sw.style.background = k.colour;
        item.appendChild(sw); item.appendChild(el("span", "name", k.label)); key.appendChild(item);
      });
      P.box.appendChild(key);
    }
    var x0 = Infinity, x1 = -Infinity, y0 = 0, y1 = -Infinity;
    C.series.forEach(function (s) {
      s.x.forEach(function (v) { if (v < x0) x0 = v; if (v > x1) x1 = v; });
      s.y.forEach(function (v) { if (v > y1) y1 = v; if (v < y0) y0 = v; });
    });
    if (!isFinite(x0)) { x0 = 0; x1 = 1; y1 = 1; }
    function draw(c, p) {
      C.series.forEach(function (s) {
        var col = s.colour || lineColour(s.est), br = {};
        (s.breaks || []).forEach(function (k) { br[k] = true; });
        c.strokeStyle = col; c.fillStyle = col; c.lineWidth = C.line ? 1 : 1.5;
        c.setLineDash(s.dash || (C.line && E[s.est].isRef ? [5, 4] : []));
        c.beginPath();
        s.x.forEach(function (v, k) {
          if (k === 0 || br[k]) c.moveTo(p.X(v), p.Y(s.y[k])); else c.lineTo(p.X(v), p.Y(s.y[k]));
        });
        c.stroke();
        c.setLineDash([]);
        if (!C.line) s.x.forEach(function (v, k) { c.beginPath(); c.arc(p.X(v), p.Y(s.y[k]), 3, 0, 2 * Math.PI); c.fill(); });
      });
    }
    function hover(px, py, p) {
      var best = 144, hit = null;
      C.series.forEach(function (s, si) {
        s.x.forEach(function (v, k) {
          var dx = p.X(v) - px, dy = p.Y(s.y[k]) - py, d2 = dx * dx + dy * dy;
          if (d2 < best) { best = d2; hit = [si, k]; }
        });
      });
      if (!hit) return null;
      var s = C.series[hit[0]], k = hit[1];
      return { lines: [E[s.est].label + (s.name ? ": " + s.name : ""), C.xlabel + ": " + fmt(s.x[k]),
                       C.ylabel + ": " + fmt(s.y[k])],
               mark: [p.X(s.x[k]), p.Y(s.y[k])], colour: s.colour || colourOf(s.est),
               attrs: { kind: "curve", est: s.est, name: s.name || null, value: String(s.y[k]) } };
    }
    var plot = new Plot(P.host, { xlabel: C.xlabel, ylabel: C.ylabel, draw: draw, hover: hover });
    plot.home([x0, x1, y0, y1]);
    api.plots["curve-" + ci] = plot;
    return plot;
  }

  // ------------------------------------------------------------------ start

  var all = [];
  function add(p) { if (p) all.push(p); }
  try {
    add(trajectoryPanel());
    add(seriesPanel());
    add(histogramPanel());
    (D.curves || []).forEach(function (c, i) { add(curvePanel(c, i)); });
    (D.groups || []).forEach(function (g, i) { add(groupPanel(g, i)); });
  } catch (e) {
    api.errors.push(String(e && e.stack || e));
    throw e;
  }
  var narrow = Array.prototype.filter.call(panels.children, function (b) { return !/\bwide\b/.test(b.className); });
  if (narrow.length % 2 === 1) {
    var lastBox = narrow[narrow.length - 1];
    lastBox.className += " wide";
    var lp = all.filter(function (p) { return p.host.parentNode === lastBox; })[0];
    if (lp) lp.resize();
  }
  var resizeTimer = null;
  window.addEventListener("resize", function () {
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(function () { all.forEach(function (p) { p.resize(); }); }, 100);
  });
  requestAnimationFrame(function () {
    requestAnimationFrame(function () { api.ready = true; api.readyAt = performance.now(); });
  });
})();
