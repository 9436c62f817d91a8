"""An animated GIF of a run, drawn from the recorded trajectories (robots as discs with headings)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402
from PIL import Image  # noqa: E402

from .plots import draw_outline  # noqa: E402


def write_gif(rec, summary: dict, path: str | Path, *, r_body: float, max_frames: int = 160,
              frame_ms: int = 80, size_px: int = 480, progress: bool | None = None) -> None:
    """Write an animated GIF: targets of the current stage, robots with heading ticks (failed robots
    grey with a black cross from their failure on), a 1 m scale bar, time and M1; a progress bar over
    the frames on a terminal (`progress` None)."""
    import sys

    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
    from tqdm import tqdm

    frames = np.asarray(rec.positions)
    headings = np.asarray(rec.headings)
    times = np.asarray(rec.times)
    stage_of = np.asarray(rec.stages)
    m1 = np.asarray([row["m1"] for row in rec.rows])
    failed_at = rec.failed_at if rec.failed_at is not None else np.full(frames.shape[1], np.inf)
    every = max(1, int(np.ceil(len(frames) / max_frames)))
    picks = list(range(0, len(frames), every))
    if picks[-1] != len(frames) - 1:
        picks.append(len(frames) - 1)
    allxy = np.concatenate([frames.reshape(-1, 2)] + list(rec.targets))
    lo, hi = allxy.min(axis=0) - 2 * r_body, allxy.max(axis=0) + 2 * r_body
    dpi = 80
    fig, ax = plt.subplots(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
    images = []
    enabled = sys.stderr.isatty() if progress is None else progress
    for f in tqdm(picks, desc="run.gif", unit="frame", disable=not enabled, leave=False):
        ax.clear()
        s = int(stage_of[f])
        q = rec.targets[s]
        draw_outline(ax, rec.outlines[s])
        ax.scatter(q[:, 0], q[:, 1], marker="s", s=30, facecolors="none", edgecolors="tab:blue", zorder=1)
        dead = failed_at <= times[f] + 1e-9
        for (x, y), th, is_dead in zip(frames[f], headings[f], dead):
            ax.add_patch(Circle((x, y), r_body, color="tab:gray" if is_dead else "tab:red", alpha=0.85, zorder=2))
            ax.plot([x, x + 1.3 * r_body * np.cos(th)], [y, y + 1.3 * r_body * np.sin(th)], color="k", lw=1, zorder=3)
        if dead.any():
            ax.scatter(frames[f][dead, 0], frames[f][dead, 1], marker="x", s=40, color="black", zorder=4)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.add_artist(AnchoredSizeBar(ax.transData, 1.0, "1 m", "lower left", frameon=False, size_vertical=0.02))
        shape = summary["stages"][s]["shape"]
        ax.set_title(f"{shape}   t = {times[f]:5.1f} s   M1 = {100 * m1[f]:5.1f}%", fontsize=10)
        fig.tight_layout()
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        images.append(Image.fromarray(rgba[..., :3]).convert("P", palette=Image.Palette.ADAPTIVE, colors=64))
    plt.close(fig)
    durations = [frame_ms] * len(images)
    durations[-1] = 1500
    images[0].save(path, save_all=True, append_images=images[1:], duration=durations, loop=0, optimize=True)
