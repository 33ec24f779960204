"""A 3D view of the cavity's walls that the reader can turn, inside the HTML report.

Self-contained: the boundary (``diagnosis-map.json``: vertices, triangles and
the patch of each) goes into the page as JSON, and a few lines of JavaScript
draw it on a ``<canvas>`` (painter's algorithm: the triangles far from the eye
first), turn it with the mouse (drag) and name the wall under the pointer. No
library, no network. Each wall is coloured by the misfit left with a wall law
there (the lower, the more it explains), as in ``diagnosis-error-map.png``.
"""

from __future__ import annotations

import json
import math

#: The drawing and the interaction (``__DATA__`` and ``__ID__`` are filled in).
_SCRIPT = """
(function () {
  const D = __DATA__, cv = document.getElementById("__ID__"), ctx = cv.getContext("2d");
  const tip = document.getElementById("__ID__-tip");
  const P = D.points.map(p => [p[0], p[1], p.length > 2 ? p[2] : 0]);
  const lo = [0, 1, 2].map(k => Math.min(...P.map(p => p[k])));
  const hi = [0, 1, 2].map(k => Math.max(...P.map(p => p[k])));
  const c = lo.map((v, k) => 0.5 * (v + hi[k]));
  const size = Math.max(...hi.map((v, k) => v - lo[k])) || 1;
  let yaw = D.dim === 3 ? -0.9 : 0, pitch = D.dim === 3 ? -1.1 : 0, drag = null, shown = [];
  let hover = -1;
  function project() {
    const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
    const s = 0.8 * Math.min(cv.width, cv.height) / size;
    return P.map(p => {
      const x = p[0] - c[0], y = p[1] - c[1], z = p[2] - c[2];
      const x1 = cy * x - sy * y, y1 = sy * x + cy * y;
      const y2 = cp * y1 - sp * z, z2 = sp * y1 + cp * z;
      return [cv.width / 2 + s * x1, cv.height / 2 - s * y2, z2];
    });
  }
  function draw() {
    const Q = project();
    ctx.clearRect(0, 0, cv.width, cv.height);
    shown = D.cells.map((cell, i) =>
      [cell, i, cell.reduce((a, v) => a + Q[v][2], 0) / cell.length]);
    shown.sort((a, b) => a[2] - b[2]);
    for (const [cell, i] of shown) {
      const k = D.patch[i];
      ctx.beginPath();
      ctx.moveTo(Q[cell[0]][0], Q[cell[0]][1]);
      for (const v of cell.slice(1)) ctx.lineTo(Q[v][0], Q[v][1]);
      ctx.closePath();
      ctx.fillStyle = k === hover ? "#ff4040" : D.colors[k];
      ctx.strokeStyle = ctx.fillStyle;
      ctx.lineWidth = D.dim === 3 ? 0.6 : 5;
      if (D.dim === 3) ctx.fill();
      ctx.stroke();
    }
    shown.Q = Q;
  }
  function inside(pt, cell, Q) {
    if (cell.length < 3) {
      const a = Q[cell[0]], b = Q[cell[1]], dx = b[0] - a[0], dy = b[1] - a[1];
      const t = Math.max(0, Math.min(1, ((pt[0] - a[0]) * dx + (pt[1] - a[1]) * dy) /
                                        (dx * dx + dy * dy || 1)));
      return Math.hypot(a[0] + t * dx - pt[0], a[1] + t * dy - pt[1]) < 5;
    }
    let sign = 0;
    for (let j = 0; j < cell.length; j++) {
      const a = Q[cell[j]], b = Q[cell[(j + 1) % cell.length]];
      const cr = (b[0] - a[0]) * (pt[1] - a[1]) - (b[1] - a[1]) * (pt[0] - a[0]);
      if (cr !== 0) { if (sign && Math.sign(cr) !== sign) return false; sign = Math.sign(cr); }
    }
    return true;
  }
  cv.addEventListener("mousedown", e => { drag = [e.offsetX, e.offsetY]; });
  window.addEventListener("mouseup", () => { drag = null; });
  cv.addEventListener("mousemove", e => {
    if (drag && D.dim === 3) {
      yaw += 0.01 * (e.offsetX - drag[0]);
      pitch += 0.01 * (e.offsetY - drag[1]);
      drag = [e.offsetX, e.offsetY];
    }
    let found = -1;
    for (let j = shown.length - 1; j >= 0; j--) {
      if (inside([e.offsetX, e.offsetY], shown[j][0], shown.Q)) {
        found = D.patch[shown[j][1]];
        break;
      }
    }
    hover = found;
    tip.textContent = found < 0 ? D.hint : D.labels[found];
    draw();
  });
  tip.textContent = D.hint;
  draw();
})();
"""


def _colour(value: float | None, lo: float, hi: float) -> str:
    """A viridis-like colour for ``value`` on a log scale from ``lo`` (yellow) to ``hi``
    (purple); grey for None."""
    if value is None or not math.isfinite(value):
        return "#cccccc"
    t = (
        0.0
        if hi <= lo
        else (math.log(max(value, lo)) - math.log(lo)) / (math.log(hi) - math.log(lo))
    )
    t = min(max(t, 0.0), 1.0)
    stops = [(253, 231, 37), (94, 201, 98), (33, 145, 140), (59, 82, 139), (68, 1, 84)]
    x = t * (len(stops) - 1)
    i = min(int(x), len(stops) - 2)
    f = x - i
    r, g, b = (round(a + f * (b - a)) for a, b in zip(stops[i], stops[i + 1], strict=True))
    return f"#{r:02x}{g:02x}{b:02x}"


def viewer(map_data: dict, normalized: float | None, element_id: str = "cre-walls") -> str:
    """The HTML of the turnable view of ``diagnosis-map.json``'s walls.

    ``normalized``: the model's misfit (× floor), from which each wall's
    misfit left with a wall law there is ``normalized − explained``.
    """
    left = []
    for p in map_data["patches"]:
        e = p.get("explained")
        left.append(None if e is None or normalized is None else max(normalized - e, 1e-3))
    finite = [v for v in left if v is not None]
    lo, hi = (min(finite), max(finite)) if finite else (1.0, 1.0)
    labels = [
        f"{p['name']}: misfit left with a wall law there {v:.3g} × floor"
        if v is not None
        else f"{p['name']}: not screened (a source)"
        for p, v in zip(map_data["patches"], left, strict=True)
    ]
    data = {
        "dim": map_data["dim"],
        "points": map_data["points"],
        "cells": map_data["cells"],
        "patch": map_data["patch"],
        "colors": [_colour(v, lo, max(hi, lo * 10)) for v in left],
        "labels": labels,
        "hint": "drag to turn; point at a wall to name it (yellow: explains most)",
    }
    script = _SCRIPT.replace("__DATA__", json.dumps(data, separators=(",", ":")))
    script = script.replace("__ID__", element_id)
    return (
        f'<div><canvas id="{element_id}" width="720" height="460" '
        'style="border:1px solid #eee;cursor:grab"></canvas>'
        f'<div id="{element_id}-tip" class="small"></div></div><script>{script}</script>'
    )
