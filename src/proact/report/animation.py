"""A browser animation of an episode: frames as JSON and a self-contained canvas player.

`animation_frames(log, fps)` samples the log to at most `fps` frames per second of simulated
time and returns plain lists (robot capsule axes, human capsule axes, blocks, texts).
`animation_html(frames)` is an HTML fragment (a canvas, controls and an inline script, no
external JavaScript) that draws a top view and a side view of the robot, the container and the
worker's capsules (avoided parts red, contact-allowed parts green).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from proact.human.body import BodyModel
from proact.sim import metrics
from proact.sim.episode import EpisodeLog

__all__ = ["animation_frames", "animation_html"]


def _r(x: np.ndarray) -> Any:
    """Round to mm and turn NaN into None (JSON null)."""
    arr = np.round(np.asarray(x, dtype=np.float64), 3)
    return [None if not np.isfinite(v) else float(v) for v in arr.ravel()]


def animation_frames(log: EpisodeLog, fps: float = 12.0) -> dict[str, Any]:
    """Frames (every 1/fps seconds of simulated time) and the static scene, as plain data."""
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
    frames = []
    for k in idx.tolist():
        tk = float(t[k])
        a, b, _ = body.segments(log["keypoints"][k])
        blocks = []
        for i in range(1, home.shape[0] + 1):
            on_table = i in task and grasps.get(i, np.inf) > tk and ins.get(i, np.inf) > tk
            blocks.append(_r(home[i - 1]) if on_table else None)
        frames.append(
            {
                "t": round(tk, 3),
                "robot": _r(log["robot_capsules"][k]),
                "human_a": _r(a),
                "human_b": _r(b),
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
    return {
        "dt": step * dt,
        "robot_radii": [round(float(r), 3) for r in log.meta["robot_capsule_radii"]],
        "robot_names": list(log.meta["robot_capsule_names"]),
        "human_radii": [round(float(r), 3) for r in log.meta["body_radii"]],
        "human_avoided": [p in avoided for p in log.meta["parts"]],
        "n_task_blocks": len(task),
        "frames": frames,
    }


_PLAYER = r"""
<div id="anim">
  <canvas id="anim-canvas" width="960" height="440"
          style="border:1px solid #ccc;max-width:100%"></canvas>
  <div>
    <button id="anim-play" type="button">Pause</button>
    <input id="anim-slider" type="range" min="0" value="0" style="width:60%">
    <label>speed <select id="anim-speed">
      <option value="0.5">0.5x</option><option value="1" selected>1x</option>
      <option value="2">2x</option><option value="4">4x</option></select></label>
    <span id="anim-text"></span>
  </div>
</div>
<script type="application/json" id="anim-data">__DATA__</script>
<script>
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("anim-data").textContent);
  var frames = data.frames;
  var canvas = document.getElementById("anim-canvas");
  var ctx = canvas.getContext("2d");
  var slider = document.getElementById("anim-slider");
  var text = document.getElementById("anim-text");
  var playBtn = document.getElementById("anim-play");
  var speedSel = document.getElementById("anim-speed");
  slider.max = String(Math.max(frames.length - 1, 0));
  var S = 260; // pixels per metre
  // top view: screen x = world y, screen y = world x (robot at the top, worker below)
  var top = {ox: 240, oy: 40,
             px: function (p) { return [this.ox + S * p[1], this.oy + S * p[0]]; }};
  // side view: screen x = world x, screen y = -z (table top at oy)
  var side = {ox: 520, oy: 330,
              px: function (p) { return [this.ox + S * p[0], this.oy - S * p[2]]; }};
  function cap(view, a, b, r, color) {
    if (a[0] === null || b[0] === null) { return; }
    var pa = view.px(a), pb = view.px(b);
    ctx.strokeStyle = color; ctx.lineCap = "round"; ctx.lineWidth = Math.max(2 * r * S, 1);
    ctx.beginPath(); ctx.moveTo(pa[0], pa[1]); ctx.lineTo(pb[0], pb[1]); ctx.stroke();
  }
  function vec(arr, i) { return [arr[3 * i], arr[3 * i + 1], arr[3 * i + 2]]; }
  function drawView(view, f) {
    var nr = data.robot_radii.length, i;
    for (i = 0; i < nr; i++) {
      var color = data.robot_names[i] === "container" ?
        "rgba(150,100,40,0.8)" : "rgba(90,90,110,0.75)";
      cap(view, vec(f.robot, 2 * i), vec(f.robot, 2 * i + 1), data.robot_radii[i], color);
    }
    for (i = 0; i < data.human_radii.length; i++) {
      var c = data.human_avoided[i] ? "rgba(220,50,50,0.6)" : "rgba(40,170,60,0.7)";
      cap(view, vec(f.human_a, i), vec(f.human_b, i), data.human_radii[i], c);
    }
    ctx.fillStyle = "#8a5";
    for (i = 0; i < f.blocks.length; i++) {
      var bl = f.blocks[i];
      if (bl === null) { continue; }
      var p = view.px(bl);
      ctx.fillRect(p[0] - 4, p[1] - 4, 8, 8);
    }
  }
  function draw(k) {
    var f = frames[k];
    if (!f) { return; }
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.fillStyle = "#f3efe6";
    ctx.fillRect(top.ox - S * 0.8, top.oy - S * 0.15, S * 1.6, S * 1.5);
    ctx.strokeStyle = "#bbb"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(side.ox - S * 0.2, side.oy);
    ctx.lineTo(side.ox + S * 1.6, side.oy); ctx.stroke();
    drawView(top, f);
    drawView(side, f);
    ctx.fillStyle = "#000"; ctx.font = "13px sans-serif";
    ctx.fillText("top view", 20, 20);
    ctx.fillText("side view", side.ox - S * 0.2, 20);
    text.textContent = "t = " + f.t.toFixed(2) + " s | worker: " + f.phase + " | robot goal: " +
      (f.goal || "-") + " | shown: " + (f.facing || "-") + " | inserted " + f.inserted + "/" +
      data.n_task_blocks + " | min dist " + (f.dist === null ? "-" : f.dist.toFixed(3) + " m") +
      " | filter " + f.filter;
  }
  var k = 0, playing = true, last = null;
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
  draw(0);
  document.getElementById("anim").setAttribute("data-frames", String(frames.length));
  window.requestAnimationFrame(tick);
})();
</script>
"""


def animation_html(frames: dict[str, Any]) -> str:
    """The player as an HTML fragment with the frames inlined (no external resources)."""
    payload = json.dumps(frames, separators=(",", ":")).replace("</", "<\\/")
    return _PLAYER.replace("__DATA__", payload)
