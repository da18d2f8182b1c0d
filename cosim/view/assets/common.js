/* Shared by every cosim page: the embedded data, base64 arrays, Plotly defaults. */
"use strict";
var cosim = (function () {
  function bytes(b64) {
    var s = atob(b64), out = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
    return out.buffer;
  }
  function data() {
    return JSON.parse(document.getElementById("cosim-data").textContent);
  }
  // The index of the first element of sorted `a` that is >= x.
  function lowerBound(a, x) {
    var lo = 0, hi = a.length;
    while (lo < hi) { var mid = (lo + hi) >> 1; if (a[mid] < x) lo = mid + 1; else hi = mid; }
    return lo;
  }
  var config = {
    responsive: true, displaylogo: false, scrollZoom: false, showTips: false,
    modeBarButtonsToRemove: ["select2d", "lasso2d", "toImage"]
  };
  var font = { family: "system-ui, sans-serif", size: 11 };
  return {
    f64: function (b64) { return new Float64Array(bytes(b64)); },
    f32: function (b64) { return new Float32Array(bytes(b64)); },
    data: data, lowerBound: lowerBound, config: config, font: font
  };
})();
