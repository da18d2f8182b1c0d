/* The study page: a scatter of any two KPIs (or parameters), the Pareto front of the
 * study's objectives highlighted, the cases table sortable; a click opens a case.
 * window.cosimView is the page's state, for a user's console and for the tests. */
(function () {
  var D = cosim.data();
  var axes = D.kpis.map(function (k) { return { key: "kpi." + k.name, label: k.name, unit: k.unit, values: k.values }; })
    .concat(D.params.map(function (p) { return { key: "param." + p.name, label: p.name, unit: p.unit, values: p.values }; }));
  var state = { ready: false, x: null, y: null, opened: [] };
  window.cosimView = state;
  var div = document.getElementById("scatter");

  function hover(r) {
    var lines = ["<b>case " + D.cases[r] + "</b>" + (D.pareto[r] ? " (Pareto front)" : "")];
    D.params.forEach(function (p) { lines.push(p.name + " = " + fmt(p.values[r]) + (p.unit ? " " + p.unit : "")); });
    D.kpis.forEach(function (k) { lines.push(k.name + " = " + fmt(k.values[r]) + (k.unit ? " " + k.unit : "")); });
    return lines.join("<br>");
  }
  function fmt(v) {
    if (v === null || v === undefined) return "–";
    return typeof v === "number" ? (+v.toPrecision(6)).toString() : String(v);
  }
  function points(on) {
    var xs = [], ys = [], text = [], ids = [];
    var ax = axes[state.x], ay = axes[state.y];
    D.cases.forEach(function (c, r) {
      if (D.status[r] !== "done" || D.pareto[r] !== on) return;
      if (ax.values[r] === null || ay.values[r] === null) return;
      xs.push(ax.values[r]); ys.push(ay.values[r]); text.push(hover(r)); ids.push(r);
    });
    if (on) {  // the front drawn as a line in x order, where it is one (2 objectives)
      var order = ids.map(function (_, j) { return j; }).sort(function (a, b) { return xs[a] - xs[b]; });
      xs = order.map(function (j) { return xs[j]; }); ys = order.map(function (j) { return ys[j]; });
      text = order.map(function (j) { return text[j]; }); ids = order.map(function (j) { return ids[j]; });
    }
    return { x: xs, y: ys, text: text, customdata: ids };
  }
  function objectivesShown() {
    var keys = D.objectives.map(function (o) { return "kpi." + o.kpi; });
    return D.objectives.length === 2 && keys.indexOf(axes[state.x].key) >= 0 &&
      keys.indexOf(axes[state.y].key) >= 0 && axes[state.x].key !== axes[state.y].key;
  }
  function draw() {
    var rest = points(false), front = points(true);
    var traces = [
      Object.assign({ type: "scatter", mode: "markers", name: "cases", hovertemplate: "%{text}<extra></extra>",
                      marker: { size: 8, color: "#4a78b5", opacity: 0.75 } }, rest),
      Object.assign({ type: "scatter", mode: objectivesShown() ? "lines+markers" : "markers",
                      name: "Pareto front", hovertemplate: "%{text}<extra></extra>",
                      line: { shape: "hv", color: "#e8710a", width: 1.5 },
                      marker: { size: 11, color: "#e8710a", line: { color: "#000", width: 1 } } }, front)
    ];
    var ax = axes[state.x], ay = axes[state.y];
    return Plotly.react(div, traces, {
      height: 460, margin: { l: 70, r: 10, t: 10, b: 50 }, font: cosim.font, hovermode: "closest",
      xaxis: { title: { text: ax.label + (ax.unit ? ", " + ax.unit : "") } },
      yaxis: { title: { text: ay.label + (ay.unit ? ", " + ay.unit : "") } },
      legend: { x: 1, xanchor: "right", y: 1 }
    }, cosim.config);
  }
  function open(r) {
    var href = D.href[r], msg = document.getElementById("clicked");
    if (!href) { msg.textContent = "case " + D.cases[r] + ": its traces were not kept"; return; }
    msg.textContent = "case " + D.cases[r] + ": opened " + href;
    state.opened.push(href);
    window.open(href, "_blank");
  }

  ["xsel", "ysel"].forEach(function (id, n) {
    var sel = document.getElementById(id);
    axes.forEach(function (a, j) {
      var o = document.createElement("option");
      o.value = j; o.textContent = (a.key.indexOf("kpi.") === 0 ? "" : "parameter ") + a.label;
      sel.appendChild(o);
    });
    sel.addEventListener("change", function () { state[n ? "y" : "x"] = +sel.value; draw(); });
  });
  // Default axes: the first two objectives, else the first two KPIs.
  var first = D.objectives.map(function (o) { return axes.map(function (a) { return a.key; }).indexOf("kpi." + o.kpi); })
    .filter(function (j) { return j >= 0; });
  state.x = first.length > 0 ? first[0] : 0;
  state.y = first.length > 1 ? first[1] : Math.min(1, axes.length - 1);
  document.getElementById("xsel").value = state.x;
  document.getElementById("ysel").value = state.y;

  // The table: a click on a header sorts by it (numbers as numbers), again reverses.
  var table = document.getElementById("cases");
  table.querySelectorAll("th").forEach(function (th, col) {
    th.addEventListener("click", function () {
      var asc = !th.classList.contains("sorted-asc");
      table.querySelectorAll("th").forEach(function (h) { h.classList.remove("sorted-asc", "sorted-desc"); });
      th.classList.add(asc ? "sorted-asc" : "sorted-desc");
      var body = table.tBodies[0], rows = Array.prototype.slice.call(body.rows);
      rows.sort(function (a, b) {
        var ca = a.cells[col], cb = b.cells[col];
        var va = ca.dataset.v, vb = cb.dataset.v, d;
        if (va !== undefined && vb !== undefined) d = +va - +vb;
        else if (va !== undefined || vb !== undefined) d = va === undefined ? 1 : -1;  // blanks last
        else d = ca.textContent.localeCompare(cb.textContent);
        return asc ? d : -d;
      });
      rows.forEach(function (r) { body.appendChild(r); });
    });
  });

  state.axes = axes.map(function (a) { return a.key; });
  state.open = open;
  draw().then(function () {
    div.on("plotly_click", function (e) { if (e.points.length) open(e.points[0].customdata); });
    state.ready = true;
  });
})();
