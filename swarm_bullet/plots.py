"""Figures: shapes, trajectories (Fig. 5a / 7c) and convergence curves (Fig. 5b / 7d).

matplotlib with the non-interactive Agg backend; every function writes one PNG.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def draw_outline(ax, outline) -> None:
    """Fill a shape's rings even-odd: a ring inside an odd number of others is a hole (drawn white)."""
    from matplotlib.path import Path as MplPath

    rings = [np.asarray(r) for r in outline if len(r) >= 3]
    paths = [MplPath(r) for r in rings]
    depth = [sum(other.contains_point(r[0]) for k, other in enumerate(paths) if k != i) for i, r in enumerate(rings)]
    for i in np.argsort(depth, kind="stable"):
        ring = rings[i]
        ax.fill(ring[:, 0], ring[:, 1], color="0.9" if depth[i] % 2 == 0 else "white", zorder=0)
        ax.plot(ring[:, 0], ring[:, 1], color="0.6", lw=0.8, zorder=1)


def plot_shape(shape, path: str | Path) -> None:
    """Draw a Shape's targets over its outline (equal axes)."""
    fig, ax = plt.subplots(figsize=(6, 6))
    draw_outline(ax, shape.outline)
    t = shape.targets
    ax.scatter(t[:, 0], t[:, 1], s=max(4.0, 2000.0 / max(len(t), 1)), color="tab:blue", zorder=2)
    ax.set_aspect("equal")
    ax.set_title(f"{shape.source}: n = {len(t)}, spacing = {shape.spacing:g} m")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_trajectories(rec, summary: dict, path: str | Path) -> None:
    """Fig. 5(a) / 7(c): per stage, the targets, where robots started, their paths and final positions
    (robots failed by the stage's end as black crosses)."""
    stages = sorted(set(rec.stages))
    fig, axes = plt.subplots(1, len(stages), figsize=(5.5 * len(stages), 5.5), squeeze=False)
    stage_of = np.asarray(rec.stages)
    frames = np.asarray(rec.positions)
    for ax, s in zip(axes[0], stages):
        idx = np.where(stage_of == s)[0]
        draw_outline(ax, rec.outlines[s])
        q = rec.targets[s]
        ax.scatter(q[:, 0], q[:, 1], marker="s", s=40, facecolors="none", edgecolors="tab:blue", lw=0.8,
                   zorder=2, label="targets")
        path_xy = frames[idx]                         # (T, n, 2)
        for i in range(path_xy.shape[1]):
            ax.plot(path_xy[:, i, 0], path_xy[:, i, 1], color="tab:orange", lw=0.5, alpha=0.6, zorder=3)
        ax.scatter(path_xy[0, :, 0], path_xy[0, :, 1], s=10, color="0.5", zorder=4, label="start")
        failed = rec.failed[s] if s < len(rec.failed) else np.zeros(path_xy.shape[1], bool)
        ax.scatter(path_xy[-1, ~failed, 0], path_xy[-1, ~failed, 1], s=14, color="tab:red", zorder=5, label="final")
        if failed.any():
            ax.scatter(path_xy[-1, failed, 0], path_xy[-1, failed, 1], s=30, marker="x", color="black", zorder=6,
                       label=f"failed ({int(failed.sum())})")
        st = summary["stages"][s]
        m2 = st["convergence_time_s"]
        title = f"{st['shape']}: " + (f"M2 = {m2:.1f} s" if m2 is not None else "not converged")
        ax.set_title(title)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        if s == stages[0]:
            ax.set_ylabel("y (m)")
        if s == stages[0] or failed.any():
            ax.legend(loc="upper right", fontsize=7)
    fig.suptitle(f"{summary['name']}: n = {summary['n']}, {summary['controller']}, {summary['world']} world, seed {summary['seed']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_convergence(rec, summary: dict, path: str | Path) -> None:
    """Fig. 5(b) / 7(d): convergence rate M1 over time, one curve per stage, stage boundaries marked."""
    fig, ax = plt.subplots(figsize=(7, 4))
    times = np.asarray(rec.times)
    stage_of = np.asarray(rec.stages)
    m1 = np.asarray([row["m1"] for row in rec.rows])
    for s in sorted(set(rec.stages)):
        idx = stage_of == s
        st = summary["stages"][s]
        ax.plot(times[idx], 100 * m1[idx], lw=1.5, label=st["shape"])
        if st["convergence_time_s"] is not None:
            ax.axvline(times[idx][-1], color="0.7", lw=0.8, ls="--")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("convergence rate M1 (%)")
    ax.set_ylim(min(0.0, 100 * float(m1.min()) if len(m1) else 0.0), 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{summary['name']}: n = {summary['n']}, seed {summary['seed']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
