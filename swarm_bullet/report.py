"""Figures and a table from a sweep's results (DIR/trials.csv and DIR/series/).

- m1_over_time.png: M1 over time, mean with a 2-sigma band per controller, one panel per n (Fig. 6b).
- m2_vs_n.png: M2 against n, box plots per controller, one panel per shape (Fig. 5c, 6c).
- table.md: converged/total and median M2 per (controller, shape, n) cell, and median-M2 ratios of
  every controller over meanshift per n (Fig. 6c's "8x at n = 50, 18x at n = 350").

A sweep with other grid axes (world, params.rho_0, ...) is drawn per variant: the controller with
those axes' values ("meanshift world=\"bullet\""). trials.csv and the series files are read
defensively: a bad row or cell is an InputError naming the file and line.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .budgets import check_budget
from .errors import InputError
from .outputs import atomic_file
from .sweep import read_trials


def _series(out: Path, row: dict) -> tuple[np.ndarray, np.ndarray]:
    """A trial's M1 curve from series/<trial>.csv (none if the file is missing); InputError if it is bad."""
    path = out / "series" / f"{row['trial']}.csv"
    if not path.is_file():
        return np.zeros(0), np.zeros(0)
    check_budget("max_trials_csv_bytes", path.stat().st_size, f"{path}: the file")
    try:
        lines = list(csv.reader(io.StringIO(path.read_bytes().decode("utf-8"), newline="")))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{path}: not a series file written by swarm-bullet sweep ({exc})") from None
    if not lines or lines[0] != ["t", "m1"]:
        raise InputError(f"{path} line 1: expected the header t,m1")
    check_budget("max_csv_rows", len(lines) - 1, f"{path}: its rows")
    data = []
    for line, cells in enumerate(lines[1:], start=2):
        try:
            t, m = (float(c) for c in cells)
        except ValueError:
            raise InputError(f"{path} line {line}: expected two numbers t,m1, got {','.join(cells)[:60]!r}") from None
        if not (math.isfinite(t) and math.isfinite(m)):
            raise InputError(f"{path} line {line}: t and m1 must be finite, got {','.join(cells)[:60]!r}")
        data.append((t, m))
    if not data:
        return np.zeros(0), np.zeros(0)
    t, m = np.array(data).T
    if np.any(np.diff(t) < 0):
        raise InputError(f"{path}: the times t must not decrease")
    return t, m


def _check_row(path: Path, r: dict) -> None:
    """A finished trial's row has the figures the report draws (its cells are parsed already)."""
    ok = isinstance(r["converged"], bool) and isinstance(r["final_m1"], float) and \
        (isinstance(r["convergence_time_s"], float) or not r["converged"]) and \
        (r["m2_over_bound"] is None or isinstance(r["m2_over_bound"], float))
    if not ok:
        raise InputError(f"{path}: trial {r['trial']} has no error but lacks converged, final_m1 or "
                         "convergence_time_s; not a row written by swarm-bullet sweep")


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png", bbox_inches="tight")
    plt.close(fig)


def write_report(out_dir: str | Path) -> list[Path]:
    """Write the figures and table.md into out_dir; returns their paths."""
    out = Path(out_dir)
    every = read_trials(out)
    rows = [dict(r, controller=r["variant"]) for r in every if not r.get("error")]
    for r in rows:
        _check_row(out / "trials.csv", r)
    controllers = sorted({r["controller"] for r in rows}, key=lambda c: (c != "meanshift", c))
    shapes = sorted({r["shape"] for r in rows})
    ns = sorted({r["n"] for r in rows})
    written = [out / "m1_over_time.png", out / "m2_vs_n.png", out / "table.md"]
    _save(_m1_figure(out, rows, controllers, ns), written[0])
    _save(_m2_figure(rows, controllers, shapes, ns), written[1])
    lines = _table(rows, controllers, shapes, ns)
    errors = [r for r in every if r.get("error")]
    if errors:
        lines += ["", f"{len(errors)} trial(s) failed; see the error column of trials.csv."]
    with atomic_file(written[2]) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return written


def _m1_figure(out: Path, rows: list[dict], controllers: list[str], ns: list[int]):
    """M1 over time, mean and 2-sigma band per controller, one panel per n (Fig. 6b)."""
    fig, axes = plt.subplots(1, max(1, len(ns)), figsize=(5 * max(1, len(ns)), 4), squeeze=False)
    shapes = sorted({r["shape"] for r in rows})
    pooled = shapes[0] if len(shapes) == 1 else f"{len(shapes)} shapes pooled"
    for ax, n in zip(axes[0], ns):
        for c in controllers:
            curves = [_series(out, r) for r in rows if r["controller"] == c and r["n"] == n]
            curves = [(t, m) for t, m in curves if len(t)]
            if not curves:
                continue
            horizon = max(t[-1] for t, _ in curves)
            grid = np.linspace(0.0, horizon, 200)
            # after a trial ends (converged or timed out) its M1 stays at its last value
            stack = np.array([np.interp(grid, t, m) for t, m in curves]) * 100
            mean, std = stack.mean(axis=0), stack.std(axis=0)
            line, = ax.plot(grid, mean, label=f"{c} ({len(curves)} trials)")
            ax.fill_between(grid, mean - 2 * std, np.minimum(mean + 2 * std, 100), color=line.get_color(), alpha=0.2)
        ax.set_title(f"{pooled}, n = {n}: mean M1 ± 2σ")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("convergence rate M1 (%)")
        ax.set_ylim(0, 102)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def _m2_figure(rows: list[dict], controllers: list[str], shapes: list[str], ns: list[int]):
    """M2 against n, box plots of the converged trials per controller, one panel per shape (Fig. 5c /
    6c), each box topped by its count converged / trials."""
    fig, axes = plt.subplots(1, max(1, len(shapes)), figsize=(5 * max(1, len(shapes)), 4), squeeze=False)
    width = 0.8 / max(1, len(controllers))
    for ax, s in zip(axes[0], shapes):
        for ci, c in enumerate(controllers):
            data = [[r["convergence_time_s"] for r in rows if r["controller"] == c and r["shape"] == s
                     and r["n"] == n and r["converged"]] for n in ns]
            pos = np.arange(len(ns)) + (ci - (len(controllers) - 1) / 2) * width
            totals = [sum(1 for r in rows if r["controller"] == c and r["shape"] == s and r["n"] == n) for n in ns]
            for k, total in enumerate(totals):     # converged / trials above each box (a 0 leaves no box)
                if total:
                    ax.text(pos[k], 0.98, f"{len(data[k])}/{total}", transform=ax.get_xaxis_transform(),
                            ha="center", va="top", fontsize=7, color=f"C{ci}")
            keep = [k for k, d in enumerate(data) if d]
            if keep:
                bp = ax.boxplot([data[k] for k in keep], positions=pos[keep], widths=width * 0.9, patch_artist=True,
                                manage_ticks=False, medianprops={"color": "black"})
                color = f"C{ci}"
                for box in bp["boxes"]:
                    box.set_facecolor(color)
                    box.set_alpha(0.5)
            ax.plot([], [], color=f"C{ci}", lw=6, alpha=0.5, label=c)
        ax.set_xticks(np.arange(len(ns)), [str(n) for n in ns])
        ax.set_xlabel("number of robots n")
        ax.set_ylabel("convergence time M2 (s)")
        low, high = ax.get_ylim()
        ax.set_ylim(low, high + 0.08 * (high - low))          # room for the counts
        ax.set_title(f"{s}: converged trials")
        ax.grid(alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    # one legend for every panel, below them, where it hides no box (savefig's tight box takes it in)
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), fontsize=8,
               ncol=max(1, min(len(labels), len(shapes))))
    return fig


def _table(rows: list[dict], controllers: list[str], shapes: list[str], ns: list[int]) -> list[str]:
    """table.md's lines: one row per (controller, shape, n) cell, then median-M2 ratios over meanshift."""
    lines = ["| controller | shape | n | converged | median M2 (s) | median M2 / bound | best final M1 |",
             "|---|---|---|---|---|---|---|"]
    for c in controllers:
        for s in shapes:
            for n in ns:
                cell = [r for r in rows if r["controller"] == c and r["shape"] == s and r["n"] == n]
                if not cell:
                    continue
                conv = [r for r in cell if r["converged"]]
                m2 = [r["convergence_time_s"] for r in conv]
                ratio = [r["m2_over_bound"] for r in conv if r["m2_over_bound"] is not None]
                best = max(r["final_m1"] for r in cell)
                med = f"{np.median(m2):.1f}" if m2 else "-"
                med_ratio = f"{np.median(ratio):.1f}" if ratio else "-"
                lines.append(f"| {c} | {s} | {n} | {len(conv)}/{len(cell)} | {med} | {med_ratio} | {100 * best:.2f}% |")
    if "meanshift" in controllers and len(controllers) > 1:
        lines += ["", "Median M2 over meanshift's, per n (all shapes pooled; converged trials only):", "",
                  "| n | " + " | ".join(c for c in controllers if c != "meanshift") + " |",
                  "|---|" + "---|" * (len(controllers) - 1)]
        for n in ns:
            base = [r["convergence_time_s"] for r in rows if r["controller"] == "meanshift" and r["n"] == n and r["converged"]]
            cells = []
            for c in controllers:
                if c == "meanshift":
                    continue
                other = [r["convergence_time_s"] for r in rows if r["controller"] == c and r["n"] == n and r["converged"]]
                cells.append(f"{np.median(other) / np.median(base):.1f}x" if base and other else "-")
            lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return lines
