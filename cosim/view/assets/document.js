/* A document's figures: each manifest figure as one Plotly plot, a row per panel.
 * Panels that share their x label and scale share the x axis (zoom one, all follow);
 * a figure with a zoom window opens on it (double-click shows the whole run).
 * window.cosimView is the page's state, for a user's console and for the tests. */
(function () {
  var D = cosim.data();
  var state = { ready: false, figures: [] };
  window.cosimView = state;
  var GAP = 0.08;

  function range(lim, scale) {
    if (!lim) return undefined;
    return scale === "log" ? [Math.log10(lim[0]), Math.log10(lim[1])] : lim.slice();
  }

  function plot(fig, div) {
    var n = fig.panels.length, traces = [];
    var shared = n > 1 && fig.panels.every(function (p) {
      return p.xlabel === fig.panels[0].xlabel && p.xscale === fig.panels[0].xscale;
    });
    var h = (1 - GAP * (n - 1)) / n;
    var layout = { height: 60 + 250 * n, margin: { l: 70, r: 10, t: 30, b: 45 }, font: cosim.font,
                   hovermode: "x", showlegend: true, annotations: [] };
    fig.panels.forEach(function (p, i) {
      var sx = i ? String(i + 1) : "", top = 1 - i * (h + GAP), bottom = top - h;
      var xa = { type: p.xscale === "log" ? "log" : "linear", anchor: "y" + sx,
                 title: { text: (!shared || i === n - 1) ? p.xlabel || "" : "" },
                 showspikes: true, spikemode: "across", spikethickness: 1 };
      var xr = fig.zoom && p.xscale !== "log" ? fig.zoom.slice() : range(p.xlim, p.xscale);
      if (xr) xa.range = xr;
      if (shared && i) xa.matches = "x";
      var ya = { type: p.yscale === "log" ? "log" : "linear", anchor: "x" + sx,
                 domain: [bottom, top], title: { text: p.ylabel || "" }, exponentformat: "power" };
      var yr = range(p.ylim, p.yscale);
      if (yr) ya.range = yr;
      layout["xaxis" + sx] = xa;
      layout["yaxis" + sx] = ya;
      var leg = "legend" + sx;
      layout[leg] = { x: 1, xanchor: "right", y: top, yanchor: "top", bgcolor: "rgba(255,255,255,0.7)",
                      font: { size: 10 } };
      if (p.title) layout.annotations.push({ text: "<b>" + p.title + "</b>", showarrow: false,
        xref: "paper", yref: "paper", x: 0, xanchor: "left", y: top + 0.01, yanchor: "bottom" });
      p.series.forEach(function (s) {
        traces.push({ type: "scatter", mode: s.mode, name: s.label, legend: leg,
                      x: cosim.f64(s.x), y: cosim.f64(s.y), xaxis: "x" + sx, yaxis: "y" + sx,
                      line: { color: s.color || undefined, dash: s.dash, width: 1.4 },
                      marker: { color: s.color || undefined, size: 6, symbol: "circle-open" },
                      hovertemplate: "%{y:.5g}<extra>" + s.label + "</extra>" });
      });
    });
    return Plotly.newPlot(div, traces, layout, cosim.config);
  }

  var jobs = [];
  document.querySelectorAll(".figure[data-fig]").forEach(function (el) {
    var fig = D.figures[+el.dataset.fig], div = el.querySelector(".plot");
    state.figures.push({ id: fig.id, div: div, zoom: fig.zoom });
    jobs.push(plot(fig, div));
  });
  Promise.all(jobs).then(function () { state.ready = true; });
})();
