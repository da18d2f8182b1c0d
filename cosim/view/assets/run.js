/* The run page: linked panels over one time axis, decimated by zoom level.
 *
 * Every panel's x range follows the last zoom anywhere (a panel, the overview's range
 * slider). At each zoom the page draws, per signal, the finest embedded level
 * (decimate.py) whose points in the visible range stay under MAX_POINTS.
 * window.cosimView is the page's state, for a user's console and for the tests.
 */
(function () {
  var D = cosim.data();
  var MAX_POINTS = 4000;   // per trace, in the visible range
  var EAGER = 40;          // panels drawn at load; more: drawn when scrolled near
  var full = D.range.slice();
  var T = [], V = D.signals.map(function () { return []; });
  var state = {
    range: full.slice(), level: 0, panels: [], hidden: {}, ready: false,
    note: D.note, levels: D.levels.map(function (l) { return l.pairs; })
  };
  window.cosimView = state;

  function times(k) { return T[k] || (T[k] = cosim.f64(D.levels[k].t)); }
  function values(i, k) { return V[i][k] || (V[i][k] = cosim.f32(D.signals[i].levels[k])); }

  function levelFor(r) {
    var frac = (r[1] - r[0]) / ((full[1] - full[0]) || 1), best = 0;
    for (var k = 0; k < D.levels.length; k++) if (D.levels[k].n * frac <= MAX_POINTS) best = k;
    return best;
  }

  function slice(i, k, r) {
    var t = times(k);
    var lo = Math.max(0, cosim.lowerBound(t, r[0]) - 1);
    var hi = Math.min(t.length, cosim.lowerBound(t, r[1]) + 2);
    return { x: t.subarray(lo, hi), y: values(i, k).subarray(lo, hi) };
  }

  function trace(i, k, r) {
    var s = D.signals[i], xy = slice(i, k, r);
    return {
      type: "scatter", mode: "lines", name: s.var, x: xy.x, y: xy.y,
      line: { width: 1.2 }, visible: state.hidden[i] ? "legendonly" : true,
      hovertemplate: "%{y:.6g} " + s.unit + "<extra></extra>", meta: { signal: i }
    };
  }

  function layout(p, height) {
    return {
      height: height, margin: { l: 64, r: 8, t: 6, b: 22 }, font: cosim.font,
      xaxis: { range: state.range.slice(), hoverformat: ".4f", showspikes: true,
               spikemode: "across", spikethickness: 1, spikecolor: "#888" },
      yaxis: { title: { text: p.unit, standoff: 4 }, fixedrange: true, autorange: true,
               exponentformat: "SI" },
      hovermode: "x unified", dragmode: "zoom", showlegend: true,
      legend: { x: 0.01, xanchor: "left", y: 1, bgcolor: "rgba(255,255,255,0.7)" }
    };
  }

  function rangeOf(e) {
    if (e["xaxis.autorange"]) return full.slice();
    if (e["xaxis.range[0]"] !== undefined) return [+e["xaxis.range[0]"], +e["xaxis.range[1]"]];
    if (e["xaxis.range"]) return [+e["xaxis.range"][0], +e["xaxis.range"][1]];
    return null;
  }

  function same(a, b) {
    var tol = 1e-9 * ((full[1] - full[0]) || 1);
    return Math.abs(a[0] - b[0]) <= tol && Math.abs(a[1] - b[1]) <= tol;
  }

  function redraw(p) {
    var k = state.level, r = state.range, xs = [], ys = [];
    p.signals.forEach(function (i) { var xy = slice(i, k, r); xs.push(xy.x); ys.push(xy.y); });
    return Plotly.update(p.div, { x: xs, y: ys },
                         { "xaxis.range": r.slice(), "yaxis.autorange": true });
  }

  // A zoom anywhere: every drawn panel and the overview follow.
  function setRange(r) {
    if (!(r[1] > r[0]) || same(r, state.range)) return Promise.resolve();
    state.range = [Math.max(full[0], r[0]), Math.min(full[1], r[1])];
    if (!(state.range[1] > state.range[0])) state.range = r.slice();
    state.level = levelFor(state.range);
    var jobs = state.panels.filter(function (p) { return p.drawn; }).map(redraw);
    jobs.push(Plotly.relayout(overview, { "xaxis.range": state.range.slice() }));
    return Promise.all(jobs);
  }

  function listen(div) {
    div.on("plotly_relayout", function (e) { var r = rangeOf(e); if (r) setRange(r); });
  }

  function draw(p) {
    if (p.drawn) return Promise.resolve();
    p.drawn = true;
    var traces = p.signals.map(function (i) { return trace(i, state.level, state.range); });
    return Plotly.newPlot(p.div, traces, layout(p, 150 + 14 * Math.max(0, p.signals.length - 5)),
                          cosim.config).then(function () {
      listen(p.div);
      p.div.on("plotly_restyle", function () {  // a legend click: the side panel follows
        p.div.data.forEach(function (t) {
          var i = t.meta.signal;
          state.hidden[i] = t.visible !== true;
          var box = document.querySelector('input[data-signal="' + i + '"]');
          if (box) box.checked = !state.hidden[i];
        });
      });
    });
  }

  function toggle(i, on) {
    state.hidden[i] = !on;
    var p = state.panels.filter(function (q) { return q.signals.indexOf(i) >= 0; })[0];
    if (!p || !p.drawn) return Promise.resolve();
    return Plotly.restyle(p.div, { visible: on ? true : "legendonly" }, [p.signals.indexOf(i)]);
  }

  // The overview: the first signal over the whole run, with the range slider.
  var overview = document.getElementById("overview");
  function drawOverview() {
    var i = D.panels.length ? D.panels[0].signals[0] : null;
    var traces = i === null ? [] : [{
      type: "scatter", mode: "lines", x: times(0), y: values(i, 0), name: D.signals[i].name,
      line: { width: 1, color: "#555" }, hoverinfo: "skip"
    }];
    return Plotly.newPlot(overview, traces, {
      height: 130, margin: { l: 64, r: 8, t: 4, b: 4 }, font: cosim.font, showlegend: false,
      xaxis: { range: full.slice(), rangeslider: { visible: true, range: full.slice(),
               thickness: 0.5, bgcolor: "#eef" }, title: { text: "time, s", standoff: 2 } },
      yaxis: { fixedrange: true, visible: false }, dragmode: "zoom"
    }, { displayModeBar: false, responsive: true }).then(function () { listen(overview); });
  }

  D.panels.forEach(function (p) {
    state.panels.push({ id: p.id, comp: p.comp, unit: p.unit, signals: p.signals,
                        div: document.getElementById(p.id), drawn: false });
  });

  document.querySelectorAll("input[data-signal]").forEach(function (box) {
    box.addEventListener("change", function () { toggle(+box.dataset.signal, box.checked); });
  });
  document.querySelectorAll("input[data-comp]").forEach(function (box) {
    box.addEventListener("change", function () {
      var sec = document.querySelector('section.unit[data-comp="' + box.dataset.comp + '"]');
      if (sec) sec.style.display = box.checked ? "" : "none";
    });
  });
  document.getElementById("filter").addEventListener("input", function (e) {
    var q = e.target.value.toLowerCase();
    document.querySelectorAll("#signals label.sig").forEach(function (l) {
      l.style.display = l.textContent.toLowerCase().indexOf(q) >= 0 ? "" : "none";
    });
  });

  var jobs = [drawOverview()];
  if (state.panels.length <= EAGER) {
    state.panels.forEach(function (p) { jobs.push(draw(p)); });
  } else {
    var seen = new IntersectionObserver(function (entries) {
      entries.forEach(function (en) {
        if (!en.isIntersecting) return;
        var p = state.panels.filter(function (q) { return q.div === en.target; })[0];
        seen.unobserve(en.target);
        if (p) draw(p);
      });
    }, { rootMargin: "600px 0px" });
    state.panels.forEach(function (p) {
      p.div.style.minHeight = "150px";
      seen.observe(p.div);
    });
  }
  state.draw = draw;
  state.setRange = setRange;
  state.toggle = toggle;
  Promise.all(jobs).then(function () { state.ready = true; });
})();
