"""An animation of a run for papers and slides: top and side view over a metrics strip.

matplotlib (Agg) draws every frame; a GIF is written by Pillow (no external program), an
MP4 by the ffmpeg that the `video` extra's imageio-ffmpeg wheel bundles. A frame shows
`speed` s of run time per second of video at `fps` frames a second: the replay is
resampled at fps / speed Hz, so the frame count is the replay's (`frame_count`).
Colours are the replay page's: leaders orange, followers blue, hold yellow, landing grey,
failsafe purple, an agent closer than 3 m to another red; with a mission world, obstacles
brown (cylinders and spheres as circles, boxes as rectangles: their outlines seen from above
and from the south) and outsiders magenta (their spheres where their paths have them).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from visswarm_fly.core.obstacles import obstacle_arrays
from visswarm_fly.errors import InputError
from visswarm_fly.view import timeline
from visswarm_fly.view.payload import FLAG_LEADER, FLAG_STATE_SHIFT, FLAG_VIOLATION, agent_flags
from visswarm_fly.view.replay import Replay, load_replay

if TYPE_CHECKING:
    from matplotlib.animation import AbstractMovieWriter
    from matplotlib.axes import Axes
    from matplotlib.patches import Patch

    from visswarm_fly.core.obstacles import World

SUFFIXES = (".gif", ".mp4")
MAX_FRAMES = 5000
VIDEO_EXTRA = "install the video extra for MP4: pip install 'visswarm-fly[video]' (imageio-ffmpeg)"

COLOURS = {"follower": "#3d8bfd", "leader": "#ff8c1a", "hold": "#e6c300", "landing": "#9a9a9a",
           "failsafe": "#a23dff", "violation": "#ff1a1a", "obstacle": "#8b5a2b",
           "outsider": "#e0169c"}


def frame_count(duration: float, fps: int, speed: float) -> int:
    """Frames of a run of `duration` s at `fps` frames per video s and `speed` run s per video s."""
    return math.floor(duration * fps / speed + 1e-6) + 1


def colours(flags: np.ndarray) -> np.ndarray:
    """(agents,) colour strings of one frame's flags (agent_flags row)."""
    out = np.where(flags & FLAG_LEADER, COLOURS["leader"], COLOURS["follower"]).astype(object)
    for code, state in enumerate(timeline.STATES):
        if state != "swarm":
            out[((flags >> FLAG_STATE_SHIFT) & 3) == code] = COLOURS[state]
    out[(flags & FLAG_VIOLATION) != 0] = COLOURS["violation"]
    return out


def _writer(out: Path, fps: int) -> AbstractMovieWriter:
    from matplotlib import animation, rcParams

    if out.suffix.lower() == ".gif":
        return animation.PillowWriter(fps=fps)
    try:
        import imageio_ffmpeg
    except ImportError:
        raise InputError(f"{out}: -o: {VIDEO_EXTRA}") from None
    rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])


def check_output(out: Path) -> None:
    """InputError unless `out` is a .gif, or an .mp4 with the video extra installed."""
    if out.suffix.lower() not in SUFFIXES:
        raise InputError(f"{out}: -o: must end in .gif or .mp4, got {out.suffix or 'no suffix'!r}")
    if out.suffix.lower() == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise InputError(f"{out}: -o: {VIDEO_EXTRA}") from None


def world_extent(replay: Replay) -> np.ndarray:
    """(K, 3) corner points (m, W) of every obstacle's bounding box and every outsider's
    place on the grid, for the axes' limits (empty without a world)."""
    if replay.world is None:
        return np.zeros((0, 3))
    o = obstacle_arrays(replay.world.obstacles)
    c, b, s = o.cylinders, o.boxes, o.spheres
    points = [
        np.column_stack([c[:, 0] - c[:, 2], c[:, 1] - c[:, 2], c[:, 3]]),
        np.column_stack([c[:, 0] + c[:, 2], c[:, 1] + c[:, 2], c[:, 4]]),
        b[:, :3], b[:, 3:],
        s[:, :3] - s[:, 3:], s[:, :3] + s[:, 3:],
        replay.outsiders.reshape(-1, 3),
    ]
    return np.concatenate(points)


def draw_obstacles(top: Axes, side: Axes, world: World) -> None:
    """The obstacles' outlines: seen from above (x, y) on `top`, from the south (x, z) on
    `side`."""
    from matplotlib.patches import Circle, Rectangle

    o = obstacle_arrays(world.obstacles)
    shapes: list[tuple[Axes, Patch]] = []  # (axes, patch)
    for cx, cy, r, bottom, z_top in o.cylinders:
        shapes += [(top, Circle((cx, cy), r)),
                   (side, Rectangle((cx - r, bottom), 2 * r, z_top - bottom))]
    for x0, y0, z0, x1, y1, z1 in o.boxes:
        shapes += [(top, Rectangle((x0, y0), x1 - x0, y1 - y0)),
                   (side, Rectangle((x0, z0), x1 - x0, z1 - z0))]
    for cx, cy, cz, r in o.spheres:
        shapes += [(top, Circle((cx, cy), r)), (side, Circle((cx, cz), r))]
    for ax, patch in shapes:
        patch.set(facecolor=COLOURS["obstacle"], edgecolor="none", alpha=0.55)
        ax.add_patch(patch)


def _limits(values: np.ndarray, pad: float) -> tuple[float, float]:
    finite = values[np.isfinite(values)]
    if not finite.size:
        return -1.0, 1.0
    low, high = float(finite.min()), float(finite.max())
    return low - pad, high + pad


def animate(
    replay: Replay,
    out: Path,
    fps: int,
    dpi: int = 80,
    progress: Callable[[int, int], None] | None = None,
) -> int:
    """Write the animation of `replay` (frames already at fps / speed Hz) to `out`; the
    number of frames written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    writer = _writer(out, fps)
    flags = agent_flags(replay)
    p = replay.positions
    fig = plt.figure(figsize=(9.6, 6.4))
    grid = fig.add_gridspec(2, 2, height_ratios=[3.2, 1], left=0.07, right=0.98, bottom=0.08,
                            top=0.92, hspace=0.3, wspace=0.18)
    top, side = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    strip = fig.add_subplot(grid[1, :])
    pad = 2.0 * replay.radius + 1.0
    extent = world_extent(replay)
    xlim, ylim, zlim = (_limits(np.concatenate([p[..., k].ravel(), extent[:, k]]), pad)
                        for k in range(3))
    for ax, (h, v), labels, name in (
        (top, (xlim, ylim), ("x (east) [m]", "y (north) [m]"), "top"),
        (side, (xlim, (min(zlim[0], 0.0), zlim[1])), ("x (east) [m]", "z (up) [m]"), "side"),
    ):
        ax.set_xlim(*h)
        ax.set_ylim(*v)
        ax.set_xlabel(labels[0], fontsize=8)
        ax.set_ylabel(labels[1], fontsize=8)
        ax.set_title(name, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    top.set_aspect("equal", adjustable="box")  # the side view keeps its height: z is thin
    # a marker of the sphere's size where the axes allow it, at least 4 pt across
    width_px = top.get_window_extent().width
    radius_pt = replay.radius / max(xlim[1] - xlim[0], 1e-9) * width_px * 72 / fig.dpi
    size = max(4.0, 2.0 * radius_pt) ** 2
    if replay.world is not None:
        draw_obstacles(top, side, replay.world)
    outsiders = replay.outsiders
    point = radius_pt / max(replay.radius, 1e-9)  # pt per m
    radii = np.array([o.radius for o in replay.world.traffic]) if replay.world else np.zeros(0)
    out_size = np.maximum(4.0, 2.0 * radii * point) ** 2
    dots_top = top.scatter([], [], s=size, edgecolors="none")
    dots_side = side.scatter([], [], s=size, edgecolors="none")
    out_top = top.scatter([], [], s=[], color=COLOURS["outsider"], edgecolors="none")
    out_side = side.scatter([], [], s=[], color=COLOURS["outsider"], edgecolors="none")
    m = replay.metrics
    strip.plot(m[:, 0], m[:, 1], color="tab:red", lw=1.0, label="$d_{min}$")
    strip.plot(m[:, 0], m[:, 2], color="tab:blue", lw=1.0, label="$d_{avgmin}$")
    strip.axhline(replay.safety, color="k", ls="--", lw=0.8, label=f"{replay.safety:g} m")
    for step in replay.steps:
        strip.axvline(step.t, color="0.5", ls=":", lw=0.8)
    strip.set_xlim(replay.t0, max(replay.t_end, replay.t0 + 1e-6))
    strip.set_ylim(bottom=0.0)
    strip.set_ylabel("distance [m]", fontsize=8)
    strip.set_xlabel("time [s]", fontsize=8)
    strip.tick_params(labelsize=7)
    strip.legend(loc="lower right", fontsize=7, ncol=3)
    cursor = strip.axvline(replay.t0, color="#e0651b", lw=1.5)
    title = fig.suptitle("", fontsize=10)
    with writer.saving(fig, str(out), dpi):
        for k in range(replay.frames):
            seen = np.isfinite(p[k, :, 0])
            c = colours(flags[k])[seen]
            dots_top.set_offsets(p[k, seen][:, [0, 1]])
            dots_side.set_offsets(p[k, seen][:, [0, 2]])
            dots_top.set_facecolor(list(c))
            dots_side.set_facecolor(list(c))
            here = np.isfinite(outsiders[k, :, 0])
            out_top.set_offsets(outsiders[k, here][:, [0, 1]].reshape(-1, 2))
            out_side.set_offsets(outsiders[k, here][:, [0, 2]].reshape(-1, 2))
            out_top.set_sizes(out_size[here])
            out_side.set_sizes(out_size[here])
            t = replay.t0 + k * replay.dt
            cursor.set_xdata([t, t])
            close = int((flags[k] & FLAG_VIOLATION).astype(bool).sum())
            title.set_text(
                f"{replay.title}   t = {t:6.1f} s   {int(seen.sum())} agents"
                + (f"   {int(here.sum())} outsider(s)" if here.any() else "")
                + (f"   {close} closer than {replay.safety:g} m" if close else "")
            )
            writer.grab_frame()
            if progress is not None:
                progress(k + 1, replay.frames)
    plt.close(fig)
    return replay.frames


def animate_run(
    run_dir: Path,
    out: Path,
    fps: int,
    speed: float,
    progress: Callable[[int, int], None] | None = None,
    world: World | None = None,
) -> int:
    """The animation of run directory `run_dir` into `out` (.gif or .mp4), `world` drawn in
    it; frames written."""
    check_output(out)
    replay = load_replay(run_dir, rate=fps / speed, world=world)
    if replay.frames > MAX_FRAMES:
        raise InputError(
            f"{run_dir}: {replay.frames} frames at --fps {fps:g} --speed {speed:g}: more than "
            f"{MAX_FRAMES}: give a higher --speed"
        )
    return animate(replay, out, fps, progress=progress)


__all__ = [
    "COLOURS", "SUFFIXES", "animate", "animate_run", "check_output", "colours", "draw_obstacles",
    "frame_count", "world_extent",
]
