"""What a run keeps and writes: decimated frames, the time series, contacts, and the output files."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .metrics import convergence_rate
from .outputs import atomic_dir


@dataclass
class Recording:
    """Decimated frames of a run: what the plots, the GIF and trajectory.npz are made from."""

    times: list[float] = field(default_factory=list)
    stages: list[int] = field(default_factory=list)
    positions: list[np.ndarray] = field(default_factory=list)
    headings: list[np.ndarray] = field(default_factory=list)
    rows: list[dict[str, Any]] = field(default_factory=list)          # timeseries.csv
    contacts: list[tuple[float, int, int, int]] = field(default_factory=list)  # t, stage, i, j
    targets: list[np.ndarray] = field(default_factory=list)           # per stage
    outlines: list[tuple] = field(default_factory=list)               # per stage
    failed: list[np.ndarray] = field(default_factory=list)            # per stage: (n,) bool, failed by its end
    failed_at: np.ndarray | None = None                               # (n,) s: when each robot failed (inf: never)

    def frame(self, t: float, stage: int, positions: np.ndarray, headings: np.ndarray, targets: np.ndarray,
              target_tree, initial_cost: float, min_dist: float, tolerance: float = 0.05) -> None:
        """Keep one frame and its time-series row (M1, min distance, robots within the stage's
        `tolerance` of a target)."""
        d, _ = target_tree.query(positions)
        self.times.append(t)
        self.stages.append(stage)
        self.positions.append(positions.astype(np.float32))
        self.headings.append(headings.astype(np.float32))
        self.rows.append({
            "t": round(t, 6),
            "stage": stage,
            "m1": round(convergence_rate(positions, targets, initial_cost), 6),
            "min_distance_m": round(min_dist, 6),
            "on_target": int((d <= tolerance).sum()),
        })


def write_outputs(summary: dict, rec: Recording, out_dir: str | Path, *, gif: bool = False) -> None:
    """Write summary.json, timeseries.csv, trajectory.npz (t, stage, positions, headings, and per stage
    targets_S and failed_S: the robots failed by the stage's end), contacts.csv (worlds that sense
    contacts), the plots, and run.gif."""
    from .plots import plot_convergence, plot_trajectories

    with atomic_dir(out_dir) as tmp:
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        with open(tmp / "timeseries.csv", "w", newline="", encoding="utf-8") as fh:
            writer = csv.DictWriter(fh, fieldnames=["t", "stage", "m1", "min_distance_m", "on_target"])
            writer.writeheader()
            writer.writerows(rec.rows)
        if any(s["robot_contacts"] is not None for s in summary["stages"]):
            with open(tmp / "contacts.csv", "w", newline="", encoding="utf-8") as fh:
                writer = csv.writer(fh)
                writer.writerow(["t", "stage", "i", "j"])
                writer.writerows(rec.contacts)
        np.savez_compressed(
            tmp / "trajectory.npz",
            t=np.asarray(rec.times), stage=np.asarray(rec.stages, dtype=np.int16),
            positions=np.asarray(rec.positions), headings=np.asarray(rec.headings),
            **{f"targets_{i}": t for i, t in enumerate(rec.targets)},
            **{f"failed_{i}": f for i, f in enumerate(rec.failed)},
        )
        plot_trajectories(rec, summary, tmp / "trajectories.png")
        plot_convergence(rec, summary, tmp / "convergence.png")
        if gif:
            from .animation import write_gif

            write_gif(rec, summary, tmp / "run.gif", r_body=summary["params"]["r_body"])
