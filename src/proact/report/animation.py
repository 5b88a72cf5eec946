"""The episode in the browser: frames as JSON and a self-contained 3-D and 2-D player.

`animation_frames(log, fps)` samples the log every 1/fps seconds of simulated time and returns
plain lists: per frame the robot's capsule axes, the worker's capsule axes, the container's
pose (from forward kinematics of the logged joint positions), the blocks still on the table and
a status line; once for the episode the capsule radii, the safety specification (avoided parts
and their d_min), the container's size, holes and surface colours, and the table.

`animation_html(frames)` is an HTML fragment (two canvases, controls and an inline script; no
external JavaScript, no WebGL) that draws

- a 3-D view (perspective; drag to orbit, wheel to zoom, double-click to reset): the arm's
  capsules, the container as a box whose four side surfaces carry their colour, number and
  three holes, the worker's capsules red (avoided) or green (contact allowed) as the safety
  specification says, and the d_min shell (a translucent capsule of radius r + d_min) around
  every avoided part: the robot's surface must stay outside it;
- a top view and a side view (orthographic, axes in metres, surfaces and holes labelled);

with a time slider, play/pause and a speed choice. The projection is a small painter's
algorithm on the 2-D canvas (capsules as round-capped strokes whose width is the projected
diameter, sorted far to near), so the page renders in any browser, headless ones included.
All coordinates are in the world frame (robot base, z up, table top z = 0) in metres.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from proact.container import ContainerModel, robot_with_container
from proact.human.body import BodyModel
from proact.report.style import (
    ALLOWED_COLOR,
    AVOIDED_COLOR,
    SURFACE_COLORS,
)
from proact.sim import metrics
from proact.sim.episode import EpisodeLog

__all__ = ["animation_frames", "animation_html", "container_poses"]


def _r(x: np.ndarray) -> Any:
    """Round to mm and turn NaN into None (JSON null)."""
    arr = np.round(np.asarray(x, dtype=np.float64), 3)
    return [None if not np.isfinite(v) else float(v) for v in arr.ravel()]


def container_poses(log: EpisodeLog, idx: np.ndarray) -> np.ndarray:
    """(len(idx), 4, 4) poses T_world_container at the log ticks `idx`, by forward kinematics
    of the logged joint positions `q` on the container-carrying Gen3 (`robot_with_container`)."""
    robot = robot_with_container()
    T_ee_c = ContainerModel().T_ee_container
    q = log["q"]
    return np.stack([robot.fk(q[k])["end_effector_link"] @ T_ee_c for k in idx.tolist()])


def animation_frames(log: EpisodeLog, fps: float = 12.0) -> dict[str, Any]:
    """Frames (every 1/fps seconds of simulated time) and the static scene, as plain data.

    Per frame: `t` [s]; `robot` (n_caps * 6,) capsule axis ends a, b [m]; `human_a`, `human_b`
    (n_parts * 3,) [m] (None where a part is absent); `container` (12,) origin then the row-major
    rotation of T_world_container; `blocks` (n_blocks,) home position [m] or None once grasped;
    and the status fields. Static: radii [m], `human_d_min` [m] per part, `container_width` /
    `container_length` [m], `holes` (12 * 3,) in the container frame [m], colours, `table`.
    """
    if fps <= 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    t = log["t"]
    dt = float(log.meta["control_dt"])
    step = max(1, round(1.0 / (fps * dt)))
    idx = np.arange(0, len(t), step)
    body = BodyModel()
    ins = metrics.insert_times(log)
    grasps: dict[int, float] = {}
    for e in log.events:
        if e["kind"] == "grasp" and e.get("accepted", True):
            grasps.setdefault(int(e["block"]), float(e["t"]))
    home = np.asarray(log.meta["blocks_home"])
    task = set(int(b) for b in log.meta["task_blocks"])
    phases = log.meta["phases"]
    prof = metrics.distance_profile(log)
    poses = container_poses(log, idx)
    frames = []
    for n, k in enumerate(idx.tolist()):
        tk = float(t[k])
        a, b, _ = body.segments(log["keypoints"][k])
        blocks = []
        for i in range(1, home.shape[0] + 1):
            on_table = i in task and grasps.get(i, np.inf) > tk and ins.get(i, np.inf) > tk
            blocks.append(_r(home[i - 1]) if on_table else None)
        T = poses[n]
        frames.append(
            {
                "t": round(tk, 3),
                "robot": _r(log["robot_capsules"][k]),
                "human_a": _r(a),
                "human_b": _r(b),
                "container": _r(np.concatenate([T[:3, 3], T[:3, :3].ravel()])),
                "blocks": blocks,
                "phase": phases[int(log["phase"][k])],
                "goal": int(log["goal_surface"][k]),
                "facing": int(log["facing_surface"][k]),
                "inserted": int(log["n_inserted"][k]),
                "dist": None if not np.isfinite(prof[k]) else round(float(prof[k]), 3),
                "filter": log.meta["filter_statuses"][int(log["filter_status"][k])],
            }
        )
    avoided = set(log.meta["avoided_parts"])
    parts = list(log.meta["parts"])
    c = ContainerModel()
    env = log.meta["scenario"].get("safety", {}).get("ssa", {}).get("environment", {})
    table_x = env.get("table_x", [-0.4, 1.34])
    table_y = env.get("table_y", [-0.8, 0.8])
    return {
        "dt": step * dt,
        "robot_radii": [round(float(r), 3) for r in log.meta["robot_capsule_radii"]],
        "robot_names": list(log.meta["robot_capsule_names"]),
        "human_parts": parts,
        "human_radii": [round(float(r), 3) for r in log.meta["body_radii"]],
        "human_avoided": [p in avoided for p in parts],
        "human_d_min": [round(float(log.meta["d_min"][p]), 3) for p in parts],
        "container_width": c.width,
        "container_length": c.length,
        "holes": _r(c.hole_positions()),
        "surface_colors": list(SURFACE_COLORS),
        "avoided_color": AVOIDED_COLOR,
        "allowed_color": ALLOWED_COLOR,
        "table": [float(table_x[0]), float(table_x[1]), float(table_y[0]), float(table_y[1])],
        "n_task_blocks": len(task),
        "frames": frames,
    }


_PLAYER = r"""
<div id="anim">
  <canvas id="anim-3d" width="960" height="540"
          style="border:1px solid #ccc;max-width:100%;cursor:grab"></canvas>
  <div class="controls">
    <button id="anim-play" type="button">Pause</button>
    <input id="anim-slider" type="range" min="0" value="0" style="width:55%"
           aria-label="time">
    <label>speed <select id="anim-speed">
      <option value="0.5">0.5x</option><option value="1" selected>1x</option>
      <option value="2">2x</option><option value="4">4x</option></select></label>
    <label><input id="anim-shell" type="checkbox" checked> d_min shell</label>
    <button id="anim-reset" type="button">Reset view</button>
  </div>
  <div id="anim-text" class="mono"></div>
  <canvas id="anim-2d" width="960" height="430"
          style="border:1px solid #ccc;max-width:100%;margin-top:6px"></canvas>
</div>
<script type="application/json" id="anim-data">__DATA__</script>
<script>
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("anim-data").textContent);
  var frames = data.frames;
  var c3 = document.getElementById("anim-3d"), g3 = c3.getContext("2d");
  var c2 = document.getElementById("anim-2d"), g2 = c2.getContext("2d");
  var shellCanvas = document.createElement("canvas");
  var slider = document.getElementById("anim-slider");
  var text = document.getElementById("anim-text");
  var playBtn = document.getElementById("anim-play");
  var speedSel = document.getElementById("anim-speed");
  var shellBox = document.getElementById("anim-shell");
  var BG = "#fbfbfd";
  slider.max = String(Math.max(frames.length - 1, 0));

  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function add(a, b) { return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]; }
  function mul(a, s) { return [a[0] * s, a[1] * s, a[2] * s]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function cross(a, b) {
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  }
  function unit(a) { var n = Math.sqrt(dot(a, a)) || 1; return mul(a, 1 / n); }
  function vec(arr, i) { return [arr[3 * i], arr[3 * i + 1], arr[3 * i + 2]]; }
  function valid(p) { return p[0] !== null && p[1] !== null && p[2] !== null; }

  // A camera maps a world point [m] to [screen x, screen y, depth, pixels per metre].
  var orbit = {az: -1.15, el: 0.38, dist: 2.3, target: [0.75, 0.0, 0.4]};
  function perspective(o, w, h) {
    var eye = add(o.target, mul([Math.cos(o.el) * Math.cos(o.az),
      Math.cos(o.el) * Math.sin(o.az), Math.sin(o.el)], o.dist));
    var f = unit(sub(o.target, eye)), r = unit(cross(f, [0, 0, 1])), u = cross(r, f);
    var focal = 0.95 * h;
    return {
      eye: eye, f: f, ortho: false,
      p: function (p) {
        var d = sub(p, eye), z = Math.max(dot(d, f), 0.05);
        return [w / 2 + focal * dot(d, r) / z, h / 2 - focal * dot(d, u) / z, z, focal / z];
      },
      towards: function (p) { return unit(sub(eye, p)); }
    };
  }
  function orthographic(r, u, f, centre, s, vx, vy) {
    return {
      f: f, ortho: true, r: r, u: u, centre: centre, s: s, vx: vx, vy: vy,
      p: function (p) {
        var d = sub(p, centre);
        return [vx + s * dot(d, r), vy - s * dot(d, u), dot(d, f), s];
      },
      towards: function () { return mul(f, -1); }
    };
  }

  function stroke(g, pa, pb, width, color) {
    g.strokeStyle = color; g.lineCap = "round"; g.lineWidth = Math.max(width, 1);
    g.beginPath(); g.moveTo(pa[0], pa[1]); g.lineTo(pb[0], pb[1]); g.stroke();
  }
  function capsuleItem(cam, a, b, r, color, shine) {
    var pa = cam.p(a), pb = cam.p(b);
    return {depth: 0.5 * (pa[2] + pb[2]), draw: function (g) {
      var w = r * (pa[3] + pb[3]);
      stroke(g, pa, pb, w, color);
      if (shine) { stroke(g, pa, pb, 0.35 * w, "rgba(255,255,255,0.28)"); }
    }};
  }
  function boxItems(cam, T) {
    var o = [T[0], T[1], T[2]];
    var R = function (v) {
      return [T[3] * v[0] + T[4] * v[1] + T[5] * v[2], T[6] * v[0] + T[7] * v[1] + T[8] * v[2],
              T[9] * v[0] + T[10] * v[1] + T[11] * v[2]];
    };
    var world = function (v) { return add(o, R(v)); };
    var hw = 0.5 * data.container_width, hl = 0.5 * data.container_length, items = [];
    var faces = [];
    for (var j = 0; j < 4; j++) {
      var ang = j * Math.PI / 2, n = [Math.cos(ang), Math.sin(ang), 0];
      var t = [-Math.sin(ang), Math.cos(ang), 0];
      faces.push({n: n, t: t, b: [0, 0, 1], c: mul(n, hw), hb: hl, surface: j + 1});
    }
    faces.push({n: [0, 0, 1], t: [1, 0, 0], b: [0, 1, 0], c: [0, 0, hl], hb: hw, surface: 0});
    faces.push({n: [0, 0, -1], t: [1, 0, 0], b: [0, 1, 0], c: [0, 0, -hl], hb: hw, surface: 0});
    faces.forEach(function (fc) {
      var cw = world(fc.c), nw = R(fc.n);
      var toward = cam.ortho ? cam.towards() : cam.towards(cw);
      if (dot(nw, toward) <= 1e-6) { return; }
      var corners = [[1, 1], [-1, 1], [-1, -1], [1, -1]].map(function (s) {
        return cam.p(world(add(fc.c, add(mul(fc.t, s[0] * hw), mul(fc.b, s[1] * fc.hb)))));
      });
      var pc = cam.p(cw);
      items.push({depth: pc[2] + 1e-3, draw: function (g) {
        g.fillStyle = fc.surface ? data.surface_colors[fc.surface - 1] : "#a08060";
        g.strokeStyle = "#333"; g.lineWidth = 1;
        g.beginPath(); g.moveTo(corners[0][0], corners[0][1]);
        for (var i = 1; i < 4; i++) { g.lineTo(corners[i][0], corners[i][1]); }
        g.closePath(); g.fill(); g.stroke();
        if (!fc.surface) { return; }
        for (var h = 0; h < 3; h++) {
          var hole = cam.p(world(vec(data.holes, 3 * (fc.surface - 1) + h)));
          g.fillStyle = "#1a1a1a"; g.beginPath();
          g.arc(hole[0], hole[1], Math.max(0.016 * hole[3], 1.5), 0, 2 * Math.PI); g.fill();
        }
        var lab = cam.p(world(add(fc.c, mul(fc.n, 0.06))));
        g.fillStyle = "#000"; g.font = "bold 13px sans-serif"; g.textAlign = "center";
        g.fillText("S" + fc.surface, lab[0], lab[1] + 4); g.textAlign = "left";
      }});
    });
    return items;
  }
  function sceneItems(cam, f) {
    var items = [], i;
    for (i = 0; i < data.robot_radii.length; i++) {
      if (data.robot_names[i] === "container") { continue; }  // drawn as the box
      items.push(capsuleItem(cam, vec(f.robot, 2 * i), vec(f.robot, 2 * i + 1),
        data.robot_radii[i], "rgb(105,108,125)", true));
    }
    items = items.concat(boxItems(cam, f.container));
    for (i = 0; i < data.human_radii.length; i++) {
      var a = vec(f.human_a, i), b = vec(f.human_b, i);
      if (!valid(a) || !valid(b)) { continue; }
      items.push(capsuleItem(cam, a, b, data.human_radii[i],
        data.human_avoided[i] ? data.avoided_color : data.allowed_color, true));
    }
    f.blocks.forEach(function (bl, k) {
      if (bl === null) { return; }
      var p = cam.p(bl);
      items.push({depth: p[2], draw: function (g) {
        var s = Math.max(0.05 * p[3], 3);
        g.fillStyle = data.surface_colors[Math.floor(k / 3)];
        g.strokeStyle = "#222"; g.lineWidth = 1;
        g.fillRect(p[0] - s / 2, p[1] - s / 2, s, s);
        g.strokeRect(p[0] - s / 2, p[1] - s / 2, s, s);
      }});
    });
    return items;
  }
  function drawShells(g, cam, f, w, h) {
    if (!shellBox.checked) { return; }
    shellCanvas.width = w; shellCanvas.height = h;
    var s = shellCanvas.getContext("2d");
    for (var i = 0; i < data.human_radii.length; i++) {
      var a = vec(f.human_a, i), b = vec(f.human_b, i);
      if (!data.human_avoided[i] || !valid(a) || !valid(b)) { continue; }
      var pa = cam.p(a), pb = cam.p(b);
      stroke(s, pa, pb, (data.human_radii[i] + data.human_d_min[i]) * (pa[3] + pb[3]),
        data.avoided_color);
    }
    g.save(); g.globalAlpha = 0.16; g.drawImage(shellCanvas, 0, 0); g.restore();
  }
  function drawTable(g, cam, labels) {
    var tb = data.table, x, y;
    var q = [[tb[0], tb[2], 0], [tb[1], tb[2], 0], [tb[1], tb[3], 0], [tb[0], tb[3], 0]]
      .map(cam.p);
    g.fillStyle = "#efe8da"; g.beginPath(); g.moveTo(q[0][0], q[0][1]);
    for (var i = 1; i < 4; i++) { g.lineTo(q[i][0], q[i][1]); }
    g.closePath(); g.fill();
    g.strokeStyle = "rgba(0,0,0,0.12)"; g.lineWidth = 1;
    for (x = Math.ceil(tb[0] / 0.2) * 0.2; x <= tb[1] + 1e-9; x += 0.2) {
      var p0 = cam.p([x, tb[2], 0]), p1 = cam.p([x, tb[3], 0]);
      stroke(g, p0, p1, 1, "rgba(0,0,0,0.12)");
      if (labels && Math.abs(x * 5 - Math.round(x * 5)) < 1e-6) {
        g.fillStyle = "#555"; g.font = "11px sans-serif";
        g.fillText("x " + x.toFixed(1), p0[0] - 10, p0[1] + 14);
      }
    }
    for (y = Math.ceil(tb[2] / 0.2) * 0.2; y <= tb[3] + 1e-9; y += 0.2) {
      stroke(g, cam.p([tb[0], y, 0]), cam.p([tb[1], y, 0]), 1, "rgba(0,0,0,0.12)");
      if (labels) {
        var py = cam.p([tb[1], y, 0]);
        g.fillStyle = "#555"; g.font = "11px sans-serif";
        g.fillText("y " + y.toFixed(1), py[0] + 4, py[1] + 4);
      }
    }
  }
  function drawTriad(g, cam) {
    var o = cam.p([0, 0, 0]);
    [[[0.3, 0, 0], "#c00", "x"], [[0, 0.3, 0], "#080", "y"], [[0, 0, 0.3], "#00c", "z"]]
      .forEach(function (a) {
        var p = cam.p(a[0]);
        stroke(g, o, p, 2, a[1]);
        g.fillStyle = a[1]; g.font = "bold 12px sans-serif"; g.fillText(a[2], p[0] + 3, p[1]);
      });
  }
  function paint(g, items) {
    items.sort(function (p, q) { return q.depth - p.depth; });
    items.forEach(function (it) { it.draw(g); });
  }

  function draw3d(f) {
    var w = c3.width, h = c3.height, cam = perspective(orbit, w, h);
    g3.fillStyle = BG; g3.fillRect(0, 0, w, h);
    drawTable(g3, cam, true);
    drawTriad(g3, cam);
    paint(g3, sceneItems(cam, f));
    drawShells(g3, cam, f, w, h);
    g3.fillStyle = "#000"; g3.font = "13px sans-serif";
    g3.fillText("3-D view (drag: orbit, wheel: zoom, double-click: reset); metres", 10, 18);
  }

  // 2-D views: [title, right, up, forward, centre, horizontal axis, vertical axis]
  var views2d = [
    ["top view (robot at the top, worker below)", [0, 1, 0], [-1, 0, 0], [0, 0, -1],
     [0.72, 0, 0], 1, 0],
    ["side view (from -y)", [1, 0, 0], [0, 0, 1], [0, 1, 0], [0.72, 0, 0.45], 0, 2]
  ];
  var AX = ["x", "y", "z"];
  function draw2d(f) {
    var W = c2.width, H = c2.height, pw = W / 2, S = 172, m = 56;
    g2.fillStyle = "#fff"; g2.fillRect(0, 0, W, H);
    views2d.forEach(function (v, n) {
      var x0 = n * pw + m, y0 = 24, vw = pw - m - 10, vh = H - y0 - 36;
      var cam = orthographic(v[1], v[2], v[3], v[4], S, x0 + vw / 2, y0 + vh / 2);
      g2.save(); g2.beginPath(); g2.rect(x0, y0, vw, vh); g2.clip();
      g2.fillStyle = BG; g2.fillRect(x0, y0, vw, vh);
      if (n === 0) { drawTable(g2, cam, false); } else {
        var a = cam.p([data.table[0], 0, 0]), b = cam.p([data.table[1], 0, 0]);
        stroke(g2, a, b, 3, "#b9a782");
      }
      paint(g2, sceneItems(cam, f));
      drawShells(g2, cam, f, W, H);
      g2.restore();
      g2.strokeStyle = "#444"; g2.lineWidth = 1; g2.strokeRect(x0, y0, vw, vh);
      g2.fillStyle = "#000"; g2.font = "13px sans-serif"; g2.fillText(v[0], x0, 16);
      g2.font = "11px sans-serif";
      var ih = v[5], iv = v[6], sh = v[1][ih], sv = v[2][iv], k, val, px;
      for (k = -40; k <= 40; k++) {
        val = 0.25 * k;
        px = x0 + vw / 2 + S * sh * (val - v[4][ih]);
        if (px >= x0 && px <= x0 + vw) {
          stroke(g2, [px, y0 + vh], [px, y0 + vh + 4], 1, "#444");
          g2.fillText(val.toFixed(2), px - 12, y0 + vh + 16);
        }
        px = y0 + vh / 2 - S * sv * (val - v[4][iv]);
        if (px >= y0 && px <= y0 + vh) {
          stroke(g2, [x0 - 4, px], [x0, px], 1, "#444");
          g2.fillText(val.toFixed(2), x0 - 38, px + 4);
        }
      }
      g2.fillText(AX[ih] + " [m]", x0 + vw / 2 - 10, y0 + vh + 30);
      g2.save(); g2.translate(x0 - 44, y0 + vh / 2 + 30); g2.rotate(-Math.PI / 2);
      g2.fillText(AX[iv] + " [m]" + (sv < 0 ? " (down)" : ""), 0, -6); g2.restore();
    });
  }

  var k = 0, playing = true, last = null;
  function draw(i) {
    var f = frames[i];
    if (!f) { return; }
    draw3d(f); draw2d(f);
    text.textContent = "t = " + f.t.toFixed(2) + " s | worker: " + f.phase + " | robot goal: " +
      (f.goal ? "S" + f.goal : "-") + " | shown: " + (f.facing ? "S" + f.facing : "-") +
      " | inserted " + f.inserted + "/" + data.n_task_blocks + " | min dist (avoided) " +
      (f.dist === null ? "-" : f.dist.toFixed(3) + " m") + " | filter " + f.filter;
  }
  function tick(ts) {
    if (last === null) { last = ts; }
    var speed = parseFloat(speedSel.value);
    if (playing && frames.length > 0 && ts - last >= 1000 * data.dt / speed) {
      k = (k + 1) % frames.length; slider.value = String(k); draw(k); last = ts;
    }
    window.requestAnimationFrame(tick);
  }
  slider.addEventListener("input", function () { k = parseInt(slider.value, 10); draw(k); });
  playBtn.addEventListener("click", function () {
    playing = !playing; playBtn.textContent = playing ? "Pause" : "Play";
  });
  shellBox.addEventListener("change", function () { draw(k); });
  var drag = null;
  c3.addEventListener("mousedown", function (e) { drag = [e.clientX, e.clientY]; });
  window.addEventListener("mouseup", function () { drag = null; });
  window.addEventListener("mousemove", function (e) {
    if (drag === null) { return; }
    orbit.az -= 0.01 * (e.clientX - drag[0]);
    orbit.el = Math.min(1.5, Math.max(-1.4, orbit.el + 0.01 * (e.clientY - drag[1])));
    drag = [e.clientX, e.clientY]; draw(k);
  });
  c3.addEventListener("wheel", function (e) {
    e.preventDefault();
    orbit.dist = Math.min(10, Math.max(0.8, orbit.dist * Math.exp(0.001 * e.deltaY))); draw(k);
  }, {passive: false});
  function reset() { orbit.az = -1.15; orbit.el = 0.38; orbit.dist = 2.3; draw(k); }
  c3.addEventListener("dblclick", reset);
  document.getElementById("anim-reset").addEventListener("click", reset);
  draw(0);
  // for the report test: how much of the 3-D canvas is drawn (not background)
  var px = g3.getImageData(0, 0, c3.width, c3.height).data, drawn = 0;
  for (var i = 0; i < px.length; i += 4) {
    if (px[i] !== 251 || px[i + 1] !== 251 || px[i + 2] !== 253) { drawn++; }
  }
  var root = document.getElementById("anim");
  root.setAttribute("data-frames", String(frames.length));
  root.setAttribute("data-drawn", (drawn / (px.length / 4)).toFixed(4));
  window.requestAnimationFrame(tick);
})();
</script>
"""


def animation_html(frames: dict[str, Any]) -> str:
    """The player as an HTML fragment with the frames inlined (no external resources)."""
    payload = json.dumps(frames, separators=(",", ":")).replace("</", "<\\/")
    return _PLAYER.replace("__DATA__", payload)
