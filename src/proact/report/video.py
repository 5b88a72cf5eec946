"""The episode's 3-D animation as a GIF or MP4 file, for slides (`proact report RUN --video`).

`write_video(log, out, fps=10, speed=4)` draws the frames of `animation_frames` with
matplotlib's 3-D axes (Agg, no window): the arm's capsules, the container box with its surface
colours and holes, the worker's capsules red (avoided) or green (contact allowed), the d_min
shell around the avoided parts (translucent), the blocks still on the table and a status line.
`speed` is simulated seconds per video second, `fps` video frames per second, so one frame is
drawn every speed / fps simulated seconds. GIF is written with Pillow; MP4 (H.264) needs an
`ffmpeg` executable on PATH (the frames are piped to it), and says so when there is none.
Capsule widths are drawn in points for a fixed view, so they are approximate.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # type: ignore[import-untyped]  # ships no py.typed
from PIL import Image

from proact.errors import ProactError
from proact.report.animation import animation_frames
from proact.sim.episode import EpisodeLog

__all__ = ["VIDEO_FORMATS", "ReportError", "render_video_frames", "write_video"]

VIDEO_FORMATS: tuple[str, ...] = ("gif", "mp4")
_PT_PER_M = 80.0  # [pt/m] line width per metre of capsule diameter at the default view


class ReportError(ProactError, ValueError):
    """A report or video cannot be written as asked (bad option, missing tool)."""


def _pts(arr: list[Any], i: int) -> np.ndarray:
    v = arr[3 * i : 3 * i + 3]
    return np.array([np.nan if x is None else x for x in v], dtype=np.float64)


def _box_faces(T: list[float], width: float, length: float) -> list[np.ndarray]:
    """The four side faces (4 corners (4, 3) [m] each, world frame) of the container box."""
    o = np.asarray(T[:3], dtype=np.float64)
    R = np.asarray(T[3:], dtype=np.float64).reshape(3, 3)
    hw, hl = 0.5 * width, 0.5 * length
    faces = []
    for j in range(4):
        ang = j * np.pi / 2
        n = np.array([np.cos(ang), np.sin(ang), 0.0])
        t = np.array([-np.sin(ang), np.cos(ang), 0.0])
        z = np.array([0.0, 0.0, 1.0])
        corners = [
            hw * n + s * hw * t + u * hl * z for s, u in ((1, 1), (-1, 1), (-1, -1), (1, -1))
        ]
        faces.append(np.stack(corners) @ R.T + o)
    return faces


def render_video_frames(
    log: EpisodeLog, *, fps: float = 10.0, speed: float = 4.0, size: tuple[int, int] = (640, 480)
) -> tuple[list[Image.Image], float]:
    """(RGB frames, seconds per frame) of the animation; `size` (width, height) [px]."""
    if fps <= 0 or speed <= 0:
        raise ReportError(f"video: fps and speed must be > 0, got fps={fps}, speed={speed}")
    data = animation_frames(log, fps=fps / speed)
    dpi = 100
    fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax: Any = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0, right=1, top=0.95, bottom=0.02)
    ax.set_xlim(-0.3, 1.7)
    ax.set_ylim(-1.0, 1.0)
    ax.set_zlim(-0.4, 1.6)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=24, azim=-66)
    tb = data["table"]
    xx, yy = np.meshgrid([tb[0], tb[1]], [tb[2], tb[3]])
    ax.plot_surface(xx, yy, np.zeros_like(xx), color="#efe8da", alpha=0.35, shade=False)
    robot_lines = [
        ax.plot([], [], [], color="#696c7d", lw=2 * r * _PT_PER_M, solid_capstyle="round")[0]
        for r, name in zip(data["robot_radii"], data["robot_names"], strict=True)
        if name != "container"
    ]
    shells = [
        ax.plot(
            [],
            [],
            [],
            color=data["avoided_color"],
            alpha=0.05,
            lw=2 * (r + d) * _PT_PER_M,
            solid_capstyle="round",
        )[0]
        for r, d, av in zip(
            data["human_radii"], data["human_d_min"], data["human_avoided"], strict=True
        )
        if av
    ]
    human_lines = [
        ax.plot(
            [],
            [],
            [],
            color=data["avoided_color"] if av else data["allowed_color"],
            lw=2 * r * _PT_PER_M,
            solid_capstyle="round",
        )[0]
        for r, av in zip(data["human_radii"], data["human_avoided"], strict=True)
    ]
    box = Poly3DCollection(
        _box_faces(
            data["frames"][0]["container"], data["container_width"], data["container_length"]
        ),
        facecolors=data["surface_colors"],
        edgecolors="#333",
        linewidths=0.6,
        alpha=0.95,
    )
    ax.add_collection3d(box)
    holes = ax.plot([], [], [], "o", color="#111", ms=2.5)[0]
    blocks = [ax.plot([], [], [], "s", color=c, mec="k", ms=5)[0] for c in data["surface_colors"]]
    status = fig.text(0.01, 0.965, "", fontsize=7.5, family="monospace")
    avoided_idx = [i for i, av in enumerate(data["human_avoided"]) if av]
    robot_idx = [i for i, n in enumerate(data["robot_names"]) if n != "container"]
    hole_c = np.asarray(data["holes"], dtype=np.float64).reshape(-1, 3)
    images: list[Image.Image] = []
    for f in data["frames"]:
        for line, i in zip(robot_lines, robot_idx, strict=True):
            a, b = _pts(f["robot"], 2 * i), _pts(f["robot"], 2 * i + 1)
            line.set_data_3d([a[0], b[0]], [a[1], b[1]], [a[2], b[2]])
        for i, line in enumerate(human_lines):
            a, b = _pts(f["human_a"], i), _pts(f["human_b"], i)
            line.set_data_3d([a[0], b[0]], [a[1], b[1]], [a[2], b[2]])
        for line, i in zip(shells, avoided_idx, strict=True):
            a, b = _pts(f["human_a"], i), _pts(f["human_b"], i)
            line.set_data_3d([a[0], b[0]], [a[1], b[1]], [a[2], b[2]])
        T = f["container"]
        box.set_verts(_box_faces(T, data["container_width"], data["container_length"]))
        R = np.asarray(T[3:], dtype=np.float64).reshape(3, 3)
        hw = hole_c @ R.T + np.asarray(T[:3], dtype=np.float64)
        holes.set_data_3d(hw[:, 0], hw[:, 1], hw[:, 2])
        for s, line in enumerate(blocks):
            pts = [p for k, p in enumerate(f["blocks"]) if p is not None and k // 3 == s]
            arr = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
            line.set_data_3d(arr[:, 0], arr[:, 1], arr[:, 2])
        dist = "-" if f["dist"] is None else f"{f['dist']:.3f} m"
        status.set_text(
            f"t = {f['t']:6.2f} s  worker: {f['phase']:<7} shown: "
            f"{'S' + str(f['facing']) if f['facing'] else '-'}  inserted {f['inserted']}/"
            f"{data['n_task_blocks']}  min dist {dist}  filter {f['filter']}"
        )
        canvas.draw()
        w, h = canvas.get_width_height()
        images.append(Image.frombuffer("RGBA", (w, h), canvas.buffer_rgba()).convert("RGB"))
    return images, float(data["dt"]) / speed


def write_video(log: EpisodeLog, out: str | Path, *, fps: float = 10.0, speed: float = 4.0) -> Path:
    """Write the animation to `out` (.gif or .mp4, by its suffix); returns `out`."""
    out = Path(out)
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in VIDEO_FORMATS:
        raise ReportError(f"{out}: video format must be one of {', '.join(VIDEO_FORMATS)}")
    ffmpeg = shutil.which("ffmpeg")
    if fmt == "mp4" and ffmpeg is None:
        raise ReportError(
            f"{out}: MP4 needs an ffmpeg executable on PATH (apt-get install ffmpeg); "
            "a GIF needs nothing more"
        )
    images, frame_dt = render_video_frames(log, fps=fps, speed=speed)
    out.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "gif":
        images[0].save(
            out,
            save_all=True,
            append_images=images[1:],
            duration=max(20, round(1000 * frame_dt)),
            loop=0,
            optimize=False,
        )
        return out
    assert ffmpeg is not None
    w, h = images[0].size
    cmd = [
        ffmpeg,
        "-y",
        "-loglevel",
        "error",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "-s",
        f"{w}x{h}",
        "-r",
        f"{1.0 / frame_dt:.6f}",
        "-i",
        "-",
        "-pix_fmt",
        "yuv420p",
        "-vcodec",
        "libx264",
        str(out),
    ]
    proc = subprocess.run(
        cmd, input=b"".join(im.tobytes() for im in images), capture_output=True, check=False
    )
    if proc.returncode != 0:
        raise ReportError(f"{out}: ffmpeg failed: {proc.stderr.decode(errors='replace')[-300:]}")
    return out
